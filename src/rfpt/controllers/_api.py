"""The per-step controller API for real-time loops: build from a config, call once a cycle."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np

from .._validate import ConfigError, number
from . import _adrc, _pid, _smc
from ._adrc import ADRCConfig
from ._api_step import (
    N_INPUTS,
    NOT_STEPPED,
    buffer_offsets,
    new_buffer,
    scalar_step,
    vector_step,
)
from ._common import DIAGNOSTIC_NAMES, FAULT_NONE, FAULT_REASONS, N_DIAG
from ._ctc import CTCConfig
from ._dispatch import (
    CONTROLLER_ADRC,
    CONTROLLER_PID,
    CONTROLLER_RFPT,
    CONTROLLER_SLOTINE_LI,
    CONTROLLER_SMC,
    controller_applied,
    controller_fault,
    controller_function,
    diagnostics_offset,
)
from ._joints import JointsConfig
from ._pid import PIDConfig
from ._rfpt_config import G_H_NORM, SJ_SIZE, RFPTConfig, n_state
from ._rfpt_start import rfpt_rederive, rfpt_start_from
from ._slotine_li import SlotineLiConfig
from ._smc import SMCConfig

ControllerConfig = (RFPTConfig | CTCConfig | PIDConfig | ADRCConfig | SMCConfig
                    | JointsConfig | SlotineLiConfig)

_ONE_AXIS = {PIDConfig: (CONTROLLER_PID, _pid.N_STATE), ADRCConfig: (CONTROLLER_ADRC,
             _adrc.N_STATE), SMCConfig: (CONTROLLER_SMC, _smc.N_STATE)}


def controller_kind(config: object) -> tuple[int, int]:
    """(compiled kind, state size) of a controller config."""
    if isinstance(config, RFPTConfig | CTCConfig):
        return CONTROLLER_RFPT, n_state(config.n_joints)
    if type(config) in _ONE_AXIS:
        return _ONE_AXIS[type(config)]
    if isinstance(config, JointsConfig):
        return _ONE_AXIS[config.baseline][0], config._state_size()
    if isinstance(config, SlotineLiConfig):
        return CONTROLLER_SLOTINE_LI, config._state_size()
    known = sorted(c.__name__ for c in (RFPTConfig, CTCConfig, PIDConfig, ADRCConfig,
                                         SMCConfig, JointsConfig, SlotineLiConfig))
    raise TypeError(f"unknown controller config type {type(config).__name__}; known: {known}")


def controller_joints(config: object) -> int:
    """Number of joints a controller config drives."""
    return int(getattr(config, "n_joints", 1) or 1)


def model_argument(config: object) -> Any:
    """The compiled cycle's model argument for a controller config (a user's compiled model,
    or the placeholder)."""
    from ..plants._model import model_function

    return model_function(getattr(config, "model", None))


_NAMES = ("q", "dq", "ddq", "q_nominal", "dq_nominal", "ddq_nominal")
_BROADCAST = (False, True, True, False, True, True)
"""Inputs a number may give for every joint (the measured and nominal derivatives)."""
_ROWS = range(N_INPUTS)
_NAN = math.nan
"""The default of the measured derivatives (not given: tested by identity)."""


def _packed(config: ControllerConfig) -> np.ndarray:
    """The config's packed parameters as the compiled entry points take them (float64,
    C-contiguous, writeable: ``scalar_step`` does not check)."""
    return np.require(config.pack(), np.float64, ("C", "A", "W"))


class Fault(NamedTuple):
    """A fault the controller raised in its latest cycle."""

    code: int
    reason: str


class Controller:
    """A controller for a real-time loop: ``u = ctrl.step(q, q_nom, dq_nom, ddq_nom)``.

    The same compiled step function runs here and in ``rfpt.simulate``.  Call
    ``step`` once per control period with the sampled position(s) and the nominal
    trajectory sample; ``reset`` returns to the initial state.  One axis takes and returns
    numbers; ``n`` joints take and return vectors of ``n``.

    Parameters
    ----------
    config : RFPTConfig, CTCConfig or a baseline config
        The controller.
    model : object, optional
        A robot model with ``inverse_dynamics(q, dq, ddq) -> tau`` (e.g.
        ``rfpt.robots.PinocchioModel``) for a config whose ``model`` is ``"none"``: the same as
        giving it as the config's model.

    Examples
    --------
    >>> from rfpt import Controller, RFPTConfig
    >>> ctrl = Controller(RFPTConfig())
    >>> u = ctrl.step(0.0, 0.0, 0.0, 0.0)
    """

    def __init__(self, config: ControllerConfig, model: object | None = None) -> None:
        if model is not None:
            if not isinstance(config, RFPTConfig | CTCConfig) or not (
                    isinstance(config.model, str) and config.model in ("none", "external")):
                raise ConfigError("model", "given only with a config whose model is 'none'",
                                  type(model).__name__)
            config = dataclasses.replace(config, model=model)
        self.config = config
        self._kind, self._size = controller_kind(config)
        self.n = controller_joints(config)
        self._model_fn = model_argument(config)
        self._filled: list[Any] = [None] * N_INPUTS
        """The number object each input row was last filled with (``None``: a vector)."""
        self._bind(_packed(config), np.zeros(self._size))
        self._controller_fn = controller_function(self._kind, self._params)
        # one entry point, compiled for one signature (controllers/_api_step.py)
        self._scalar, self._scalar_nominal = scalar_step(
            self._model_fn, self._controller_fn) if self.n == 1 else (None, None)
        self._vector_step, self._nominal_step = vector_step(
            self._model_fn, self._controller_fn) if self.n > 1 else (None, None)

    def _bind(self, params: np.ndarray, state: np.ndarray) -> None:
        """Hold ``params``, ``state`` and the inputs and outputs in one buffer (the entry
        points' argument) and name its parts (views)."""
        n = self.n
        buf = new_buffer(self._kind, n, params, state.shape[0])
        i0, u0, nan0, p0, s0 = buffer_offsets(n, params.shape[0])
        if hasattr(self, "_buf"):
            buf[i0:u0] = self._buf[i0:u0]
        buf[s0:] = state
        self._buf = buf
        self._params, self._state, self._u = buf[p0:s0], buf[s0:], buf[u0:nan0]
        self._in = buf[i0:u0].reshape(N_INPUTS, n)
        self._rows = tuple(self._in[r] for r in _ROWS)
        """Views of the input rows, one per input of ``step``."""

    @property
    def n_joints(self) -> int:
        """Number of joints (1: one axis)."""
        return self.n

    def reset(self) -> None:
        """Forget every past sample: the next ``step`` starts like the first one."""
        self._state[:] = 0.0

    def _vector(self, name: str, value: object, row: int, broadcast: bool = False) -> None:
        """Validate one input and copy it into row ``row`` of ``_in`` (a number: every joint,
        for one axis or when ``broadcast``)."""
        self._filled[row] = None
        n = self.n
        what = "a number" if n == 1 else f"a vector of {n} joint values"
        try:
            a = np.asarray(value)
        except (TypeError, ValueError):  # ragged or unconvertible sequences
            raise ConfigError(name, what, value) from None
        if a.dtype.kind not in "biuf":  # None, strings, complex or objects: no silent NaN
            raise ConfigError(name, what, value)
        if a.ndim == 0 and (n == 1 or broadcast):
            self._in[row, :] = a
            return
        if a.shape != (n,) and not (n == 1 and a.shape == (1,)):
            raise ConfigError(name, what, value)
        self._in[row, :] = a.reshape(n)

    def _output(self, u: np.ndarray) -> float | np.ndarray:
        return float(u[0]) if self.n == 1 else u.copy()

    def step(self, q: Any, q_nominal: Any, dq_nominal: Any = 0.0, ddq_nominal: Any = 0.0, *,
             dq: Any = _NAN, ddq: Any = _NAN,
             spacing: float | None = None) -> float | np.ndarray:
        """Run one control cycle and return the control input(s) (force, torque or PWM
        command; a number for one axis, a vector of ``n`` for ``n`` joints).

        Parameters
        ----------
        q : float or array_like
            Sampled position(s) at this instant.
        q_nominal, dq_nominal, ddq_nominal : float or array_like
            Nominal trajectory and derivatives at this instant.
        dq, ddq : float or array_like, optional
            Measured velocity and acceleration, read only by configs with
            ``derivatives = "measured"``.  A number given for ``n`` joints (also for the
            nominal velocity and acceleration) applies to every joint.
        spacing : float, optional
            RFPT/CTC: the measured time since the previous sample [s] (a clock read at each
            control instant).  Given on every call, eq. 32a is evaluated on the unequally
            spaced samples and eq. 32b per nominal cycle (docs/conventions.md §3.11;
            ``timing.controller_dt = "measured"`` of the simulator; C: ``rfpt_step_timed``);
            the error integral keeps the nominal ``dt``.  Pass it on every call or never.
            A spacing outside ``[dt / 16, 16 dt]`` (``SPACING_RATIO``; also 0, negative, NaN
            or inf) is implausible: the samples are bridged and ``FAULT_IMPLAUSIBLE_SPACING``
            flagged (docs/guards.md).

        Notes
        -----
        A NaN or infinite measurement never gives a NaN output: the last valid output is
        returned and ``fault`` says why.
        """
        if (type(q) is float is type(q_nominal) is type(dq_nominal) is type(ddq_nominal)
                and dq is ddq is _NAN and spacing is None and self.n == 1):
            # the usual call on one axis: four Python floats (the cheapest checks)
            return self._scalar_nominal(self._buf, q, q_nominal, dq_nominal, ddq_nominal)
        h = 0.0 if spacing is None else self._spacing(spacing)
        scalar = self._scalar
        if scalar is not None:  # one axis: numbers in, a number out
            # every input a Python float (one chained comparison: the cheapest check)
            if type(q) is float is type(q_nominal) is type(dq_nominal) is type(ddq_nominal) \
                    is type(dq) is type(ddq):
                return scalar(self._buf, q, dq, ddq, q_nominal, dq_nominal, ddq_nominal, h)
            return scalar(self._buf,
                          *self._numbers((q, dq, ddq, q_nominal, dq_nominal, ddq_nominal)),
                          h)
        # n joints: float64 vectors go as they are, a float fills its row (the derivatives)
        if dq is _NAN and ddq is _NAN:  # no measured derivatives: two vectors fewer to pass
            if type(dq_nominal) is float:
                dq_nominal = self._broadcast(4, dq_nominal)
            if type(ddq_nominal) is float:
                ddq_nominal = self._broadcast(5, ddq_nominal)
            try:
                code = self._nominal_step(self._buf, q, q_nominal, dq_nominal, ddq_nominal, h)
            except TypeError:  # not a float64 C-contiguous vector: converted below
                code = NOT_STEPPED
            if code != NOT_STEPPED:
                return self._u.copy()
        if type(dq) is float:
            dq = self._broadcast(1, dq)
        if type(ddq) is float:
            ddq = self._broadcast(2, ddq)
        if type(dq_nominal) is float:
            dq_nominal = self._broadcast(4, dq_nominal)
        if type(ddq_nominal) is float:
            ddq_nominal = self._broadcast(5, ddq_nominal)
        try:
            code = self._vector_step(self._buf, q, dq, ddq, q_nominal, dq_nominal,
                                     ddq_nominal, h)
        except TypeError:  # not a float64 C-contiguous vector: converted below
            code = NOT_STEPPED
        if code == NOT_STEPPED:
            self._vector_step(self._buf, *self._vectors((q, dq, ddq, q_nominal, dq_nominal,
                                                         ddq_nominal)), h)
        return self._u.copy()

    def _spacing(self, spacing: Any) -> float:
        """The ``P_SPACING`` entry for a measured ``spacing`` (validated)."""
        if self._kind != CONTROLLER_RFPT:
            raise ConfigError("spacing", "given only to RFPT/CTC", spacing)
        h = number("spacing", spacing, finite=False, nan=True)
        # a measurement: outside [dt / SPACING_RATIO, SPACING_RATIO dt] the samples are
        # bridged and FAULT_IMPLAUSIBLE_SPACING flagged; not > 0 (or NaN) is outside too
        # (passed as inf, as C's rfpt_step_timed_n does); a plain step passes 0: eq. 32 at
        # the nominal dt (C rfpt_step)
        return h if h > 0.0 else math.inf

    def _broadcast(self, row: int, value: float) -> np.ndarray:
        """Row ``row`` of ``_in`` filled with the number ``value`` (every joint)."""
        if self._filled[row] is not value:  # the same number object as last time: as it is
            self._rows[row].fill(value)
            self._filled[row] = value
        return self._rows[row]

    def _numbers(self, args: tuple) -> list[float]:
        """One axis: the six inputs of ``step`` as numbers (validated)."""
        out = []
        for r in _ROWS:
            v = args[r]
            if type(v) is not float and type(v) is not np.float64:  # both exact as float()
                self._vector(_NAMES[r], v, r)
                v = float(self._rows[r][0])
            out.append(v)
        return out

    def _vectors(self, args: tuple) -> tuple[np.ndarray, ...]:
        """``n`` joints: the six inputs of ``step`` copied into the rows of ``_in``
        (validated; a number for the derivatives fills the row)."""
        for r in _ROWS:
            v = args[r]
            if v is not self._rows[r]:
                self._vector(_NAMES[r], v, r, broadcast=_BROADCAST[r])
        return self._rows

    def applied(self, u_applied: Any) -> None:
        """Tell the controller the input(s) its actuators applied after the latest
        ``step``.

        A real system reads them back from its actuator (the clipped command, or what a faulty
        drive delivers).  RFPT with ``anti_windup = True`` then starts the next deformation
        from the accelerations the approximate model maps ``u_applied`` to (saturation-aware
        deformation, docs/guards.md); otherwise, and for the baselines, nothing changes.
        """
        self._vector("u_applied", u_applied, 0)
        controller_applied(self._kind, self._params, self._state, self._in[0].copy(),
                           self._model_fn, self._controller_fn)

    def start_from(self, u_now: Any, q: Any, dq: Any, q_nominal: Any, dq_nominal: Any = 0.0,
                   ddq_nominal: Any = 0.0, *, ddq: Any = None,
                   u_prev: Any = None) -> float | np.ndarray:
        """Take over mid-motion from another controller without a jump (bumpless start).

        Call it at the switch instant instead of ``step``, with the other controller's
        output ``u_now`` of that instant, the sampled position ``q`` and a velocity estimate
        ``dq`` (e.g. eq. 32a on the last three samples) and, if known, the realized
        acceleration ``ddq`` (eq. 32b on the last four; ``None``: the approximate model's for
        ``u_now``) and the other controller's output of the previous cycle ``u_prev`` (``None``:
        unknown); ``step`` continues from the next cycle.  RFPT starts where its own run
        along this motion would be: its eq. 32 history is the motion at (``dq``, ``ddq``), the
        compartments are in their steady state under the ramps of their inputs, ``q_def`` is
        the acceleration the approximate model maps ``u_now`` to, and the error integral
        makes the desired acceleration the one at which eq. 15 moves ``q_def`` on at the rate
        the outputs ``u_prev``, ``u_now`` show (without ``u_prev``: the fixed point, the
        desired acceleration equal to the realized one; docs/guards.md, "Bumpless start").
        Numbers for one axis, vectors for ``n`` joints.  Returns ``u_now``.

        Raises
        ------
        ValueError
            A non-finite argument; a controller other than RFPT/CTC; a model whose inverse
            does not reach ``u_now`` (the state is then left not started).
        """
        if self._kind != CONTROLLER_RFPT:
            raise ConfigError("controller", "an RFPT or CTC config for start_from",
                              type(self.config).__name__)
        n = self.n
        args = {"u_now": u_now, "q": q, "dq": dq, "q_nominal": q_nominal,
                "dq_nominal": dq_nominal, "ddq_nominal": ddq_nominal, "ddq": ddq,
                "u_prev": u_prev}
        vec = {}
        for name, v in args.items():
            if v is None:
                vec[name] = np.full(n, np.nan)
                continue
            self._vector(name, v, 0)
            for j, x in enumerate(self._in[0]):
                number(name if n == 1 else f"{name}[{j}]", float(x))
            vec[name] = self._in[0].copy()
        ok = rfpt_start_from(self._params, self._state, vec["u_now"], vec["q"], vec["dq"],
                             vec["ddq"], vec["q_nominal"], vec["dq_nominal"],
                             vec["ddq_nominal"], vec["u_prev"], self._model_fn,
                             self._controller_fn)
        if not ok:
            raise ConfigError("u_now", "an input the approximate model reaches (its inverse, "
                              f"solved for the acceleration, did not converge to it; "
                              f"controller.model {getattr(self.config.model, 'name', '')!r})",
                              u_now)
        return self._output(vec["u_now"])

    def update(self, **changes: Any) -> None:
        """Change parameters at run time without a jump in the output.

        ``changes`` are fields of the controller's config (e.g. ``lambda_=12.0``,
        ``tau=2e-3``, ``guards=Guards(...)``), validated by the config like at construction.
        The state is kept: RFPT re-derives its coefficients and carries the compartments over
        (their outputs unchanged) and the error integral absorbs a change of the prescription
        gains (order >= 3), so the next output continues from the last one; the baselines keep
        their state as it is.  ``variant``, ``model`` and ``n_joints`` cannot change at run
        time.

        Raises
        ------
        ValueError
            An unknown field, a field that cannot change, or an invalid value (the message
            names it).
        """
        fields = {f.name for f in dataclasses.fields(self.config)}
        for name in changes:
            if name not in fields:
                raise ConfigError(name, f"a field of {type(self.config).__name__}",
                                  changes[name])
            if name in ("variant", "model", "n_joints"):
                raise ConfigError(name, "unchanged at run time (build a new Controller)",
                                  changes[name])
        new = dataclasses.replace(self.config, **changes)
        p_new = _packed(new)
        if self._kind == CONTROLLER_RFPT:
            rfpt_rederive(self._params, p_new, self._state)
        self.config = new
        if p_new.shape == self._params.shape:
            self._params[:] = p_new
        else:
            self._bind(p_new, self._state.copy())

    @property
    def fault(self) -> Fault | None:
        """The fault of the latest cycle, or ``None`` when it was healthy."""
        code = controller_fault(self._kind, self._params, self._state, self.n)
        if code == FAULT_NONE:
            return None
        return Fault(code, FAULT_REASONS.get(code, f"fault code {code}"))

    @property
    def joint_diagnostics(self) -> dict[str, np.ndarray]:
        """Per-joint signals of the latest cycle (``q_used``, ``ddq_des``, ``ddq_def``, ...),
        each a vector of ``n``."""
        idx = np.array([diagnostics_offset(self._kind, j) for j in range(self.n)])
        return {name: self._state[idx + i].copy() for i, name in enumerate(DIAGNOSTIC_NAMES)}

    @property
    def diagnostics(self) -> dict[str, Any]:
        """Internal signals of the latest cycle (desired and deformed accelerations, ...):
        numbers for one axis, vectors for ``n`` joints."""
        if self.n == 1:
            return {name: float(v) for name, v in zip(DIAGNOSTIC_NAMES, self._state[:N_DIAG],
                                                        strict=True)}
        return self.joint_diagnostics

    @property
    def h_norm(self) -> float:
        """``|h|`` of the latest projection-form deformation (RFPT)."""
        if self._kind != CONTROLLER_RFPT:
            return math.nan
        return float(self._state[self.n * SJ_SIZE + G_H_NORM])

    @property
    def state(self) -> np.ndarray:
        """A copy of the explicit controller state."""
        return self._state.copy()
