"""The setup rule with a per-joint model error from a recorded run (``rfpt setup --log LOG``,
``rfpt setup --probe SECONDS``; docs/robots.md §5, "The model error from a recorded run").

Without a log the rule ranks every joint's candidates under ``delta = gamma = +-MODEL_ERROR``
(the plant needs ``1 + delta`` times the model's inertia torque and ``1 + gamma`` times its bias
torque).  With one, ``rfpt.identify.estimate_model_error`` gives per joint the range of
``delta`` and of ``gamma``, and the rule ranks under the four corners of those ranges
(``JointRange.corners``) instead; a joint's range the log does not pin down (wider than
``+-MODEL_ERROR`` or reaching a scale of 0) stays ``+-MODEL_ERROR``.  Admissibility (the
linearized loop stable) keeps ``J = 1 / (1 +- MODEL_ERROR)`` and adds the identified range's
ends (``stability_responses``): a log narrows what the rule ranks by, never what it keeps
stable.

The probe (``probe_run``) is the run a user records on the robot before tuning it: the rule's
picks under ``+-MODEL_ERROR`` (the robust ones, within the torque budget) on the scenario's
reference for ``SECONDS``, with its sensor noise, seed ``scenario seed + PROBE_SEED_OFFSET``
(not the measuring run's noise), written as ``probe.csv`` in ``rfpt run``'s columns and read back
through the log readers like any log.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

MODEL_ERROR = 0.3
"""The model error the rule ranks candidates under without a log: the plant needs ``1 +
delta`` times the model's torque, ``delta = +-MODEL_ERROR`` (``J = 1 / (1 + delta)``)."""
RANGE_STEP = 0.01
"""An identified range's ends are rounded outwards to this step (joints with nearly the same
range share the loop's impulse responses)."""
PROBE_SEED_OFFSET = 1
"""The probe's noise seed is the scenario's seed plus this."""


@dataclass(frozen=True)
class JointRange:
    """One joint's model error the rule ranks under: ``delta`` (inertia) and ``gamma`` (bias
    torque) ranges, each ``(low, high)``."""

    delta: tuple[float, float]
    gamma: tuple[float, float]

    @property
    def corners(self) -> tuple[tuple[float, float], ...]:
        """``(delta, gamma)`` at the ranges' corners (the error is convex in ``gamma``; the
        ends of ``delta`` stand for its range)."""
        d0, d1 = self.delta
        g0, g1 = self.gamma
        if (d0, d1) == (g0, g1):  # the whole torque scaled: the two ends
            return ((d0, g0), (d1, g1))
        return ((d0, g0), (d0, g1), (d1, g0), (d1, g1))


DEFAULT_RANGE = JointRange((-MODEL_ERROR, MODEL_ERROR), (-MODEL_ERROR, MODEL_ERROR))
"""Every joint's range without a log."""


def _outward(lo: float, hi: float) -> tuple[float, float]:
    # outwards; an end already on the grid (to rounding) stays there
    return (math.floor(lo / RANGE_STEP + 1e-9) * RANGE_STEP,
            math.ceil(hi / RANGE_STEP - 1e-9) * RANGE_STEP)


def _identified(lo: float, hi: float) -> bool:
    """A range the log pins down: finite, above -1 (a positive scale), no wider than
    ``+-MODEL_ERROR``."""
    return math.isfinite(lo) and math.isfinite(hi) and lo > -1.0 and hi - lo <= 2 * MODEL_ERROR


def joint_ranges(estimate: Any, n: int) -> list[JointRange]:
    """Per joint the range the rule ranks under: ``estimate``'s (a
    ``rfpt.identify.ModelErrorEstimate``, ends rounded outwards to ``RANGE_STEP``), or
    ``DEFAULT_RANGE`` for every joint when ``estimate`` is None.  A ``delta`` or ``gamma`` range
    the log does not pin down (wider than ``+-MODEL_ERROR``, or reaching a scale of 0: a joint
    whose torque the friction or the noise carries) is ``+-MODEL_ERROR`` for that joint."""
    if estimate is None:
        return [DEFAULT_RANGE] * n
    out = []
    for d, g in zip(estimate.delta_range, estimate.gamma_range, strict=True):
        out.append(JointRange(_outward(*d) if _identified(*d) else DEFAULT_RANGE.delta,
                              _outward(*g) if _identified(*g) else DEFAULT_RANGE.gamma))
    return out


