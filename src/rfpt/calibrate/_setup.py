"""Realistic defaults for a robot: ``rfpt setup SCENARIO --out DIR`` (docs/robots.md §5).

From a robot scenario's sensor noise sigma, the joints' torque limits (the plant's
``torque_limit``, else the model URDF's effort limits) and its model, the setup rule
(``SETUP_RULE``) picks per joint the prescription's Lambda, the compartments' tau and
tau_acc, and one feedback variant, so that the **predicted** RMS torque -- the reference's own
(the model's inverse dynamics along it) and the noise-driven part (the noise-propagation
equation, ``noise_torque``) -- stays under ``TORQUE_SHARE`` of each joint's limit.

The noise-propagation equation (docs/robots.md §5, "The noise-propagation equation")
linearizes one joint's closed loop: the plant a double integrator answering the deformed
acceleration
(``J = H^-1 H~ = 1``), eq. 32 on the noisy samples, the variant's filters, eq. 14 and the
linear part of eq. 15.  Its steady-state covariance ``P = A P A^T + B B^T sigma^2`` (a discrete
Lyapunov equation) gives each joint's deformed-acceleration variance ``s_x,k^2``, and the
torque ``tau = H~(q) x`` maps them through the model's mass matrix:
``sigma_tau,j^2 = sum_k mean_q(H~_jk(q)^2) s_x,k^2``.  The predicted tracking error adds
the plant's joint friction that the model leaves out (``unmodelled_friction``) as the
acceleration disturbance ``-H~(q_N)^-1 (F sign(dq_N) + (D - D~) dq_N)`` along the reference.
The peaks -- of the error (the linear loop's reference-driven error plus the noise-driven
position) over the steady-state half and of each joint's torque (the reference's own plus the
noise) over the run -- are Rice's expected peaks with a moving mean from the same covariance
(``peak_level``); the predicted peak torque stays within ``PEAK_TORQUE_SHARE`` of each limit.
The model error the error is predicted under is +-``MODEL_ERROR`` on every joint, or per joint
the range identified from a recorded run (``setup_rule(..., model_error=...)``,
``_setup_model_error``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import ConfigError
from ..sim._saturation import SATURATION_WARN_SHARE, saturated_share, torque_limits
from ._noise_loop import (
    JointLoop,
    ReferenceInputs,
    loop_matrices,
    noise_gains,
    noise_statistics,
    noise_torque,
    noise_torque_correlation,
    peak_factor,
    peak_level,
    reference_error,
    reference_error_tail,
    spectral_radius,
)
from ._setup_model_error import MODEL_ERROR, JointRange, joint_ranges, stability_responses
from ._setup_text import set_keys, setup_text

TORQUE_SHARE = 0.3
"""The RMS torque of every joint (reference and noise) stays at most this share of the joint's
torque limit."""
DESIGN_MARGIN = 0.8
"""The rule keeps the predicted RMS torque within this share of ``TORQUE_SHARE`` (room for the
prediction's error: the linearization, the noise through the model's bias terms)."""
LAMBDAS = (6.0, 10.0, 16.0, 24.0)
"""Candidate Lambda [1/s] (eq. 14)."""
TAUS = (1e-3, 3e-3)
"""Candidate tau [s] of the position/velocity compartments."""
TAU_ACCS = (1e-3, 2e-3, 3e-3, 5e-3, 8e-3, 12e-3, 20e-3, 30e-3)
"""Candidate tau_acc [s] of the compartments on the (deformed, realized) acceleration pair."""
SETUP_VARIANTS = ("double_compartment_aligned", "lowpass_delay")
"""Variants the rule chooses between (the paper's ``double_compartment`` is lag-limited: its
reference passes unfiltered while the measured position is delayed, so it is predicted and
printed, not chosen)."""
MAX_RADIUS = 0.9995
"""A candidate is admissible when the linearized loop's spectral radius stays below this for
``J = 1 / (1 +- MODEL_ERROR)`` and ``J = 1``."""
PEAK_TORQUE_SHARE = 1.0
"""The predicted peak torque of every joint (``peak_level``: the expected maximum of
``|tau_ref(t) + noise|`` over the run, Rice's formula) stays at most this share of the joint's
torque limit."""
PEAK_TOLERANCE = 1e-3
"""The predicted error's peak (``peak_level``) is found to this share of the noise's standard
deviation."""
REFERENCE_STRIDE = 10
"""The model's mass matrix and bias torque are evaluated on every this-many-th control instant
of the reference (linear interpolation between)."""

SETUP_RULE = (
    "per joint j: feasible (Lambda, tau, tau_acc) = linearized loop stable (spectral radius < "
    f"{MAX_RADIUS}) for J in {{1, 1/(1 + {MODEL_ERROR}), 1/(1 - {MODEL_ERROR})}} (and the ends "
    "of a recorded run's identified range); "
    "budget: sqrt(rms(tau_ref,j)^2 + sigma_tau,j^2) <= "
    f"{DESIGN_MARGIN} * {TORQUE_SHARE} L_j (tau_ref the model's inverse dynamics along the "
    "reference, sigma_tau "
    "the noise-propagation equation); among feasible candidates the smallest predicted "
    "steady-state error: the expected peak over the steady-state half of |e_ref(t) + noise| "
    "(Rice's formula with a moving mean), e_ref the linear loop's reference-driven error under "
    f"the model error (+-{MODEL_ERROR}, or per joint the range identified from a recorded run) "
    "and the plant's joint friction the model leaves out, the noise-driven position of "
    "standard deviation s_q sigma; peak: the expected peak of "
    f"|tau_ref + noise| over the run <= {PEAK_TORQUE_SHARE} L_j; joints coupled through H~ are "
    "relaxed greedily (the joint contributing most to an over-budget joint takes its next quieter "
    "candidate); the variant with the smaller worst-joint predicted error/CTC ratio")
"""The setup rule in one sentence (printed by ``rfpt setup``)."""

@dataclass
class Candidate:
    """One joint's candidate and its predictions."""

    lambda_: float
    tau: float
    tau_acc: float
    s_x: float
    s_q: float
    rho_x: float = 0.0
    rho_q: float = 0.0
    error: float = math.nan


@dataclass
class SetupResult:
    """What the setup rule picked, with its predictions (per joint lists)."""

    variant: str
    lambda_: list[float]
    tau: list[float]
    tau_acc: list[float]
    torque_limit: list[float]
    reference_rms: list[float]
    predicted_noise_rms: list[float]
    predicted_rms: list[float]
    predicted_error: list[float]
    predicted_ctc_error: list[float]
    sigma: float
    reference_peak: list[float] = field(default_factory=list)
    """``max |tau_ref|`` per joint [N m] (the model's inverse dynamics along the reference)."""
    predicted_peak: list[float] = field(default_factory=list)
    """The expected peak of ``|tau_ref + noise|`` over the run per joint [N m]
    (``peak_level``)."""
    joint_names: list[str] = field(default_factory=list)
    variants: dict[str, float] = field(default_factory=dict)
    """Worst-joint predicted error / CTC's, per variant considered."""
    measured: dict[str, Any] = field(default_factory=dict)
    """``measure``'s numbers for the picks (empty: not measured)."""
    model_error: dict[str, Any] = field(default_factory=dict)
    """The identified model error the rule ranked under (``ModelErrorEstimate.to_dict``;
    empty: +-``MODEL_ERROR``)."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return dict(self.__dict__)


def _joint_limits(scenario: Any) -> np.ndarray:
    plant, model = scenario.dynamics
    n = scenario.n_joints
    lim = np.asarray(getattr(plant, "torque_limit", np.full(n, math.inf)), dtype=float)
    if lim.shape != (n,):
        lim = np.full(n, math.inf)
    pin_model = getattr(model, "model", None)
    effort = np.asarray(getattr(pin_model, "effortLimit", np.full(n, math.inf)), dtype=float)
    if effort.shape == (n,):
        effort = np.where(effort > 0.0, effort, math.inf)
        lim = np.where(np.isfinite(lim), lim, effort)
    return lim


def unmodelled_friction(scenario: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(coulomb, viscous)`` per joint: the plant's joint friction the controller's model
    leaves out -- a MuJoCo plant's friction loss [N m] (``dof_frictionloss``, with stiction)
    and its damping (``dof_damping``) less the model's (``damping``) [N m s]; zeros for other
    plants."""
    plant, model = scenario.dynamics
    n = scenario.n_joints
    mj = getattr(plant, "model", None)
    coulomb, viscous = np.zeros(n), np.zeros(n)
    if mj is not None and hasattr(mj, "dof_frictionloss") and mj.nv == n:
        coulomb = np.array(mj.dof_frictionloss, dtype=float)
        viscous = np.array(mj.dof_damping, dtype=float)
    own = np.asarray(getattr(model, "damping", np.zeros(n)), dtype=float)
    return coulomb, viscous - (own if own.shape == (n,) else 0.0)


def _along_reference(scenario: Any) -> dict[str, np.ndarray]:
    """The reference at every control instant and the model's quantities along it."""
    _, model = scenario.dynamics
    dt = float(scenario.controller.dt)
    steps = int(round(scenario.duration / dt))
    t = np.arange(steps) * dt
    q, dq, ddq = (np.asarray(a, dtype=float).reshape(steps, -1)
                  for a in scenario.trajectory.sample(t))
    idx = np.unique(np.r_[np.arange(0, steps, REFERENCE_STRIDE), steps - 1])
    n = q.shape[1]
    tau = np.empty((idx.size, n))
    bias = np.empty((idx.size, n))
    friction = np.empty((idx.size, n))
    coulomb, viscous = unmodelled_friction(scenario)
    coupling = np.zeros((n, n))
    for i, k in enumerate(idx):
        h = np.asarray(model.mass_matrix(q[k]), dtype=float)
        nb = np.asarray(model.inverse_dynamics(q[k], dq[k], np.zeros(n)), dtype=float)
        tau[i] = h @ ddq[k] + nb
        bias[i] = np.linalg.solve(h, nb)
        friction[i] = -np.linalg.solve(h, coulomb * np.sign(dq[k]) + viscous * dq[k])
        coupling += h * h
    coupling /= idx.size

    def full(a: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(np.arange(steps), idx, a[:, j]) for j in range(n)], 1)

    bias_full, friction_full = full(bias), full(friction)
    inputs = [ReferenceInputs(q[:, j], dq[:, j], ddq[:, j], bias_full[:, j],
                              friction_full[:, j]) for j in range(n)]
    return {"q": q, "dq": dq, "ddq": ddq, "tau": tau, "tau_full": full(tau),
            "bias": bias_full, "coupling": coupling, "inputs": inputs}


