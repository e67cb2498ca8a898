"""``rfpt replay LOG --scenario S --out DIR``: the scenario's controller run offline on the
logged measurements.

Cycle ``i`` gives the controller the logged sample ``q_i`` and the reference at that cycle:
the logged one (``log.reference``, with its logged or differentiated derivatives), else the
scenario's trajectory at the controller's own instant ``k_i dt`` (``k_i`` the tick of the
stamp in the timing fit, ``dt`` the scenario's period: a controller that believes it runs at
``k dt``, as the firmware's timer gives it).  A controller with
``timing.controller_dt = "measured"`` also gets each sample's measured spacing.  Every cycle
records what the controller would have commanded, its desired and deformed accelerations
(eq. 14, eq. 15), its fault code and whether a guard had the adaptation off; beside them the
logged command, and the cycle timing fitted to the stamps (``rfpt.logs.fit_timing``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._output import json_safe
from ..controllers._common import DIVERGENCE_FAULTS, FAULT_ADAPTATION_OFF, FAULT_REASONS
from ._adapter import controller_stepper, scenario_dt, scenario_reference
from ._log import Log, LogError
from ._mapping import LogMapping, Signals, select
from ._output import staged
from ._timing import TimingFit, fit_timing

GUARD_FAULTS = (*DIVERGENCE_FAULTS, FAULT_ADAPTATION_OFF)
"""Fault codes that mean a guard switched the adaptation off (docs/guards.md)."""


@dataclass
class ReplayResult:
    """What the scenario's controller would have done on a log.

    Attributes
    ----------
    t : ndarray (N,)
        Sample stamps [s].
    q, q_ref, dq_ref, ddq_ref : ndarray (N, n)
        The samples and the reference given to the controller.
    u : ndarray (N, n)
        Its commands.
    u_logged : ndarray (N, n) or None
        The logged commands.
    ddq_des, ddq_def : ndarray (N, n)
        Desired (eq. 14) and deformed (eq. 15) accelerations.
    fault : ndarray (N,) of int
        Fault code of each cycle (0: healthy).
    joint_fault : ndarray (N, n) of int
        Per joint.
    guard : ndarray (N,) of bool
        A guard had the adaptation off (``GUARD_FAULTS``).
    timing : TimingFit
        The cycle timing of the stamps.
    signals : Signals
        The mapped log (joints, dropped rows, ...).
    reference_source : str
        ``"log"`` or ``"scenario"``.
    scenario : str
        The scenario's name.
    """

    t: np.ndarray
    q: np.ndarray
    q_ref: np.ndarray
    dq_ref: np.ndarray
    ddq_ref: np.ndarray
    u: np.ndarray
    u_logged: np.ndarray | None
    ddq_des: np.ndarray
    ddq_def: np.ndarray
    fault: np.ndarray
    joint_fault: np.ndarray
    guard: np.ndarray
    timing: TimingFit
    signals: Signals
    reference_source: str
    scenario: str
    extra: dict[str, Any] = field(default_factory=dict)

    def comparison(self) -> dict[str, Any]:
        """Replayed against logged commands: bit equality, max and RMS difference per joint."""
        if self.u_logged is None:
            return {"logged_command": False}
        d = self.u - self.u_logged
        bits = np.array_equal(np.ascontiguousarray(self.u).view(np.int64),
                              np.ascontiguousarray(self.u_logged).view(np.int64))
        scale = np.maximum(np.max(np.abs(self.u_logged), axis=0), 1e-300)
        return {"logged_command": True, "bit_equal": bool(bits),
                "max_abs_difference": [float(x) for x in np.max(np.abs(d), axis=0)],
                "rms_difference": [float(x) for x in np.sqrt(np.mean(d * d, axis=0))],
                "max_rel_difference": [float(x) for x in np.max(np.abs(d), axis=0) / scale],
                "cycles_differing": int(np.sum(np.any(d != 0, axis=1)))}

    def summary(self) -> dict[str, Any]:
        """The content of ``replay.json``."""
        codes, counts = np.unique(self.fault[self.fault != 0], return_counts=True)
        return {"scenario": self.scenario, "source": self.signals_source,
                "cycles": int(self.t.size), "rows": self.signals.rows,
                "dropped_nan_rows": self.signals.dropped, "joints": self.signals.joints,
                "reference": self.reference_source, "derived": self.signals.derived,
                "timing": self.timing.to_dict(), "commands": self.comparison(),
                "faults": {FAULT_REASONS.get(int(c), str(int(c))): int(n)
                           for c, n in zip(codes, counts, strict=True)},
                "guard_cycles": int(np.sum(self.guard))}

    @property
    def signals_source(self) -> str:
        return str(self.extra.get("source", ""))

    def to_xarray(self) -> Any:
        """The per-cycle series as an ``xarray.Dataset`` with dimensions ``t`` and ``joint``."""
        import xarray as xr

        j = ("t", "joint")
        data = {"q": (j, self.q, {"description": "logged sample the controller received"}),
                "q_reference": (j, self.q_ref), "dq_reference": (j, self.dq_ref),
                "ddq_reference": (j, self.ddq_ref),
                "u_replay": (j, self.u, {"description": "what the controller would have "
                                                        "commanded"}),
                "ddq_des": (j, self.ddq_des, {"description": "desired acceleration, eq. 14"}),
                "ddq_def": (j, self.ddq_def, {"description": "deformed acceleration, eq. 15"}),
                "joint_fault": (j, self.joint_fault.astype(np.int32)),
                "fault": ("t", self.fault.astype(np.int32),
                          {"description": "fault code of the cycle (0: healthy)"}),
                "guard": ("t", self.guard.astype(np.int8),
                          {"description": "1: a guard had the adaptation off"})}
        if self.u_logged is not None:
            data["u_logged"] = (j, self.u_logged, {"description": "the logged command"})
        ds = xr.Dataset(data, coords={"t": ("t", self.t, {"units": "s"}),
                                      "joint": ("joint", list(self.signals.joints))})
        ds.attrs["scenario"] = self.scenario
        ds.attrs["reference"] = self.reference_source
        return ds


def replay(log: Log, mapping: LogMapping, scenario: Any) -> ReplayResult:
    """Run ``scenario``'s controller on ``log`` (module docstring).

    Raises
    ------
    rfpt.logs.LogError
        A mapping that does not fit the log, a joint count other than the scenario's.
    """
    sig = select(log, mapping)
    st = controller_stepper(scenario)
    if sig.n_joints != st.n_joints:
        raise LogError(f"log.q: {sig.n_joints} joint(s) mapped ({', '.join(sig.joints)}), the "
                       f"scenario's controller has {st.n_joints}")
    dt = scenario_dt(scenario)
    tfit = fit_timing(sig.t, dt) if sig.t.size >= 4 else None
    if tfit is None:
        raise LogError(f"log: need at least 4 samples to replay, got {sig.t.size}")
    if sig.q_ref is not None:
        q_ref, dq_ref, ddq_ref, source = sig.q_ref, sig.dq_ref, sig.ddq_ref, "log"
    else:
        k = np.rint((sig.t - sig.t[0]) / tfit.dt)
        q_ref, dq_ref, ddq_ref = scenario_reference(scenario, k * dt)
        source = "scenario"
    n, nj = sig.t.size, st.n_joints
    u = np.empty((n, nj))
    des = np.empty((n, nj))
    dfm = np.empty((n, nj))
    fault = np.zeros(n, dtype=int)
    jf = np.zeros((n, nj), dtype=int)
    q = np.ascontiguousarray(sig.q)
    for i in range(n):
        spacing = float(sig.t[i] - sig.t[i - 1]) if i else None
        st.step(q[i], q_ref[i], dq_ref[i], ddq_ref[i], spacing)
        u[i] = st.u
        des[i] = st.ddq_des
        dfm[i] = st.ddq_def
        fault[i] = st.fault[0]
        jf[i] = st.joint_fault
    guard = np.isin(fault, GUARD_FAULTS)
    name = getattr(scenario, "name", "scenario")
    return ReplayResult(sig.t, sig.q, q_ref, dq_ref, ddq_ref, u, sig.u, des, dfm, fault, jf,
                        guard, tfit, sig, source, name, {"source": log.source})


def _figure(res: ReplayResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nj = res.u.shape[1]
    fig, axes = plt.subplots(3, nj, figsize=(4.5 * nj, 7.5), squeeze=False, sharex=True)
    t = res.t - res.t[0]
    for j in range(nj):
        ax = axes[0, j]
        if res.u_logged is not None:
            ax.plot(t, res.u_logged[:, j], lw=1.6, label="logged")
        ax.plot(t, res.u[:, j], lw=0.8, ls="--", label="replay")
        ax.set_title(f"command, {res.signals.joints[j]}")
        ax.legend(fontsize=7)
        ax = axes[1, j]
        ax.plot(t, res.ddq_des[:, j], lw=0.8, label="q''_des (eq. 14)")
        ax.plot(t, res.ddq_def[:, j], lw=0.8, label="q''_def (eq. 15)")
        ax.legend(fontsize=7)
        ax = axes[2, j]
        ax.plot(t, res.q_ref[:, j] - res.q[:, j], lw=0.8)
        ax.set_ylabel("q_ref - q")
        bad = np.flatnonzero(res.fault != 0)
        if bad.size:
            ax.plot(t[bad], np.zeros(bad.size), "r|", label="fault")
            ax.legend(fontsize=7)
        ax.set_xlabel("t - t0 [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _report(res: ReplayResult) -> str:
    s = res.summary()
    c = s["commands"]
    tm = s["timing"]
    lines = [f"# Replay of {s['source']} with {res.scenario}", "",
             f"- cycles: {s['cycles']} (rows {s['rows']}, NaN rows dropped: "
             f"{s['dropped_nan_rows']})",
             f"- joints: {', '.join(s['joints'])}; reference: {s['reference']}"
             + (f" (differentiated: {', '.join(s['derived'])})" if s["derived"] else ""),
             f"- timing fitted to the stamps: dt = {tm['dt']:.9g} s, jitter sigma = "
             f"{tm['jitter_sigma']:.3g} s, missed cycles {tm['missed']} of {tm['ticks']}, "
             f"model {tm['timing'] or 'ideal'}",
             f"- faults: {s['faults'] or 'none'}; guard (adaptation off) cycles: "
             f"{s['guard_cycles']}", ""]
    if c["logged_command"]:
        lines += ["| joint | max abs difference | RMS difference | max relative |",
                  "|---|---|---|---|"]
        for j, name in enumerate(s["joints"]):
            lines.append(f"| {name} | {c['max_abs_difference'][j]:.6g} | "
                         f"{c['rms_difference'][j]:.6g} | {c['max_rel_difference'][j]:.3g} |")
        lines += ["", f"Replayed commands bit for bit equal to the logged ones: "
                  f"**{c['bit_equal']}** ({c['cycles_differing']} cycles differ).", ""]
    else:
        lines += ["The log has no command to compare with (log.u not mapped).", ""]
    lines += ["![replay](replay.png)", "", "Files: `replay.json` (this summary), `replay.nc` "
              "(every cycle: t x joint), `replay.png`."]
    return "\n".join(lines) + "\n"


def write_replay(res: ReplayResult, out: str | Path) -> dict[str, Path]:
    """``report.md``, ``replay.json``, ``replay.nc`` and ``replay.png`` under ``out``
    (atomically: all or nothing)."""
    names = ("report.md", "replay.json", "replay.nc", "replay.png")
    with staged(out, "rfpt replay") as tmp:
        (tmp / "replay.json").write_text(json.dumps(json_safe(res.summary()), indent=1))
        res.to_xarray().to_netcdf(tmp / "replay.nc")
        _figure(res, tmp / "replay.png")
        (tmp / "report.md").write_text(_report(res))
    return {n: Path(out) / n for n in names}
