"""Golden vectors of the n-joint controller for the C core (firmware/src/rfpt.c, rfpt_step_n).

A run drives ``Controller`` on the closed-form benchmark arm with seeded
noise and injected NaN samples (one joint bridged, then both lost), and records each cycle's
inputs and what the compiled step returned (the torques of the closed-form arm model, or, for
``model = "external"``, the deformed accelerations the caller's model maps) with the fault
code.  The C replay must
reproduce them bit for bit in double precision (host and emulated Cortex-M7:
firmware/target/main.c, which unpacks each run's parameters with rfpt_params_unpack).

A robot scenario's run (``scenario_golden_run``, ``rfpt export c --golden`` of a URDF robot)
has the same layout: the scenario's own closed loop with the controller the firmware runs (the
rigid-body table model in place of Pinocchio's; in C ``rfpt_rnea_model``, the hook the target
gives a block of model kind ``RFPT_MODEL_USER``), its logged inputs stepped through the
per-step ``Controller``.

File layout (little-endian float64): per run a header ``[MAGIC, VERSION, n_joints, n_cycles,
n_params, 0, 0, 0]``, the parameters, then ``n_cycles`` rows ``q[n], q_nom[n], dq_nom[n],
ddq_nom[n], tau[n], fault``; after the last run one word ``0``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..controllers import Controller, JointRFPTConfig
from ..controllers._guards import Guards
from ..plants._arm2 import Arm2Model, Arm2Parameters
from ..robots._loop import Arm2Plant, CosineTrajectory

MAGIC = 4835.0
VERSION = 1.0
HEADER = 8

URDF_FLOAT_TOLERANCE = 2e-2
"""The float build's stated tolerance for a URDF robot's vectors (the UR5 table model,
docs/firmware.md): the largest torque error of the open-loop replay relative to the run's full
scale (its largest torque); ``firmware/run-qemu-tests.sh --joints-tolerance`` defaults to it."""

URDF_FLOAT_CLOSED_LOOP_SHARE = 5e-3
"""The float firmware's stated closed-loop error for a URDF robot (the UR5 table model,
docs/firmware.md): each joint's largest ``|u_float - u_double|`` over the scenario's closed
loop (the float build in the loop, the double one's reference), relative to that joint's torque
limit (the URDF's effort limit)."""


def golden_configs() -> list[JointRFPTConfig]:
    """The configurations the firmware tests replay: every variant in both forms, the rational
    sigmoid, CTC."""
    out = [JointRFPTConfig(variant=v, deformation=d)
           for v in ("exact_delay", "double_compartment", "double_compartment_aligned")
           for d in ("projection", "componentwise")]
    out.append(JointRFPTConfig(sigmoid="rational", order=4, lambda_=(12.0, 18.0)))
    out.append(JointRFPTConfig(adaptive=False))
    # the runtime guards: a runaway deformation (wrong B_c) caught and re-armed; implausible
    # jumps bridged; saturation
    out.append(JointRFPTConfig(b_c=1.0, guards=Guards(max_deformation=5e4, rearm_cycles=40)))
    out.append(JointRFPTConfig(deformation="componentwise", guards=Guards(
        max_jump=0.05, u_limit=60.0, max_saturated_cycles=3, growth_floor=50.0,
        growth_cycles=4, max_error=0.2, rearm_cycles=30)))
    # the tracking-error guard trips, and after each re-arm waits until |e| is back in bound
    out.append(JointRFPTConfig(variant="exact_delay", guards=Guards(max_error=2e-3,
                                                                    rearm_cycles=15)))
    # no model (tau = the deformed accelerations): only IEEE-exact operations (+ tanh)
    out.append(JointRFPTConfig(model="external", sigmoid="rational"))
    out.append(JointRFPTConfig(model="external", variant="double_compartment_aligned",
                               deformation="componentwise"))
    return out


def _block(cfg, rows: np.ndarray) -> np.ndarray:
    """A run's block: header, packed parameters (as the firmware runs them), rows."""
    from ._header import packed_parameters

    p = packed_parameters(cfg)
    header = np.array([MAGIC, VERSION, cfg.n_joints, rows.shape[0], p.size, 0, 0, 0],
                      dtype=float)
    return np.concatenate([header, p, rows.ravel()])


def _fault(ctrl: Controller) -> int:
    """The fault code ``rfpt_step_n`` returns for the cycle just stepped."""
    return ctrl.fault[0] if ctrl.fault else 0


def scenario_golden_run(scenario, config, n_cycles: int | None = None) -> np.ndarray:
    """One run's block of the golden file from a robot scenario's own closed loop.

    The scenario runs (its plant, trajectory, sensor noise of its seed, faults) with
    ``config`` as its controller, for ``n_cycles`` control cycles (default: its duration);
    its log gives each cycle's sampled positions and nominal samples.  The per-step
    ``Controller`` of ``config`` is stepped on them and must return the logged commands bit
    for bit (the one loop and the per-step controller are the same code); its outputs and
    fault codes are the rows.

    Parameters
    ----------
    scenario : rfpt.experiments.Scenario
        A robot scenario.
    config : RFPTConfig or CTCConfig
        The controller the firmware runs, e.g. the scenario's with the rigid-body table model
        (``RigidBodyModel``) in place of Pinocchio's.
    n_cycles : int, optional
        Control cycles of the run.

    Raises
    ------
    ConfigError
        A controller that reads measured derivatives (``derivatives = "measured"``: the golden
        rows carry positions only).
    RuntimeError
        The per-step controller does not reproduce the logged run (a cycle the firmware's
        ``rfpt_step_n`` alone does not make: saturation fed back by ``applied``, timing).
    """
    import dataclasses

    from .._validate import ConfigError
    from ._golden import GoldenReplayError

    if getattr(config, "derivatives", "backward_difference") != "backward_difference":
        raise ConfigError("controller.derivatives", "'backward_difference' for robot golden "
                          "vectors (the rows carry sampled positions only)",
                          config.derivatives)
    n = config.n_joints
    duration = None if n_cycles is None else n_cycles * float(config.dt)
    result = dataclasses.replace(scenario, controller=config).simulate(duration=duration)
    keep = np.isfinite(result.data[:, 0])
    if n_cycles is not None:
        keep[n_cycles:] = False
    qm, qn, dqn, ddqn, u = (result.column(c)[keep].reshape(-1, n) for c in
                            ("q_measured", "q_nominal", "dq_nominal", "ddq_nominal",
                             "u_command"))
    ctrl = Controller(config)
    rows = np.zeros((qm.shape[0], 5 * n + 1))
    for k in range(qm.shape[0]):
        out = np.asarray(ctrl.step(qm[k], qn[k], dqn[k], ddqn[k]), dtype=float)
        same = (out == u[k]) | (np.isnan(out) & np.isnan(u[k]))
        if not np.all(same):
            j = int(np.flatnonzero(~same)[0])
            raise GoldenReplayError(f"joint {j}, cycle", k, out[j], u[k][j])
        rows[k] = np.concatenate([qm[k], qn[k], dqn[k], ddqn[k], out, [_fault(ctrl)]])
    return _block(config, rows)


def golden_run(cfg: JointRFPTConfig, n_cycles: int = 400, seed: int = 1,
               sigma: float = 1e-4) -> np.ndarray:
    """One run's block of the golden file (module docstring)."""
    n = cfg.n_joints
    ctrl = Controller(cfg)
    external = Arm2Model(cfg.arm) if cfg.model in ("none", "external") else None
    plant = Arm2Plant(Arm2Parameters(), cfg.dt, 4)
    plant.reset()
    rng = np.random.default_rng(seed)
    t = np.arange(n_cycles) * cfg.dt
    qn, dqn, ddqn = CosineTrajectory().sample(t)
    rows = np.zeros((n_cycles, 5 * n + 1))
    for k in range(n_cycles):
        y = plant.q + sigma * rng.standard_normal(n)
        if 100 <= k < 103:
            y[0] = math.nan  # bridged (joint 0's deformation held)
        if 250 <= k < 257:
            y[1] = math.inf  # beyond MAX_SUBSTITUTED: lost, restart
        if k == 320:
            y[0] += 0.3  # a spike (implausible where guards.max_jump is set)
        # what the compiled step returns: the torques, or (no model) the deformed accelerations
        out = ctrl.step(y, qn[k], dqn[k], ddqn[k])
        fault = ctrl.fault[0] if ctrl.fault else 0
        tau = out
        if external is not None:  # the caller's model maps them to torques
            d = ctrl.joint_diagnostics
            tau = external.inverse_dynamics(d["q_used"], d["dq_used"], d["ddq_def"])
        rows[k] = np.concatenate([y, qn[k], dqn[k], ddqn[k], out, [fault]])
        plant.step(tau)
    p = cfg.pack()
    header = np.array([MAGIC, VERSION, n, n_cycles, p.size, 0, 0, 0], dtype=float)
    return np.concatenate([header, p, rows.ravel()])


def golden_vectors(configs: list[JointRFPTConfig] | None = None, n_cycles: int = 400
                   ) -> np.ndarray:
    """Every run's block, then the end word."""
    configs = golden_configs() if configs is None else configs
    return np.concatenate([golden_run(c, n_cycles) for c in configs] + [np.zeros(1)])


def save_golden_vectors(path: str | Path, n_cycles: int = 400) -> Path:
    """Write ``golden_vectors`` as little-endian float64 (``vectors.bin``)."""
    from .._output import write_bytes

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_bytes(path, golden_vectors(n_cycles=n_cycles).astype("<f8").tobytes())