def _gain(controller: Any) -> float:
    return float(-controller.b_c * controller.a_c * controller.k_c)


def _candidates(variant: str, dt: float, order: int, gain: float,
                responses: Sequence[float]) -> list[Candidate]:
    """The admissible candidates of a variant (stable at every response ``J`` of
    ``responses``), with their noise gains (the same for every joint)."""
    out = []
    for lam in LAMBDAS:
        for tau in TAUS:
            for tau_acc in TAU_ACCS:
                loop = JointLoop(variant, lam, tau, tau_acc, dt, order, gain)
                if any(spectral_radius(loop, r) >= MAX_RADIUS for r in responses):
                    continue
                out.append(Candidate(lam, tau, tau_acc, *noise_statistics(loop)))
    return out


def _score(variant: str, cand: Candidate, ref: dict[str, np.ndarray], j: int, dt: float,
           order: int, gain: float, sigma: float) -> float:
    """The predicted steady-state error of joint ``j`` with a candidate."""
    loop = JointLoop(variant, cand.lambda_, cand.tau, cand.tau_acc, dt, order, gain)
    return _worst(loop, ref, j, sigma * cand.s_q, cand.rho_q)


def _worst(loop: JointLoop, ref: dict[str, Any], j: int, s_q: float, rho_q: float) -> float:
    """The expected peak of |e_ref(t) + noise| of joint ``j`` over the steady-state half
    (``peak_level``: the linear loop's reference-driven error ``e_ref`` as the moving mean,
    the noise-driven position of standard deviation ``s_q``, correlation ``rho_q``) at the
    worst corner of its model error."""
    r: JointRange = ref["ranges"][j]
    worst = 0.0
    for d, g in r.corners:
        tail = reference_error_tail(loop, ref["inputs"][j], d, g)
        if not np.all(np.isfinite(tail)):
            return math.inf
        worst = max(worst, peak_level(tail, s_q, rho_q, tol=PEAK_TOLERANCE))
    return worst


