"""The plant of a simulation: ``Plant`` (kind code, parameters, initial state; built-in,
compiled user rhs, Python rhs or stepper) and the built-in plants' constructors
(``van_der_pol_plant``, ``dc_motor_plant``, ``arm2_plant``, ``table_plant``); which states
are its controlled outputs: ``rfpt.sim._plant_outputs``."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .. import _validate as check
from ..plants import PLANT_STATE_SIZE, MotorParameters
from ..plants._user import (
    PLANT_COMPILED,
    PLANT_PYTHON,
    PLANT_STEPPER,
    USER_KINDS,
    CompiledRhs,
    PythonRhs,
    StepperPlant,
    check_params,
    check_rhs,
    check_x0,
    numba_compile_error,
    rhs_form,
    warn_python_fallback,
)
from ..plants._user_function import python_function
from ._plant_outputs import chosen_output

__all__ = ["Plant", "arm2_plant", "dc_motor_plant", "table_plant", "van_der_pol_plant"]


@dataclass(frozen=True)
class Plant:
    """A plant: its kind code, parameter array and initial state.

    Built-in plants come from ``van_der_pol_plant`` and ``dc_motor_plant``; a user's
    own plant from ``from_function`` (a right-hand side, compiled or Python),
    ``from_stepper`` (an object that advances itself) or ``from_fmu`` (a Functional
    Mock-up Unit).  The state vector starts with position and velocity; any number of further
    entries follow.

    Attributes
    ----------
    kind : int
        Plant kind code (``rfpt.plants`` ``PLANT_*``).
    params : ndarray
        Parameter array the plant's equations read (``p``).
    x0 : ndarray
        Initial state ``[q, dq, ...]``.
    name : str
        Shown in results and reports.
    info : dict
        Named parameters and facts (e.g. the fastest time constant).
    n_joints : int
        Number of positions (1: a single-input single-output plant).
    impl : object
        A user plant's implementation (``None`` for built-in plants).
    param_names : tuple of str
        Names of the entries of ``params`` (scenario ``[plant.params]``), if named.
    outputs : tuple of (int, int) or None
        For each joint, the state entries of its position and velocity (the controlled
        outputs); ``None``: ``(0, 1)`` for one joint, ``(j, n + j)`` for ``n`` joints.
    """

    kind: int
    params: np.ndarray
    x0: np.ndarray
    name: str = ""
    info: dict[str, Any] = field(default_factory=dict)
    n_joints: int = 1
    impl: Any = None
    param_names: tuple[str, ...] = ()
    outputs: tuple[tuple[int, int], ...] | None = None

    @property
    def output_indices(self) -> np.ndarray:
        """``(n_joints, 2)`` int64: each joint's position and velocity state entries."""
        n = self.n_joints
        if self.outputs is not None:
            return np.array(self.outputs, dtype=np.int64).reshape(n, 2)
        if n == 1:
            return np.array([[0, 1]], dtype=np.int64)
        return np.array([[j, n + j] for j in range(n)], dtype=np.int64)

    def __post_init__(self) -> None:
        from ..controllers import MAX_JOINTS

        if self.kind in USER_KINDS:
            if self.impl is None:
                raise ValueError(f"plant {self.name!r}: a user plant needs its impl")
            check_x0(self.x0, "plant.x0", getattr(self.impl, "n_state", None))
        else:
            size = PLANT_STATE_SIZE.get(self.kind)
            if self.kind == _plant_table():
                size = 2 * int(np.asarray(self.params)[0])
            if size is None:
                raise ValueError(f"unknown plant kind {self.kind!r}")
            if np.asarray(self.x0).shape != (size,):
                raise ValueError(f"plant {self.name!r}: x0 must have {size} entries, got "
                                 f"{np.asarray(self.x0).shape}")
        check.integer("plant.n_joints", self.n_joints, ge=1, le=MAX_JOINTS)
        n_state = np.asarray(self.x0).shape[0]
        idx = self.output_indices
        if idx.shape != (self.n_joints, 2):
            raise check.ConfigError("plant.outputs", f"{self.n_joints} pairs (position, "
                                    "velocity) of state indices", self.outputs)
        if idx.min() < 0 or idx.max() >= n_state:
            raise check.ConfigError("plant.outputs", f"state indices 0..{n_state - 1}",
                                    idx.tolist())

    @classmethod
    def from_function(cls, rhs: Callable[..., Any], *, x0: Any, params: Any = None,
                      name: str = "", compiled: bool | None = None,
                      info: dict[str, Any] | None = None, n_joints: int = 1,
                      outputs: Any = None, output: int | str | None = None,
                      states: Any = None) -> Plant:
        """A plant given by its right-hand side ``dx/dt = f(t, x, u, p)``.

        Parameters
        ----------
        rhs : callable
            Either ``rhs(t, x, u, p) -> dx`` (returning an array) or ``rhs(t, x, u, p, dx)``
            (writing ``dx`` in place: the fast form), told apart by the number of arguments;
            ``t`` [s], ``x`` the state array ``[q, dq, ...]``, ``u`` the (held) input, ``p``
            the parameter array.
        x0 : sequence of float
            Initial state, at least position and velocity.
        params : sequence of float or dict, optional
            The parameter array ``p`` (a dict keeps its order and names the entries).
        name : str
            Shown in results (default: the function's name).
        compiled : bool, optional
            ``None`` (default): compiled with numba when numba can, else called in Python;
            ``True``: compiled or an error; ``False``: Python.
        info : dict, optional
            Extra facts (``fastest_time_constant`` [s] checks the RK4 sub-step).
        n_joints : int
            Inputs and controlled outputs (1: ``u`` is a number; ``n``: a vector of ``n``).
        outputs : sequence of (int, int), optional
            Each joint's position and velocity state entries (default ``(0, 1)`` for one
            joint, ``(j, n + j)`` for ``n``).
        output : int or str, optional
            One axis: the controlled output, a state index or a name of ``states``; its
            velocity is the state whose value ``rhs`` returns as the output's derivative
            (``output_velocity``).  Instead of ``outputs``.
        states : sequence of str, optional
            Names of the state entries (``len(x0)``), for ``output`` and messages.

        Raises
        ------
        ValueError
            A wrong signature, a bad ``x0`` or ``params``, an ``rhs`` that raises at ``x0``
            or returns the wrong shape or non-finite values, an ``output`` that is no state
            or has no velocity state (message naming the field).
        """
        form = rhs_form(rhs)
        x = check_x0(x0)
        p, names = check_params(params)
        n = check.integer("plant.n_joints", n_joints, ge=1)
        u0 = 0.0 if n == 1 else np.zeros(n)
        check_rhs(rhs, form, x, p, u=u0)
        use_numba = compiled
        if use_numba is None or use_numba:
            why = numba_compile_error(rhs, form, x, p, u=u0)
            fname = getattr(python_function(rhs), "__name__", repr(rhs))
            if use_numba and why:
                raise ValueError(f"plant.function: numba cannot compile {fname!r} ({why}; "
                                 "use compiled=False)")
            if why:
                warn_python_fallback("plant.function", fname, why)
            use_numba = not why
        impl = (CompiledRhs if use_numba else PythonRhs)(rhs, form, x.shape[0])
        fname = getattr(python_function(rhs), "__name__", "plant")
        names_x = _state_names(states, x.shape[0])
        pairs = _outputs(outputs)
        if output is not None:
            pairs = chosen_output(output, outputs, names_x, n, x, p,
                                   lambda xx: _rhs_at(impl, xx, u0, p))
        extra = {"states": names_x} if names_x else {}
        return cls(PLANT_COMPILED if use_numba else PLANT_PYTHON, p, x,
                   name=name or fname, info={**_named(names, p), **extra, **(info or {})},
                   n_joints=n, impl=impl, param_names=names, outputs=pairs)

    @classmethod
    def from_stepper(cls, stepper: Any, *, x0: Any, params: Any = None, name: str = "",
                     info: dict[str, Any] | None = None, n_joints: int = 1,
                     outputs: Any = None) -> Plant:
        """A plant that advances itself over each control period (a simulator object).

        ``stepper`` has ``reset(x0, p)`` and ``advance(t, length, u) -> state`` and optionally
        ``acceleration()`` (``rfpt.plants.Stepper``); the input is held over each call (a
        number for one joint, a vector of ``n_joints`` otherwise).
        """
        x = check_x0(x0)
        p, names = check_params(params)
        impl = StepperPlant(stepper, x.shape[0])
        return cls(PLANT_STEPPER, p, x, name=name or type(stepper).__name__,
                   info={**_named(names, p), **(info or {})},
                   n_joints=check.integer("plant.n_joints", n_joints, ge=1), impl=impl,
                   param_names=names, outputs=_outputs(outputs))

    @classmethod
    def from_fmu(cls, path: str | os.PathLike[str], *, inputs: Any, outputs: Any,
                 parameters: dict[str, float] | None = None, name: str = "",
                 rtol: float | None = None) -> Plant:
        """A co-simulation Functional Mock-up Unit (FMI 2 or 3) stepped through fmpy.

        Parameters
        ----------
        path : path-like
            The ``.fmu`` file.
        inputs : str or [str]
            The input variable the controller's (held) command drives.
        outputs : [str]
            Position and velocity variables, optionally an acceleration variable third.
        parameters : dict, optional
            Parameter values set before initialization (the plant's ``params``: a sweep can
            vary them).
        name : str
            Shown in results (default: the FMU's model name).
        rtol : float, optional
            Relative tolerance handed to the FMU, when it takes one.
        """
        from ..plants._fmu import FmuStepper

        stepper = FmuStepper(path, inputs=inputs, outputs=outputs,
                             parameters=parameters or {})
        p, names = check_params(dict(parameters or {}), "plant.params")
        x = stepper.initial_state(p)
        impl = StepperPlant(stepper, x.shape[0])
        return cls(PLANT_STEPPER, p, x, name=name or stepper.model_name,
                   info={**_named(names, p), "fmu": str(path)}, impl=impl,
                   param_names=names)

    def with_params(self, params: Any) -> Plant:
        """The same plant with another parameter array (same length)."""
        p = np.asarray(params, dtype=float)
        if p.shape != np.asarray(self.params).shape:
            raise ValueError(f"plant.params must have shape {np.asarray(self.params).shape}, "
                             f"got {p.shape}")
        return replace(self, params=p)

    def reset(self) -> np.ndarray:
        """Start a hand-written run (per-step API): a stepper is reset; returns the initial
        state (a copy of ``x0``, or the state an FMU starts from)."""
        x = np.array(self.x0, dtype=float)
        if self.impl is not None:
            self.impl.start(x, np.asarray(self.params, float))
        return x

    def advance(self, x: Any, u: float, t: float, length: float, substeps: int = 4
                ) -> np.ndarray:
        """The state ``length`` [s] after state ``x`` at time ``t`` [s] with the input ``u``
        held (per-step API): ``substeps`` classical RK4 steps, the arithmetic of the compiled
        loop, or one call of a stepper (started with ``reset``)."""
        check.integer("substeps", substeps, ge=1)
        xa = np.array(x, dtype=float)
        h = float(length) / substeps
        p = np.ascontiguousarray(self.params, dtype=float)
        u = _input(u, self.n_joints)
        if self.kind == _plant_table():
            from ..plants._table_loop import table_rk4, table_work_rows

            table_rk4(p, xa, u, h, substeps, np.empty((table_work_rows(xa.shape[0]),
                                                       xa.shape[0])))
        elif self.impl is None and self.n_joints > 1:
            from ..plants._arm2 import arm2_rk4

            arm2_rk4(p, xa, float(u[0]), float(u[1]), h, substeps)
        elif self.impl is None:
            from ..plants import rk4_steps

            rk4_steps(self.kind, p, xa, float(u), float(t), h, substeps)
        elif self.kind == PLANT_STEPPER:
            self.impl.advance(xa, u, float(t), h, substeps, p, None)
        else:
            from ..plants._user import rk4_advance

            # a non-finite derivative at a finite state: a one-line error naming the function
            rk4_advance(self.impl.derivative_checked, xa, u, float(t), h, substeps, p,
                        np.empty((5, xa.shape[0])))
        return xa

    def derivative(self, t: float, x: Any, u: float) -> np.ndarray:
        """The state derivative at ``(t, x, u)`` (Python; for analysis and checks)."""
        xa = np.array(x, dtype=float)
        dx = np.zeros(xa.shape[0])
        u = _input(u, self.n_joints)
        if self.impl is not None:  # a right-hand side: checked (``derivative_checked``)
            getattr(self.impl, "derivative_checked", self.impl.derivative)(
                float(t), xa, u, np.asarray(self.params, float), dx)
        elif self.kind == _plant_table():
            from ..plants._table_loop import table_derivative, table_work_rows

            table_derivative(np.ascontiguousarray(self.params, dtype=float), xa, u, dx,
                             np.empty((table_work_rows(xa.shape[0]), xa.shape[0])))
        elif self.n_joints > 1:
            from ..plants._arm2 import arm2_forward_dynamics

            a1, a2 = arm2_forward_dynamics(np.asarray(self.params, float), 0, xa[1], xa[2],
                                           xa[3], float(u[0]), float(u[1]))
            dx[:] = [xa[2], xa[3], a1, a2]
        else:
            from ..plants import plant_derivative

            plant_derivative(self.kind, self.params, xa, float(u), float(t), dx)
        return dx


