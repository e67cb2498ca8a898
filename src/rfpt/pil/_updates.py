"""Run-time parameter updates over the link: ``rfpt pil ... --set NAME=VALUE@CYCLE``.

An update names a field of the scenario's controller config (``lambda``, ``k_c``, ``a_c``,
``order`` ...).  The host turns it into the entries of the packed firmware parameters
(``rfpt_config.h``'s order: the layouts of ``rfpt.controllers._rfpt_config``, one block per
joint) it changes: the config with the new value, validated like at construction, packed, and
compared with the current one (``lambda`` changes every gain of eq. 14 of every joint at
once).  All of them go in the ``CYCLE`` frame of that cycle (docs/protocol.md §2),
and the target applies them together, bumplessly (``rfpt_set_params``), or refuses them all:
its reply says which.  A field whose new value the config itself refuses, but that is one
packed entry (``order = 99``), is sent as it is, for the target to check.  A refused update is
recorded, not fatal: the run goes on with the previous parameters.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _validate as v
from . import _protocol as proto

ALIASES = {"lambda": "lambda_"}
"""Scenario (TOML) names of config fields that differ from the dataclass field."""
_SET = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_.]*)\s*=\s*([^@]+?)\s*@\s*([0-9]+)\s*$")


@dataclass(frozen=True)
class ParamUpdate:
    """One ``--set NAME=VALUE@CYCLE``: set the controller field ``name`` to ``value`` before
    control cycle ``cycle`` runs."""

    name: str
    value: float
    cycle: int

    def __post_init__(self) -> None:
        v.integer("pil.set.cycle", self.cycle, ge=0)
        v.number(f"pil.set.{self.name}", self.value)


def parse_set(text: str) -> ParamUpdate:
    """``"lambda=12@2000"`` as a ``ParamUpdate`` (a one-line ``ValueError`` otherwise)."""
    m = _SET.match(str(text))
    if m is None:
        raise v.ConfigError("pil.set", "NAME=VALUE@CYCLE (e.g. lambda=12@2000)", text)
    name, raw, cycle = m.group(1), m.group(2), int(m.group(3))
    try:
        value: float = int(raw) if re.fullmatch(r"[+-]?[0-9]+", raw) else float(raw)
    except ValueError:
        raise v.ConfigError(f"pil.set.{name}", "a number", raw) from None
    return ParamUpdate(name, value, cycle)


def _field(config, name: str) -> str:
    fields = {f.name for f in dataclasses.fields(config)}
    name = ALIASES.get(name, name)
    if name not in fields:
        raise v.ConfigError(f"pil.set.{name}", f"a field of {type(config).__name__} ("
                            + ", ".join(sorted(fields)) + ")", name)
    return name


def check_updates(config, updates: list[ParamUpdate]) -> None:
    """Refuse, before anything is built, an update of a field the config does not have."""
    for u in updates:
        _field(config, u.name)


@dataclass
class PendingUpdate:
    """An update while the run goes on: what the host sends and what became of it."""

    update: ParamUpdate
    entries: tuple[tuple[int, float], ...] = ()
    new_config: Any = None
    sent_at: list[int] = field(default_factory=list)
    applied_at: int | None = None
    accepted: bool | None = None
    reason: str = ""

    def record(self) -> dict[str, Any]:
        """The entry of ``pil.json`` ``parameter_updates``."""
        u = self.update
        return {"name": u.name, "value": u.value, "cycle": u.cycle,
                "packed": [[int(i), float(x)] for i, x in self.entries],
                "sent_at": list(self.sent_at), "applied_at": self.applied_at,
                "accepted": self.accepted, "reason": self.reason}


def resolve(config, update: ParamUpdate) -> PendingUpdate:
    """The packed entries ``update`` changes against ``config`` (module docstring)."""
    from ..controllers._rfpt_config import PARAMS
    from ..export import packed_parameters

    name = _field(config, update.name)
    pending = PendingUpdate(update)
    old = packed_parameters(config)
    try:
        new_config = dataclasses.replace(config, **{name: update.value})
        new = packed_parameters(new_config)
    except ValueError as exc:  # the config refuses it: one packed entry goes to the target
        if name in PARAMS.fields and PARAMS.width(name) == 1:
            pending.entries = ((PARAMS.offset(name), float(update.value)),)
            pending.reason = f"sent as is (the config refuses it: {str(exc).splitlines()[0]})"
            return pending
        pending.accepted = False
        pending.reason = f"refused by the host: {str(exc).splitlines()[0]}"
        return pending
    if new.size != old.size:  # e.g. another joint count: never at run time
        pending.accepted = False
        pending.reason = (f"refused by the host: it changes the size of the packed parameters "
                          f"({old.size} -> {new.size} entries)")
        return pending
    changed = [i for i in range(old.size)
               if not (old[i] == new[i] or (math.isnan(old[i]) and math.isnan(new[i])))]
    if not changed:
        pending.accepted = True
        pending.reason = "nothing changes in the packed parameters (not sent)"
        pending.new_config = new_config
        return pending
    if len(changed) > proto.MAX_PARAMS:
        pending.accepted = False
        pending.reason = (f"refused by the host: it changes {len(changed)} packed entries, a "
                          f"frame carries at most {proto.MAX_PARAMS}")
        return pending
    pending.entries = tuple((i, float(new[i])) for i in changed)
    pending.new_config = new_config
    return pending


class UpdateSchedule:
    """The updates of a run, cycle by cycle: what to send with each frame, and the replies'
    verdicts.  An update whose frame or answer was lost goes again with the next frame."""

    def __init__(self, config, updates: list[ParamUpdate] | None) -> None:
        self.config = config
        self.todo = sorted(updates or [], key=lambda u: u.cycle)
        self.done: list[PendingUpdate] = []
        self.in_flight: list[PendingUpdate] = []

    def entries(self, k: int) -> tuple[tuple[int, float], ...]:
        """The packed entries to send with cycle ``k``'s frame (``()``: none)."""
        while not self.in_flight and self.todo and self.todo[0].cycle <= k:
            p = resolve(self.config, self.todo.pop(0))
            if p.accepted is not None:  # decided on the host (refused, or nothing to send)
                if p.accepted:
                    p.applied_at = k
                    self.config = p.new_config
                self.done.append(p)
                continue
            self.in_flight.append(p)
        if not self.in_flight:
            return ()
        self.in_flight[0].sent_at.append(k)
        return self.in_flight[0].entries

    def answer(self, k: int, reply: proto.Reply | None) -> PendingUpdate | None:
        """The verdict of cycle ``k``'s reply on the update it carried; returns the update
        when the target applied it."""
        if not self.in_flight or reply is None or self.in_flight[0].sent_at[-1:] != [k]:
            return None
        flags = reply.flags
        if not flags & (proto.FLAG_PARAM_APPLIED | proto.FLAG_PARAM_REJECTED):
            return None
        p = self.in_flight.pop(0)
        p.accepted = bool(flags & proto.FLAG_PARAM_APPLIED)
        p.applied_at = k if p.accepted else None
        p.reason = (p.reason + "; " if p.reason else "") + \
            ("applied by the target" if p.accepted else "refused by the target")
        self.done.append(p)
        if p.accepted and p.new_config is not None:
            self.config = p.new_config
        return p if p.accepted else None

    def records(self) -> list[dict[str, Any]]:
        """Every update's record, in order (those never sent too)."""
        out = [p.record() for p in self.done + self.in_flight]
        for u in self.todo:
            out.append({"name": u.name, "value": u.value, "cycle": u.cycle, "packed": [],
                        "sent_at": [], "applied_at": None, "accepted": None,
                        "reason": "the run ended before its cycle"})
        return out

    def applied(self) -> list[tuple[int, str, float]]:
        """``(cycle, config field, value)`` of every update the target applied."""
        return [(p.applied_at, _field(self.config, p.update.name), p.update.value)
                for p in self.done if p.accepted and p.applied_at is not None
                and p.new_config is not None]