def _predicted_peaks(ref: dict[str, np.ndarray], chosen: Sequence[Candidate],
                     sigma: float) -> np.ndarray:
    """Per joint the expected peak of ``|tau_ref(t) + noise|`` over the run [N m]
    (``peak_level``, the noise torque's correlation ``noise_torque_correlation``)."""
    sx = [c.s_x for c in chosen]
    noise = noise_torque(ref["coupling"], sx, sigma)
    rho = noise_torque_correlation(ref["coupling"], sx, [c.rho_x for c in chosen])
    return np.array([peak_level(ref["tau_full"][:, j], float(noise[j]), float(rho[j]))
                     for j in range(len(chosen))])


def _ctc_error(ref: dict[str, np.ndarray], j: int, lam: float, dt: float, order: int,
               sigma: float) -> float:
    loop = JointLoop("exact_delay", lam, dt, dt, dt, order, 0.0, adaptive=False)
    _, s_q, _, rho_q = noise_statistics(loop)
    return _worst(loop, ref, j, sigma * s_q, rho_q)


def _pick(variant: str, scenario: Any, ref: dict[str, np.ndarray], limits: np.ndarray,
          sigma: float) -> SetupResult:
    ctrl = scenario.controller
    dt, order, gain = float(ctrl.dt), int(ctrl.order), _gain(ctrl)
    n = scenario.n_joints
    ref_rms = np.sqrt(np.mean(ref["tau"] ** 2, axis=0))
    over = np.flatnonzero(ref_rms > TORQUE_SHARE * DESIGN_MARGIN * limits)
    if over.size:
        j = int(over[0])
        raise ConfigError(f"trajectory (joint {j})",
                          f"a reference whose RMS torque (the model's inverse dynamics) stays "
                          f"within {TORQUE_SHARE * DESIGN_MARGIN:.0%} of the torque limit "
                          f"{limits[j]:g} N m; "
                          f"slow it down", f"{ref_rms[j]:.4g} N m")
    ref_peak = np.max(np.abs(ref["tau_full"]), axis=0)
    over = np.flatnonzero(ref_peak > PEAK_TORQUE_SHARE * limits)
    if over.size:
        j = int(over[0])
        raise ConfigError(f"trajectory (joint {j})",
                          f"a reference whose peak torque (the model's inverse dynamics) stays "
                          f"within {PEAK_TORQUE_SHARE:.0%} of the torque limit {limits[j]:g} N m; "
                          f"slow it down", f"{ref_peak[j]:.4g} N m")
    share = TORQUE_SHARE * DESIGN_MARGIN
    budget = np.sqrt(np.maximum((share * limits) ** 2 - ref_rms ** 2, 0.0))
    base = _candidates(variant, dt, order, gain, stability_responses(ref["ranges"]))
    if not base:
        raise ConfigError("controller", "a loop the rule's candidates stabilize under the "
                          "model error", variant)
    lists = []
    own = sigma * np.sqrt(np.diag(ref["coupling"]))
    for j in range(n):
        # a candidate whose noise alone, through the joint's own inertia, is over the budget
        # can never be picked for this joint: not scored (the quietest always is)
        quiet = min(c.s_x for c in base)
        cands = [dataclasses.replace(c) for c in base
                 if own[j] * c.s_x <= budget[j] or c.s_x == quiet]
        for c in cands:
            c.error = _score(variant, c, ref, j, dt, order, gain, sigma)
        cands.sort(key=lambda c: (c.error, c.s_x))
        # the front: each next candidate quieter than every better one (stepping down the
        # list trades the least error for less noise)
        front, quietest = [], math.inf
        for c in cands:
            if c.s_x < quietest:
                front.append(c)
                quietest = c.s_x
        lists.append(front)
    pick = [0] * n
    while True:
        sx = np.array([lists[j][pick[j]].s_x for j in range(n)])
        pred = noise_torque(ref["coupling"], sx, sigma)
        peak = _predicted_peaks(ref, [lists[j][pick[j]] for j in range(n)], sigma)
        over = np.maximum(pred / np.maximum(budget, 1e-300),
                          peak / (PEAK_TORQUE_SHARE * limits))
        bad = np.flatnonzero(over > 1.0 + 1e-12)
        if not bad.size:
            break
        j = int(bad[np.argmax(over[bad])])
        contrib = ref["coupling"][j] * (sigma * sx) ** 2
        for k in np.argsort(-contrib):
            if pick[k] + 1 < len(lists[k]):
                pick[k] += 1
                break
        else:
            raise ConfigError("sensor.noise_sigma",
                              f"a noise the rule can filter within "
                              f"{TORQUE_SHARE * DESIGN_MARGIN:.0%} of the "
                              f"torque limits (joint {j}: {pred[j]:.3g} N m noise-driven "
                              f"against a budget of {budget[j]:.3g} N m, peak {peak[j]:.3g} "
                              f"N m against {PEAK_TORQUE_SHARE:.0%} of {limits[j]:g} N m, at "
                              f"the quietest candidate)", sigma)
    chosen = [lists[j][pick[j]] for j in range(n)]
    noise = noise_torque(ref["coupling"], [c.s_x for c in chosen], sigma)
    ctc = [_ctc_error(ref, j, chosen[j].lambda_, dt, order, sigma) for j in range(n)]
    names = list(getattr(scenario.dynamics[1], "joint_names", []) or [])
    return SetupResult(
        variant=variant, lambda_=[c.lambda_ for c in chosen], tau=[c.tau for c in chosen],
        tau_acc=[c.tau_acc for c in chosen], torque_limit=[float(v) for v in limits],
        reference_rms=[float(v) for v in ref_rms], predicted_noise_rms=[float(v) for v in noise],
        predicted_rms=[float(v) for v in np.sqrt(ref_rms ** 2 + noise ** 2)],
        predicted_error=[c.error for c in chosen], predicted_ctc_error=ctc, sigma=sigma,
        reference_peak=[float(v) for v in ref_peak],
        predicted_peak=[float(v) for v in _predicted_peaks(ref, chosen, sigma)],
        joint_names=names)