def _input(u: Any, n: int) -> Any:
    """A plant's input: a number for one joint, a vector of ``n`` otherwise."""
    if n == 1:
        return float(np.asarray(u, dtype=float).reshape(-1)[0]) if np.ndim(u) else float(u)
    a = np.asarray(u, dtype=float)
    if a.shape != (n,):
        raise check.ConfigError("u", f"a vector of {n} inputs (one per joint)", u)
    return a


def _outputs(outputs: Any) -> tuple[tuple[int, int], ...] | None:
    if outputs is None:
        return None
    try:
        pairs = tuple((int(a), int(b)) for a, b in outputs)
    except (TypeError, ValueError):
        raise check.ConfigError("plant.outputs", "pairs (position, velocity) of state "
                                "indices, one per joint", outputs) from None
    return pairs


def _state_names(states: Any, n_state: int) -> tuple[str, ...]:
    """``states``: ``len(x0)`` distinct names (empty: none given)."""
    if states is None:
        return ()
    names = check.sequence("plant.states", states, length=n_state,
                           what=f"a list of {n_state} state names (len(x0))")
    out = tuple(check.string(f"plant.states[{i}]", v) for i, v in enumerate(names))
    if len(set(out)) != len(out):
        raise check.ConfigError("plant.states", "distinct names", list(out))
    return out