def stability_responses(ranges: Sequence[JointRange]) -> tuple[float, ...]:
    """The responses ``J`` a candidate must be stable at: 1, ``1 / (1 +- MODEL_ERROR)`` and
    the ends of every joint's identified ``delta`` range."""
    out = {1.0, 1.0 / (1.0 + MODEL_ERROR), 1.0 / (1.0 - MODEL_ERROR)}
    for r in ranges:
        out.update(1.0 / (1.0 + d) for d in r.delta)
    return tuple(sorted(out))


def probe_run(scenario: Any, picked_text: str, base_dir: Path, seconds: float,
              path: Path) -> Path:
    """Record the probe (module docstring) to ``path`` (a ``.csv``): ``picked_text``, the
    scenario's TOML with the rule's picks under ``+-MODEL_ERROR``, run for ``seconds`` [s]
    (noise seed: the scenario's + ``PROBE_SEED_OFFSET``)."""
    import tomllib

    from ..experiments._scenario import scenario_from_dict

    picked = scenario_from_dict(tomllib.loads(picked_text), base_dir)
    run = picked.simulate(seed=int(scenario.seed) + PROBE_SEED_OFFSET, duration=seconds)
    run.save(path)
    return path


def model_error_from_log(scenario: Any, log: str | Path, mapping: Any = None,
                         cutoff: float | None = None, fmt: str | None = None) -> Any:
    """``rfpt.identify.estimate_model_error`` of the scenario's controller model on the log
    ``log`` (``mapping`` a ``rfpt.logs.LogMapping``; default: ``rfpt run``'s columns
    ``t``, ``q_measured``, ``u_applied``)."""
    from ..identify._command import RFPT_CSV
    from ..identify._model_error import DEFAULT_CUTOFF, estimate_model_error
    from ..logs._mapping import mapping_from_dict, select
    from ..logs._readers import read_log

    data = read_log(str(log), fmt)
    sig = select(data, mapping if mapping is not None else mapping_from_dict(RFPT_CSV))
    return estimate_model_error(sig, scenario.dynamics[1], float(scenario.controller.dt),
                                cutoff=DEFAULT_CUTOFF if cutoff is None else cutoff,
                                source=str(log))


def print_model_error(estimate: Any) -> None:
    """One line per joint: the identified scales and the range the rule took."""
    print(f"model error from {estimate.source} ({estimate.seconds:.3g} s, {estimate.rows} rows "
          f"at {estimate.cutoff:g} Hz): the plant's torque per unit of the model's")
    used = joint_ranges(estimate, len(estimate.joints))
    for j, name in enumerate(estimate.joints):
        d, g = used[j].delta, used[j].gamma
        print(f"  {name[:22]:<22} inertia {estimate.inertia_scale[j]:.4f} +- "
              f"{estimate.inertia_se[j]:.2g} (delta {d[0]:+.2f}..{d[1]:+.2f}"
              f"{'' if _identified(*estimate.delta_range[j]) else ': not pinned down'}), bias "
              f"{estimate.bias_scale[j]:.4f} +- {estimate.bias_se[j]:.2g} (gamma "
              f"{g[0]:+.2f}..{g[1]:+.2f}"
              f"{'' if _identified(*estimate.gamma_range[j]) else ': not pinned down'}), "
              f"residual {estimate.residual_share[j]:.2%}")


__all__ = ["DEFAULT_RANGE", "JointRange", "MODEL_ERROR", "PROBE_SEED_OFFSET", "RANGE_STEP",
           "joint_ranges", "model_error_from_log", "print_model_error", "probe_run",
           "stability_responses"]