def setup_rule(scenario: Any, variants: Sequence[str] = SETUP_VARIANTS,
               model_error: Any = None) -> SetupResult:
    """Apply the setup rule (``SETUP_RULE``) to a robot scenario (an RFPT controller with a
    robot model: ``[controller.model] kind = "pinocchio"`` or ``arm2``); ``model_error``: a
    ``rfpt.identify.ModelErrorEstimate`` from a recorded run (the rule then ranks each joint
    under its identified range instead of +-``MODEL_ERROR``; ``_setup_model_error``).

    Raises
    ------
    ConfigError
        Not a robot RFPT scenario, a joint without a finite torque limit, a reference that
        alone needs more than ``TORQUE_SHARE`` of a limit, or noise no candidate filters
        within the budget (one line naming the field).
    """
    from ..controllers import RFPTConfig

    plant, model = scenario.dynamics
    if model is None or plant is None or not isinstance(scenario.controller, RFPTConfig):
        raise ConfigError("controller", "an rfpt controller with a robot model "
                          "([controller.model] kind = 'pinocchio' or 'arm2') on a robot plant",
                          type(scenario.controller).__name__)
    limits = _joint_limits(scenario)
    bad = np.flatnonzero(~np.isfinite(limits))
    if bad.size:
        raise ConfigError(f"plant.torque_limit[{int(bad[0])}]",
                          "a finite torque limit (the plant's torque_limit or the URDF's "
                          "effort limit)", float(limits[bad[0]]))
    sigma = float(scenario.sensor.noise_sigma)
    ref = _along_reference(scenario)
    ref["ranges"] = joint_ranges(model_error, scenario.n_joints)
    results, errors = {}, []
    for v in variants:  # a variant no candidate fits within the budget drops out
        try:
            results[v] = _pick(v, scenario, ref, limits, sigma)
        except ConfigError as exc:
            errors.append(exc)
    if not results:
        raise errors[0]
    ratios = {v: max(e / c for e, c in zip(r.predicted_error, r.predicted_ctc_error,
                                            strict=True))
              for v, r in results.items()}
    best = min(ratios, key=ratios.get)
    out = results[best]
    out.variants = {v: float(x) for v, x in ratios.items()}
    out.model_error = {} if model_error is None else model_error.to_dict()
    return out