def python_reference(scenario, n: int, applied: list[tuple[int, str, float]],
                     error_bound: float = 1.0e6):
    """The scenario's closed loop in Python with the same updates: ``HostPlant``, and an
    ``rfpt.Controller`` whose ``update`` runs at the cycles the
    target applied them (before that cycle's step).  Returns ``(q, u)`` per cycle (one axis:
    ``(n,)`` each; ``n_joints``: ``(n, n_joints)``)."""
    from ..controllers import Controller
    from ._plant import HostPlant

    ctrl = Controller(scenario.controller)
    plant = HostPlant(scenario, n)
    nj = plant.n_joints
    dt = float(scenario.controller.dt)
    at: dict[int, list[tuple[str, float]]] = {}
    for k, name, value in applied:
        at.setdefault(k, []).append((name, value))
    q_log, u_log = np.full((n, nj), np.nan), np.full((n, nj), np.nan)
    for k in range(n):
        t = k * dt
        y, q, dq, ddq = plant.sample(k, t)
        qn, dqn, ddqn = plant.nominal(t)
        for name, value in at.get(k, []):
            ctrl.update(**{name: value})
        if nj == 1:
            u = np.array([ctrl.step(float(y[0]), float(qn[0]), float(dqn[0]), float(ddqn[0]),
                                    dq=float(dq[0]), ddq=float(ddq[0]))])
        else:
            u = np.asarray(ctrl.step(y, qn, dqn, ddqn, dq=dq, ddq=ddq), dtype=float)
        plant.u_applied = plant.actuate(u)
        q_log[k], u_log[k] = q, u
        if not (np.all(np.isfinite(q)) and np.all(np.abs(qn - q) <= error_bound)):
            break
        plant.period(t)
    if nj == 1:
        return q_log[:, 0], u_log[:, 0]
    return q_log, u_log
