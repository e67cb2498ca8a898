"""``rfpt compare`` on robots (a scenario whose plant has ``n > 1`` joints): the n-joint roster
and the comparison context.

Roster (the same bandwidth ``Lambda`` of eq. 14 for every controller, not tuned, as for one
axis):

- ``pid``: independent PID per joint, each joint's loop ``H~_jj q'' = u`` at a triple pole
  ``-Lambda`` on the model's inertia at the reference's start
  (``rfpt.controllers.JointPIDConfig.pole_placement``); tuned: the derivative filter, from
  ``T_f = T_d / 10``;
- ``ctc``: computed torque with the approximate model, no adaptation; nothing to tune;
- ``slotine_li``: the Slotine-Li adaptive controller (``lambda = Lambda``), where
  ``SlotineLiConfig`` accepts the scenario's model (read through the scenario schema,
  ``controller.kind = "slotine_li"``); tuned: the adaptation gain ``gamma`` from 3; left out
  with a note in the report otherwise;
- ``rfpt_*``: the scenario's RFPT (deformation, model, ``Lambda``, ``K_c``) in each variant;
  tuned: ``A_c K_c`` and ``tau`` (one value for all joints); the ``*_paper`` entries as the
  scenario gives them.

Context: the evaluation trajectories are the scenario's (kind ``cosine``: ``q_N = offset +
A (1 - cos 2 pi f t)``, from rest at the offset) and ``"unseen"`` (``2/3 A`` at ``1.5 f``); the
tuning trajectory ``2/3 A`` at ``0.7 f``; all start where the arm starts.  The noisy sensor is
the scenario's, or ``ROBOT_NOISE_SIGMA`` per joint when the scenario has none (the benchmark's
noise, docs/robots.md §3).  Metrics are the worst joint's; the report adds each joint's.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from ..controllers import CTCConfig, Guards, JointPIDConfig
from ..sim import Sensor

ROBOT_NOISE_SIGMA = 1.0e-4
"""Sensor noise [rad] of the noisy runs when the robot scenario has none (docs/robots.md §3)."""
ROBOT_CONTROLLER_NAMES = (
    "pid", "ctc", "slotine_li", "rfpt_exact_delay", "rfpt_lowpass_delay",
    "rfpt_double_compartment", "rfpt_double_compartment_aligned", "rfpt_exact_delay_paper",
    "rfpt_double_compartment_paper",
)
"""The n-joint roster, in report order (``slotine_li`` only where it takes the scenario)."""


def robot_context(scenario: Any, plant_name: str) -> Any:
    """The ``PlantContext`` of a robot scenario (module docstring).

    Raises
    ------
    ValueError
        For a trajectory other than ``cosine`` (the tuning and unseen trajectories are scaled
        copies of it).
    """
    from ..trajectories import Cosine
    from ._entries import PlantContext

    ref = scenario.trajectory
    if not isinstance(ref, Cosine):
        raise ValueError(f"rfpt compare: a robot scenario's trajectory.kind must be 'cosine' "
                         f"(the tuning and unseen trajectories are scaled copies of it), got "
                         f"{getattr(ref, 'kind', type(ref).__name__)!r}")
    amp = ref.amplitude * 2.0 / 3.0
    training = Cosine(amp, ref.frequency * 0.7, ref.offset)
    trajectories = {"cosine": ref, "unseen": Cosine(amp, ref.frequency * 1.5, ref.offset)}
    s = scenario.sensor
    noisy = s if (s.noise_sigma > 0 or s.quantum > 0) else Sensor(noise_sigma=ROBOT_NOISE_SIGMA)
    return PlantContext(plant_name, scenario, trajectories, training, noisy)


def _slotine_li(ctx: Any, lam: float) -> tuple[Callable[[float], Any] | None, str]:
    """A builder ``gamma -> SlotineLiConfig`` for the scenario through the scenario schema, or
    ``None`` and why the scenario's model is not one it takes."""
    from ..experiments import scenario_from_dict

    base = ctx.base
    source = base.source.get("controller", {})
    doc = copy.deepcopy(base.source)

    def build(gamma: float) -> Any:
        doc["controller"] = {"kind": "slotine_li", "lambda": lam, "gamma": float(gamma),
                             "dt": source.get("dt", ctx.dt)}
        if "model" in source:
            doc["controller"]["model"] = copy.deepcopy(source["model"])
        doc.pop("faults", None)
        return scenario_from_dict(doc, base.base_dir).controller

    try:
        build(3.0)
    except ValueError as exc:
        return None, (f"slotine_li left out: SlotineLiConfig does not take this scenario "
                      f"({str(exc).splitlines()[0]})")
    return build, ""


def robot_roster(ctx: Any) -> tuple[list[Any], list[str]]:
    """The n-joint roster of ``ctx`` (module docstring) and notes on left-out controllers."""
    from ._entries import Entry, Tunable, _span, rfpt_entries

    base = dataclasses.replace(ctx.rfpt, guards=Guards())
    lam_j = np.atleast_1d(np.asarray(base.lambda_, dtype=float))
    lam = float(lam_j[0]) if np.all(lam_j == lam_j[0]) else float(np.max(lam_j))
    model = ctx.base.dynamics[1]
    notes = []
    if model is None:
        raise ValueError("rfpt compare: a robot scenario needs a robot [controller.model] "
                         "(arm2 or pinocchio) for the PID pole placement")
    q0 = np.asarray(ctx.base.trajectory.sample(np.zeros(1))[0]).reshape(-1)
    inertias = np.diag(model.mass_matrix(q0))
    pid0 = JointPIDConfig.pole_placement(lam, inertias, dt=ctx.dt)
    t_f0 = 1.0 / (10.0 * lam)  # T_d / 10, T_d = K_d / K_p = 1 / Lambda
    lim = ctx.limits()

    def pid(v: dict[str, float]) -> JointPIDConfig:
        return JointPIDConfig(tuple(dataclasses.replace(
            j, derivative_filter_tau=v["derivative_filter_tau"], **lim) for j in pid0.joints))

    def ctc(v: dict[str, float]) -> CTCConfig:
        return CTCConfig(lambda_=base.lambda_, order=base.order, dt=ctx.dt,
                         derivatives=base.derivatives, model=base.model,
                         model_params=base.model_params, arm=base.arm,
                         n_joints=base.n_joints)

    tau0 = float(np.max(np.atleast_1d(np.asarray(base.tau, dtype=float))))
    entries = [
        Entry("pid", (_span("derivative_filter_tau", t_f0),), pid,
              "PID per joint, triple pole -Lambda on the model's inertia, filtered derivative"),
        Entry("ctc", (), ctc, "computed torque, approximate model, no adaptation"),
    ]
    sl, why = _slotine_li(ctx, lam)
    if sl is None:
        notes.append(why)
    else:
        entries.append(Entry("slotine_li", (Tunable("gamma", 3.0, 3.0 / 20.0, 60.0),),
                             lambda v: sl(v["gamma"]),
                             "Slotine-Li adaptive, same bandwidth, model as initial estimate"))
    entries += rfpt_entries(base, tau0, "the scenario's", reset_tau_acc=True)
    assert {e.name for e in entries} <= set(ROBOT_CONTROLLER_NAMES)
    return entries, notes