def _rhs_at(impl: Any, x: np.ndarray, u: Any, p: np.ndarray) -> np.ndarray:
    dx = np.zeros(x.shape[0])
    impl.derivative(0.0, np.array(x, dtype=float), u, p, dx)
    return dx


def arm2_plant(params: Any = None, q0: Any = (0.0, 0.0), dq0: Any = (0.0, 0.0)) -> Plant:
    """The closed-form two-link benchmark arm (docs/robots.md §3; default: the exact arm),
    two joints, state ``[q1, q2, dq1, dq2]``, inputs: the joint torques [N m]."""
    from ..plants._arm2 import Arm2Parameters
    from ..plants._loop_plants import PLANT_ARM2

    params = params if params is not None else Arm2Parameters()
    if not isinstance(params, Arm2Parameters):
        raise check.ConfigError("plant.params", "an Arm2Parameters", params)
    x0 = np.concatenate([np.asarray(q0, dtype=float), np.asarray(dq0, dtype=float)])
    return Plant(PLANT_ARM2, params.pack(), x0, name="arm2", n_joints=2,
                 outputs=((0, 2), (1, 3)), info={"arm": params})


def _plant_table() -> int:
    from ..plants._dispatch import PLANT_TABLE

    return PLANT_TABLE


def table_plant(table: Any, q0: Any = None, dq0: Any = None, name: str = "") -> Plant:
    """A rigid-body table as a compiled plant of the one loop (docs/robots.md, "The
    rigid-body table"): parameters the table's packed ``data``, state ``[q, dq]``, inputs
    the joint torques [N m or N]; forward dynamics by the table's CRBA and Cholesky, RK4
    sub-steps as the loop does (``rfpt.plants._table_loop``).

    Parameters
    ----------
    table : RigidBodyTable or RigidBodyModel
        The robot (``rfpt.plants._rigid_body``; e.g. ``load_urdf(path).table()``).
    q0, dq0 : array_like, optional
        Initial positions and velocities (default: at rest at 0).
    name : str
        Shown in results (default ``"table"``).
    """
    from ..plants._rigid_body_model import RigidBodyModel
    from ..plants._rigid_body_table import RigidBodyTable

    if isinstance(table, RigidBodyModel):
        table = table.table
    if not isinstance(table, RigidBodyTable):
        raise check.ConfigError("plant.table", "a RigidBodyTable (rfpt.plants._rigid_body)",
                                type(table).__name__)
    n = table.n_joints
    q = np.zeros(n) if q0 is None else check.finite_array("plant.q0", q0, shape=(n,))
    dq = np.zeros(n) if dq0 is None else check.finite_array("plant.dq0", dq0, shape=(n,))
    return Plant(_plant_table(), np.array(table.data, dtype=float), np.concatenate([q, dq]),
                 name=name or "table", n_joints=n, info={"table": table})


