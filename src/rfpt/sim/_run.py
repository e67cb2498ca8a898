"""Calling the one compiled loop: the plant's and the model's arguments, Python plants
started, runs that must go one by one.

The loop (``rfpt.sim._kernel``) is one compiled, disk-cached code for every plant and model
(docs/architecture.md, "One loop"): a built-in plant is a kind code; a user's compiled
right-hand side and model arrive as first-class function arguments made per process
(``rfpt.plants._loop_plants.plant_functions``, ``rfpt.plants._model.model_function``);
a Python plant is called through C callbacks with its registry key
(``rfpt.plants._pyplant``; what it raises is raised here when the loop returns), a Python
model in object mode.  No source is
generated and nothing but the loop itself is compiled per process beyond these small wrappers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..plants._dispatch import PLANT_ARM2, PLANT_TABLE
from ..plants._loop_plants import builtin_plant_functions, no_plant_functions, plant_functions
from ..plants._model import Model, model_function
from ..plants._pyplant import discard_pending, key_of, raise_pending
from ..plants._user import PLANT_COMPILED, PLANT_PYTHON, PLANT_STEPPER

ONE_AXIS_OUTPUTS = np.array([[0, 1]], dtype=np.int64)
"""A one-axis plant's position and velocity: state entries 0 and 1."""

DIVERGENCE_FACTOR = 10.0
"""A run is diverged (and stops) once some joint's tracking error ``|e|`` exceeds this many
times the reference's scale (``divergence_bound``; docs/faults.md, "Diverged")."""
SCALE_SAMPLES = 4097
"""Instants (evenly spread over the run, both ends included) at which ``divergence_bound``
reads the reference."""
_BOUNDS: dict[tuple[bytes, float, int, bytes], float] = {}


def reference_scale(traj_p: np.ndarray, dt: float, n_steps: int, x0: Any,
                    outputs: np.ndarray) -> float:
    """The reference's scale ``S`` of a run: the largest over its joints of the reference's
    peak ``max |q_N|``, its range ``max q_N - min q_N`` and the initial error
    ``|q(0) - q_N(0)|``, read at ``SCALE_SAMPLES`` instants of ``[0, n_steps dt]``
    (NaN for a reference the loop does not evaluate itself)."""
    from ..trajectories._packed import reference_sample

    t = np.linspace(0.0, n_steps * dt, min(n_steps + 1, SCALE_SAMPLES))
    n = outputs.shape[0]
    q, dq, ddq = (np.empty((t.shape[0], n)) for _ in range(3))
    reference_sample(np.ascontiguousarray(traj_p, dtype=float), t, q, dq, ddq)
    start = np.abs(np.asarray(x0, dtype=float)[outputs[:, 0]] - q[0])
    return float(max(np.max(np.abs(q)), np.max(np.ptp(q, axis=0)), np.max(start)))


def divergence_bound(error_bound: float, traj_p: np.ndarray, dt: float, n_steps: int,
                     x0: Any, outputs: np.ndarray) -> float:
    """The ``|e|`` beyond which the loop stops a run as diverged: ``min(error_bound,
    DIVERGENCE_FACTOR x S)`` with ``S`` the reference's scale (``reference_scale``), or
    ``error_bound`` alone when ``S`` is 0 or not known (a plant resting on a zero
    reference cannot leave it by a multiple of its size)."""
    key = (np.asarray(traj_p, dtype=float).tobytes(), float(dt), int(n_steps),
           np.asarray(x0, dtype=float)[outputs[:, 0]].tobytes())
    if key not in _BOUNDS:
        if len(_BOUNDS) > 4096:
            _BOUNDS.clear()
        with np.errstate(invalid="ignore"):
            _BOUNDS[key] = reference_scale(traj_p, dt, n_steps, x0, outputs)
    scale = _BOUNDS[key]
    if not (np.isfinite(scale) and scale > 0.0):
        return float(error_bound)
    return float(min(error_bound, DIVERGENCE_FACTOR * scale))


def plant_arguments(kind: int, impl: Any, n_inputs: int) -> tuple[int, Any, Any]:
    """``(registry key, advance, derivative)`` of a plant for the loop: a Python plant's key
    (0 otherwise) and the first-class functions of a compiled user plant, the closed-form
    arm or a table (placeholders otherwise)."""
    if kind == PLANT_COMPILED:
        return (0, *plant_functions(impl.func, impl.form, impl.n_state, n_inputs))
    if kind in (PLANT_ARM2, PLANT_TABLE):
        return (0, *builtin_plant_functions(kind))
    if kind in (PLANT_PYTHON, PLANT_STEPPER):
        return (key_of(impl), *no_plant_functions())
    return (0, *no_plant_functions())


def model_in_python(controller: Any) -> bool:
    """True for a controller whose model is called in Python (object mode)."""
    from ..controllers._rfpt_config import MODEL_PYTHON, model_kind_of

    model = getattr(controller, "model", None)
    if model is None:
        return False
    if isinstance(model, Model):
        return not model.compiled
    return model_kind_of(model) == MODEL_PYTHON


def runs_in_python(kind: int, controller: Any = None) -> bool:
    """True for plants (and models) called in Python: their runs go one by one, not in the
    parallel batch kernel."""
    return kind in (PLANT_PYTHON, PLANT_STEPPER) or model_in_python(controller)


def model_identity(controller: Any) -> Any:
    """What a batch of runs must share about the controller's model (its function)."""
    from ..plants._model import is_table_model

    model = getattr(controller, "model", None)
    if isinstance(model, Model):
        return model.identity()
    if model is None or isinstance(model, str):
        return model
    if is_table_model(model):  # its data are in the controller's parameters
        return ("table", int(model.n_joints))
    return ("python", id(model))


def run_closed_loop(kind: int, impl: Any, plant_p: np.ndarray, x: np.ndarray,
                    outputs: np.ndarray, ctrl_kind: int, ctrl_p: np.ndarray,
                    ctrl_s: np.ndarray, *rest: Any, controller: Any = None) -> None:
    """Run ``rfpt.sim._kernel.closed_loop`` for the plant (kind, implementation,
    parameters) from state ``x`` with the loop's arguments after ``ctrl_s``; a Python plant
    is started first (``run_cycles``: the same loop, its work arrays made in Python)."""
    from ._kernel import run_cycles

    ref, advance, derivative = plant_arguments(kind, impl, outputs.shape[0])
    in_python = kind in (PLANT_PYTHON, PLANT_STEPPER)
    if in_python:
        impl.start(x, plant_p)
        discard_pending()
    model_fn = model_function(getattr(controller, "model", None))
    run_cycles(kind, plant_p, ref, x, outputs, ctrl_kind, ctrl_p, ctrl_s, *rest, advance,
               derivative, model_fn)
    if in_python:  # what the Python plant raised in the loop (which stopped the run)
        raise_pending()
        _applied_at_plant(impl, rest[-3])  # rest: ..., log, log_every, metrics


def _applied_at_plant(impl: Any, log: np.ndarray) -> None:
    """A MuJoCo plant saturates the held torque at its own ``torque_limit``, after the loop's
    actuator: the log's ``u_applied`` becomes what the plant received
    (``rfpt.sim._saturation.applied_at_plant``; the MuJoCo batch does the same)."""
    from ._saturation import applied_at_plant
    from ._steppers import stepped_mujoco_plant

    robot = stepped_mujoco_plant(impl)
    if robot is not None and log.shape[0]:
        applied_at_plant(log, robot.torque_limit)
