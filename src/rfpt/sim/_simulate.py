"""Python entry point of the compiled closed loop."""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import replace

import numpy as np

from .. import _validate as check
from ..controllers import ControllerConfig, controller_kind
from ..plants._user import (
    PLANT_COMPILED,
    PLANT_PYTHON,
    CheckedRhs,
    PythonRhs,
    UserCodeError,
)
from ..trajectories._base import compiled_reference
from ._faults import Faults, injected_schedule, merge_schedules
from ._loop import n_log, n_metrics
from ._plant import Plant
from ._plant_outputs import check_relative_degree
from ._result import SimulationResult
from ._run import divergence_bound, run_closed_loop
from ._saturation import loop_actuator
from ._sensor_actuator import Actuator, Sensor
from ._timing import Timing
from ._trajectory import Trajectory


def log_bytes(n_steps: int, log_every: int = 1, n_joints: int = 1) -> int:
    """Bytes of the time series (``n_log(n_joints)`` float64 columns) of a run of ``n_steps``
    cycles."""
    return (n_steps + log_every - 1) // log_every * n_log(n_joints) * 8


def controller_dt_index(controller: object) -> int:
    """Index of the control period ``dt`` in a controller's packed parameter array.

    RFPT and CTC configs keep it at ``P_DT``; another config declares it with a
    ``dt_param_index`` attribute.  Needed for ``timing.controller_dt = "measured"``.
    """
    from ..controllers import CTCConfig, RFPTConfig
    from ..controllers._rfpt_layout import P_DT

    if isinstance(controller, RFPTConfig | CTCConfig):
        return P_DT
    index = getattr(controller, "dt_param_index", None)
    if index is None:
        raise ValueError(f"timing.controller_dt = 'measured': controller "
                         f"{type(controller).__name__} does not declare where its dt lives "
                         f"(a dt_param_index attribute)")
    return int(index)