def _named(names: tuple[str, ...], p: np.ndarray) -> dict[str, float]:
    return dict(zip(names, p.tolist(), strict=True)) if names else {}


def van_der_pol_plant(k: float = 150.0, a: float = 1.2, b1: float = 1.5, b2: float = 2.5,
                      m: float = 1.5, q0: float = 0.0, dq0: float = 0.0) -> Plant:
    """The van der Pol oscillator of eq. 31 (defaults: Table 1, exact values), at rest."""
    from ..plants import PLANT_VAN_DER_POL

    for name, v in (("k", k), ("a", a), ("b1", b1), ("b2", b2)):
        check.number(f"plant.{name}", v)
    check.number("plant.m", m, gt=0.0)  # kg
    return Plant(PLANT_VAN_DER_POL, np.array([k, a, b1, b2, m], dtype=float),
                 np.array([q0, dq0], dtype=float), name="van_der_pol",
                 info={"k": k, "a": a, "b1": b1, "b2": b2, "m": m})


def dc_motor_plant(params: MotorParameters | None = None, q0: float = 0.0, dq0: float = 0.0,
                   name: str = "dc_motor") -> Plant:
    """The DC gear motor behind its H-bridge (paper §4.2), at rest; input: signed PWM duty.

    Parameters
    ----------
    params : MotorParameters, optional
        Default: the FIT0185 of Table 2 through ``rfpt.plants.derive_motor_parameters``
        with the assumed values of the shipped motor scenarios (rotor inertia 3e-6 kg m^2,
        load inertia 1e-4 kg m^2, inductance 1 mH, 60 % Coulomb friction, w_c = 0.02 rad/s).
    q0, dq0 : float
        Initial angle [rad] and speed [rad/s]; the current starts at 0.
    """
    from ..plants import PLANT_DC_MOTOR, PLANT_DC_MOTOR_INDUCTIVE, derive_motor_parameters

    if params is None:
        params = derive_motor_parameters(rotor_inertia=3.0e-6, load_inertia=1.0e-4,
                                         inductance=1.0e-3, coulomb_fraction=0.6,
                                         coulomb_speed=0.02)
    inductive = params.inductance > 0
    info: dict[str, Any] = dict(params._asdict())
    if inductive:
        info["fastest_time_constant"] = params.inductance / params.resistance
        info["fastest_time_constant_name"] = "electrical time constant L/R"
    x0 = [q0, dq0, 0.0] if inductive else [q0, dq0]
    return Plant(PLANT_DC_MOTOR_INDUCTIVE if inductive else PLANT_DC_MOTOR, params.pack(),
                 np.array(x0, dtype=float), name=name, info=info)