def measure(scenario: Any, duration: float | None = None) -> dict[str, Any]:
    """Run ``scenario`` with its noise and noise-free (``duration`` [s], default its own):
    per joint the measured noise-driven RMS torque (``measured_noise_torque``'s rule), the RMS
    applied torque, the peak commanded torque (``peak``: what ``predicted_peak`` predicts), the
    steady-state max error, and the share of saturated cycles."""
    noisy = scenario.simulate(duration=duration)
    clean = scenario.with_overrides({"sensor.noise_sigma": 0.0}).simulate(duration=duration)
    d = (noisy.u_applied - clean.u_applied).reshape(noisy.u_applied.shape[0], -1)
    u = noisy.u_applied.reshape(d.shape)
    limits = torque_limits(scenario)
    return {
        "duration": float(scenario.duration if duration is None else duration),
        "noise_rms": [float(v) for v in np.sqrt(np.nanmean(d[d.shape[0] // 2:] ** 2, axis=0))],
        "rms": [float(v) for v in np.sqrt(np.nanmean(u ** 2, axis=0))],
        "peak": [float(v) for v in np.nanmax(np.abs(
            noisy.u_command.reshape(d.shape)), axis=0)],
        "steady_state_max_error": [float(v) for v in noisy.steady_state_max_error],
        "saturated_share": 0.0 if limits is None else saturated_share(
            noisy.u_command, limits[1], limits[0]),
        "diverged": bool(noisy.diverged),
    }


def measured_noise_torque(scenario: Any, duration: float | None = None) -> np.ndarray:
    """The measured noise-driven RMS torque per joint [N m] (what ``noise_torque`` predicts):
    the RMS over the run's second half of the applied torque with the scenario's noise minus
    that of the same run noise-free."""
    return np.array(measure(scenario, duration)["noise_rms"])


def setup_scenario(path: str | Path, out: str | Path, *, measure: float | None = None,
                   log: str | Path | None = None, mapping: Any = None,
                   probe: float | None = None, cutoff: float | None = None, fmt: str | None = None
                   ) -> tuple[SetupResult, dict[str, Path]]:
    """Apply the rule to the scenario file (or shipped name) ``path``, measure the result
    (``measure`` simulated seconds, default the scenario's duration, 0: none) and write
    ``out/NAME.toml`` and ``out/setup.json`` (the folder replaced as a whole).  With ``log``
    (a recorded run, ``mapping`` its ``rfpt.logs.LogMapping``, ``fmt`` its format) or
    ``probe`` (seconds of a probe run recorded first, written as ``out/probe.csv``) the rule
    ranks under the model error identified from it (``cutoff`` [Hz] of its filter)."""
    import json
    import tempfile
    import tomllib

    from .._output import output_folder, write_text
    from ..experiments import load_scenario
    from ..experiments._scenario import SCENARIO_DIR, scenario_from_dict
    from ._setup_model_error import model_error_from_log, probe_run

    p = Path(path)
    if not p.exists():
        p = SCENARIO_DIR / f"{p.name.removesuffix('.toml')}.toml"
    scenario = load_scenario(path)
    source = p.read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory() as tmp:
        if probe is not None:
            log = probe_run(scenario, setup_text(setup_rule(scenario), source), p.parent,
                            probe, Path(tmp) / "probe.csv")
        estimate = None if log is None else model_error_from_log(scenario, log, mapping,
                                                                 cutoff, fmt)
        if probe is not None:
            estimate.source = "probe.csv"
            probe_text = Path(log).read_text(encoding="utf-8")
    result = setup_rule(scenario, model_error=estimate)
    text = setup_text(result, source)
    picked = scenario_from_dict(tomllib.loads(text), p.parent)  # the written file reads
    if measure is None or measure > 0.0:
        result.measured = globals()["measure"](picked, measure)
    out = Path(out)
    name = f"{p.stem}.toml"
    with output_folder(out, command="rfpt setup") as folder:
        write_text(folder / name, text)
        write_text(folder / "setup.json", json.dumps(result.to_dict(), indent=2) + "\n")
        if probe is not None:
            write_text(folder / "probe.csv", probe_text)
    written = {"scenario": out / name, "setup": out / "setup.json"}
    return result, written | ({"probe": out / "probe.csv"} if probe is not None else {})


def print_setup(result: SetupResult) -> None:
    """The rule's picks per joint, the prediction beside the measured value."""
    m = result.measured
    print(f"setup rule: variant {result.variant} (worst joint's predicted error / CTC's: "
          + ", ".join(f"{v} {r:.2f}" for v, r in result.variants.items())
          + f"); sigma = {result.sigma:g} rad; RMS torque within {TORQUE_SHARE:.0%} of each "
          f"limit (predicted within {DESIGN_MARGIN:g} of it), predicted peak within "
          f"{PEAK_TORQUE_SHARE:.0%}")
    head = (f"{'joint':<22} {'lambda':>6} {'tau':>6} {'tau_acc':>7} {'limit':>7} {'ref rms':>8} "
            f"{'noise rms pred':>14}" + (f" {'meas':>8}" if m else "")
            + f" {'rms pred':>9}" + (f" {'meas':>8} {'share':>6}" if m else "")
            + f" {'peak pred':>9}" + (f" {'meas':>8} {'share':>6}" if m and "peak" in m else ""))
    print(head)
    for j in range(len(result.lambda_)):
        name = result.joint_names[j] if j < len(result.joint_names) else f"joint {j}"
        row = (f"{name[:22]:<22} {result.lambda_[j]:>6g} {result.tau[j] * 1e3:>4g}ms "
               f"{result.tau_acc[j] * 1e3:>5g}ms {result.torque_limit[j]:>7g} "
               f"{result.reference_rms[j]:>8.3g} {result.predicted_noise_rms[j]:>14.3g}")
        if m:
            row += f" {m['noise_rms'][j]:>8.3g}"
        row += f" {result.predicted_rms[j]:>9.3g}"
        if m:
            row += f" {m['rms'][j]:>8.3g} {m['rms'][j] / result.torque_limit[j]:>6.1%}"
        if result.predicted_peak:
            row += f" {result.predicted_peak[j]:>9.3g}"
        if m and "peak" in m:
            row += f" {m['peak'][j]:>8.3g} {m['peak'][j] / result.torque_limit[j]:>6.1%}"
        print(row)
    if m:
        print(f"measured ({m['duration']:g} s): saturated cycles {m['saturated_share']:.2%}, "
              f"steady-state max error per joint "
              + ", ".join(f"{e:.3g}" for e in m["steady_state_max_error"]) + " rad"
              + (" (diverged)" if m["diverged"] else ""))


__all__ = ["DESIGN_MARGIN", "JointLoop", "MODEL_ERROR", "PEAK_TORQUE_SHARE",
           "SATURATION_WARN_SHARE", "SETUP_RULE",
           "SetupResult", "TORQUE_SHARE", "loop_matrices", "measure", "measured_noise_torque",
           "noise_gains", "noise_statistics", "noise_torque", "peak_factor", "peak_level",
           "print_setup", "reference_error", "saturated_share", "set_keys",
           "setup_rule", "setup_scenario", "setup_text", "spectral_radius", "torque_limits",
           "unmodelled_friction"]