def simulate(plant: Plant, controller: ControllerConfig, trajectory: Trajectory,
             duration: float, *, sensor: Sensor | None = None, actuator: Actuator | None = None,
             seed: int = 0, substeps: int = 4, injected: dict[int, float] | None = None,
             error_bound: float = 1.0e6, log_every: int = 1,
             timing: Timing | None = None, faults: Faults | None = None) -> SimulationResult:
    """Run one sampled-data closed loop in compiled code.

    Parameters
    ----------
    plant : Plant
        E.g. ``van_der_pol_plant``.
    controller : RFPTConfig or CTCConfig
        Its ``dt`` is the control period.
    trajectory : Trajectory
        Nominal trajectory.
    duration : float
        Simulated time [s]; ``round(duration / dt)`` control cycles.
    sensor, actuator : optional
        Noise/quantization and output limits (default: ideal).
    seed : int
        Seed of the sensor noise (same seed, same run).
    substeps : int
        RK4 sub-steps per control period.
    injected : dict, optional
        ``{cycle: value}``: replace the sampled position at those cycles (fault injection).
    error_bound : float
        A tracking error beyond it (or a non-finite state) marks the run diverged and stops it;
        the run stops already at ``DIVERGENCE_FACTOR`` (10) times the reference's scale
        (``rfpt.sim._run.divergence_bound``, docs/faults.md "Diverged").
    log_every : int
        Keep every ``log_every``-th cycle in the time series (metrics use every cycle).
    timing : Timing, optional
        Digital-controller timing effects (default: none, the ideal fixed cycle).  A measured
        ``controller_dt`` needs a controller that says where its ``dt`` lives
        (``controller_dt_index``).
    faults : Faults, optional
        Injected sensor, actuator and timing faults (``rfpt.sim._faults``); with
        ``injected`` both apply.  None (or disabled): the healthy run, bit for bit.

    Raises
    ------
    UserCodeError
        A user's right-hand side raised, or returned NaN or inf at a finite state (the run
        is repeated in Python to name the function, the time and the state).
    """
    sensor = sensor or Sensor()
    actuator = actuator or Actuator()
    timing = timing or Timing()
    check_joint_counts(plant, controller, trajectory)
    check.number("duration", duration, gt=0.0)  # s
    dt = float(controller.dt)
    check_relative_degree(plant, trajectory, duration, dt)
    warn_default_model(plant, controller)
    timing.check(dt)
    fastest = plant.info.get("fastest_time_constant")
    if fastest is not None and dt / substeps > fastest:
        raise ValueError(f"substeps: the RK4 sub-step dt/substeps = {dt / substeps:.3g} s is "
                         f"longer than the plant's fastest time constant {fastest:.3g} s "
                         f"({plant.info.get('fastest_time_constant_name', 'plant')}); use at "
                         f"least {math.ceil(dt / fastest)} sub-steps")
    check.integer("substeps", substeps, ge=1)
    check.integer("seed", seed, ge=0, le=2**32 - 1)
    n_steps = int(round(duration / dt))
    trajectory = compiled_reference(trajectory, dt, n_steps)  # a Python callable: sampled
    kind, size = controller_kind(controller)
    params = controller.pack()
    state = np.zeros(size)
    x = np.array(plant.x0, dtype=float)
    check.integer("log_every", log_every, ge=1)
    n = plant.n_joints
    check.fits_in_memory("duration", duration, log_bytes(n_steps, log_every, n),
                         f"the time series of {n_steps} cycles")
    schedule = fault_schedule(faults, dt, n_steps, sensor, actuator, injected)
    log = np.full(((n_steps + log_every - 1) // log_every, n_log(n)), np.nan)
    metrics = np.zeros(n_metrics(n))
    dt_index = controller_dt_index(controller) if timing.controller_dt == "measured" else -1
    traj_p = trajectory.pack()
    bound = divergence_bound(float(error_bound), traj_p, dt, n_steps, x, plant.output_indices)
    try:
        run_closed_loop(plant.kind, plant.impl, np.ascontiguousarray(plant.params, dtype=float),
                        x, plant.output_indices, kind, params, state, traj_p, sensor.pack(),
                        loop_actuator(actuator, plant), timing.pack(dt_index), dt, n_steps,
                        substeps, int(seed), schedule, bound, log, log_every,
                        metrics, controller=controller)
    except UserCodeError:
        raise
    except Exception as exc:
        from numba.core.errors import NumbaError

        if plant.kind != PLANT_COMPILED or isinstance(exc, NumbaError):
            raise  # not the user's function raising (a compile error is numba's own)
        # the user's compiled function raised: find where by running it again in Python
        # (the same RK4 arithmetic), which names the time and the state
        again = replace(plant, kind=PLANT_PYTHON, impl=PythonRhs(
            plant.impl.func, plant.impl.form, plant.impl.n_state))
        try:
            simulate(again, controller, trajectory, duration, sensor=sensor, actuator=actuator,
                     seed=seed, substeps=substeps, injected=injected, error_bound=error_bound,
                     log_every=log_every, timing=timing, faults=faults)
        except UserCodeError as located:
            raise located from exc
        raise UserCodeError("plant.function", getattr(plant.impl.func, "__qualname__", "rhs"),
                            exc) from exc
    if plant.kind in (PLANT_PYTHON, PLANT_COMPILED) and not isinstance(plant.impl, CheckedRhs) \
            and not np.all(np.isfinite(x)):
        # the state turned non-finite: a right-hand side that returned NaN or inf at a finite
        # state is the user's fault -- run again in Python with the derivative checked, which
        # names the function, the time and the state (otherwise: a divergence, as recorded)
        checked = replace(plant, kind=PLANT_PYTHON, impl=CheckedRhs(
            plant.impl.func, plant.impl.form, plant.impl.n_state))
        simulate(checked, controller, trajectory, duration, sensor=sensor, actuator=actuator,
                 seed=seed, substeps=substeps, injected=injected, error_bound=error_bound,
                 log_every=log_every, timing=timing, faults=faults)
    meta = {"plant": plant.name, "controller": type(controller).__name__,
            "variant": getattr(controller, "variant", "ctc"), "dt": dt, "seed": int(seed),
            "noise_sigma": sensor.noise_sigma, "duration": float(duration),
            "timing": timing.effects()}
    if faults is not None and faults.active:
        meta["faults"] = [ev.__dict__ for ev in faults.events]
    return SimulationResult(log, metrics, meta)


class DefaultModelWarning(UserWarning):
    """A controller left at its default approximate model (the paper's van der Pol, eq. 31
    with Table 1's approximate values) drives another plant."""


def warn_default_model(plant: Plant, controller: object) -> None:
    """Warn (``DefaultModelWarning``) when ``controller``'s model and its parameters are the
    defaults of its config (the paper's van der Pol model) and ``plant`` is not the van der
    Pol oscillator: the controller was probably meant to get ``model=``."""
    from ..plants import PLANT_VAN_DER_POL

    if plant.kind == PLANT_VAN_DER_POL or not dataclasses.is_dataclass(controller):
        return
    defaults = {f.name: f.default if f.default is not dataclasses.MISSING else
                f.default_factory() if f.default_factory is not dataclasses.MISSING else None
                for f in dataclasses.fields(controller) if f.name in ("model", "model_params")}
    if len(defaults) < 2 or not isinstance(getattr(controller, "model", None), str):
        return
    if controller.model == defaults["model"] == "van_der_pol" and \
            controller.model_params == defaults["model_params"]:
        warnings.warn(f"controller.model: not given, so {type(controller).__name__} uses its "
                      f"default, the paper's van der Pol model {defaults['model_params']}, "
                      f"on plant {plant.name!r}; pass model= (e.g. an rfpt.Model of your "
                      "plant, or model='affine' with model_params)", DefaultModelWarning,
                      stacklevel=3)


def check_joint_counts(plant: Plant, controller: object, trajectory: object) -> None:
    """Plant, controller and trajectory drive the same number of joints (one line naming
    both counts otherwise)."""
    from ..controllers import controller_joints

    n = plant.n_joints
    nc = controller_joints(controller)
    if nc != n:
        raise check.ConfigError("controller.n_joints", f"{n} (the plant's joints, plant "
                                f"{plant.name!r})", nc)
    nt = int(getattr(trajectory, "n_joints", 1))
    if nt != n:
        raise check.ConfigError("trajectory.n_joints", f"{n} (the plant's joints, plant "
                                f"{plant.name!r})", nt)


def fault_schedule(faults: Faults | None, dt: float, n_steps: int, sensor: Sensor,
                   actuator: Actuator, injected: dict[int, float] | None = None) -> np.ndarray:
    """The loop's fault schedule of a run: ``faults`` events and ``injected`` samples."""
    own = faults.schedule(dt, n_steps, sensor.quantum, actuator.pack()) if faults is not None \
        else None
    legacy = injected_schedule(injected)
    return legacy if own is None else merge_schedules(legacy, own)
