"""The per-step controller API for real-time loops: build from a config, call once a cycle."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np

from .._validate import ConfigError, number
from . import _adrc, _pid, _smc
from ._adrc import ADRCConfig
from ._common import DIAGNOSTIC_NAMES, FAULT_NONE, FAULT_REASONS, N_DIAG
from ._ctc import CTCConfig
from ._dispatch import (
    CONTROLLER_ADRC,
    CONTROLLER_PID,
    CONTROLLER_RFPT,
    CONTROLLER_SMC,
    controller_applied,
    controller_step,
)
from ._pid import PIDConfig
from ._rfpt import (
    N_STATE,
    P_SPACING,
    RFPTConfig,
    rfpt_rederive,
    rfpt_start_from,
)
from ._smc import SMCConfig

ControllerConfig = RFPTConfig | CTCConfig | PIDConfig | ADRCConfig | SMCConfig

_KINDS: dict[type, tuple[int, int]] = {
    RFPTConfig: (CONTROLLER_RFPT, N_STATE),
    CTCConfig: (CONTROLLER_RFPT, N_STATE),
    PIDConfig: (CONTROLLER_PID, _pid.N_STATE),
    ADRCConfig: (CONTROLLER_ADRC, _adrc.N_STATE),
    SMCConfig: (CONTROLLER_SMC, _smc.N_STATE),
}
"""Controller config class -> (compiled kind, state size)."""


def register_controller(config_cls: type, kind: int, state_size: int) -> None:
    """Make a controller config class usable by :class:`Controller` and the simulator."""
    _KINDS[config_cls] = (kind, state_size)


def controller_kind(config: object) -> tuple[int, int]:
    """(compiled kind, state size) of a controller config."""
    try:
        return _KINDS[type(config)]
    except KeyError:
        raise TypeError(f"unknown controller config type {type(config).__name__}; known: "
                        f"{sorted(c.__name__ for c in _KINDS)}") from None


class Fault(NamedTuple):
    """A fault the controller raised in its latest cycle."""

    code: int
    reason: str


class Controller:
    """A controller for a real-time loop: ``u = ctrl.step(q, q_nom, dq_nom, ddq_nom)``.

    The same compiled step function runs here and in :func:`rfpt.simulate`.  Call
    :meth:`step` once per control period with the sampled position and the nominal trajectory
    sample; :meth:`reset` returns to the initial state.

    Examples
    --------
    >>> from rfpt import Controller, RFPTConfig
    >>> ctrl = Controller(RFPTConfig())
    >>> u = ctrl.step(0.0, 0.0, 0.0, 0.0)
    """

    def __init__(self, config: ControllerConfig) -> None:
        self.config = config
        self._kind, self._size = controller_kind(config)
        self._params = config.pack()
        self._state = np.zeros(self._size)
        self._step = controller_step
        self._applied = controller_applied
        self._start_from = rfpt_start_from
        self._python_model = None
        model = getattr(config, "model", None)
        impl = getattr(model, "impl", None) if not isinstance(model, str) else None
        if impl is not None:  # a user approximate model: its specialized step
            from ..sim._specialize import model_controller, model_dispatch, model_in_python

            dispatch = model_dispatch(impl)
            self._step = dispatch.controller_step
            self._applied = dispatch.controller_applied
            if self._kind == CONTROLLER_RFPT:
                self._start_from = model_controller(impl, "_rfpt").rfpt_start_from
            self._python_model = impl if model_in_python(impl) else None

    def reset(self) -> None:
        """Forget every past sample: the next :meth:`step` starts like the first one."""
        self._state[:] = 0.0

    def step(self, q: float, q_nominal: float, dq_nominal: float = 0.0,
             ddq_nominal: float = 0.0, *, dq: float = math.nan, ddq: float = math.nan,
             spacing: float | None = None) -> float:
        """Run one control cycle and return the control input (force, torque or PWM command).

        Parameters
        ----------
        q : float
            Sampled position at this instant.
        q_nominal, dq_nominal, ddq_nominal : float
            Nominal trajectory and derivatives at this instant.
        dq, ddq : float, optional
            Measured velocity and acceleration, read only by configs with
            ``derivatives = "measured"``.
        spacing : float, optional
            RFPT/CTC: the measured time since the previous sample [s] (a clock read at each
            control instant).  Given on every call, eq. 32a is evaluated on the unequally
            spaced samples and eq. 32b per nominal cycle (docs/conventions.md §3.11;
            ``timing.controller_dt = "measured"`` of the simulator; C: ``rfpt_step_timed``);
            the error integral keeps the nominal ``dt``.  Pass it on every call or never.

        Notes
        -----
        A NaN or infinite measurement never gives a NaN output: the last valid output is
        returned and :attr:`fault` says why.
        """
        if spacing is not None:
            if self._kind != CONTROLLER_RFPT:
                raise ConfigError("spacing", "given only to RFPT/CTC", spacing)
            self._params[P_SPACING] = number("spacing", spacing, gt=0.0)
        elif self._kind == CONTROLLER_RFPT:
            self._params[P_SPACING] = 0.0  # a plain step: eq. 32 at the nominal dt (C rfpt_step)
        if self._python_model is not None:
            from ..plants import _pymodel

            _pymodel.activate(self._python_model)
        return self._step(self._kind, self._params, self._state, float(q), float(dq),
                          float(ddq), float(q_nominal), float(dq_nominal), float(ddq_nominal))

    def applied(self, u_applied: float) -> None:
        """Tell the controller the input its actuator applied after the latest :meth:`step`.

        A real system reads it back from its actuator (the clipped command, or what a faulty
        drive delivers).  RFPT with ``anti_windup = True`` then starts the next deformation
        from the acceleration the approximate model maps ``u_applied`` to (saturation-aware
        deformation, docs/guards.md); otherwise, and for the baselines, nothing changes.
        """
        if self._python_model is not None:
            from ..plants import _pymodel

            _pymodel.activate(self._python_model)
        self._applied(self._kind, self._params, self._state, float(u_applied))

    def start_from(self, u_now: float, q: float, dq: float, q_nominal: float,
                   dq_nominal: float = 0.0, ddq_nominal: float = 0.0, *,
                   ddq: float | None = None, u_prev: float | None = None) -> float:
        """Take over mid-motion from another controller without a jump (bumpless start).

        Call it at the switch instant instead of :meth:`step`, with the other controller's
        output ``u_now`` of that instant, the sampled position ``q`` and a velocity estimate
        ``dq`` (e.g. eq. 32a on the last three samples) and, if known, the realized
        acceleration ``ddq`` (eq. 32b on the last four; ``None``: the approximate model's for
        ``u_now``) and the other controller's output of the previous cycle ``u_prev`` (``None``:
        unknown); :meth:`step` continues from the next cycle.  RFPT starts where its own run
        along this motion would be: its eq. 32 history is the motion at (``dq``, ``ddq``), the
        compartments are in their steady state under the ramps of their inputs, ``q_def`` is
        the acceleration the approximate model maps ``u_now`` to, and the error integral
        makes the desired acceleration the one at which eq. 15 moves ``q_def`` on at the rate
        the outputs ``u_prev``, ``u_now`` show (without ``u_prev``: the fixed point, the
        desired acceleration equal to the realized one; docs/guards.md, "Bumpless start").
        Returns ``u_now``.

        Raises
        ------
        ValueError
            A non-finite argument; a controller other than RFPT/CTC; a user model whose
            inverse does not reach ``u_now`` (the state is then left not started).
        """
        if self._kind != CONTROLLER_RFPT:
            raise ConfigError("controller", "an RFPT or CTC config for start_from",
                              type(self.config).__name__)
        args = {"u_now": u_now, "q": q, "dq": dq, "q_nominal": q_nominal,
                "dq_nominal": dq_nominal, "ddq_nominal": ddq_nominal}
        if ddq is not None:
            args["ddq"] = ddq
        if u_prev is not None:
            args["u_prev"] = u_prev
        for name, v in args.items():
            number(name, v)
        if self._python_model is not None:
            from ..plants import _pymodel

            _pymodel.activate(self._python_model)
        out = self._start_from(self._params, self._state, float(u_now), float(q), float(dq),
                               math.nan if ddq is None else float(ddq), float(q_nominal),
                               float(dq_nominal), float(ddq_nominal),
                               math.nan if u_prev is None else float(u_prev))
        if not math.isfinite(out):
            raise ConfigError("u_now", "an input the approximate model reaches (its inverse, "
                              f"solved for the acceleration, did not converge to it; "
                              f"controller.model {getattr(self.config.model, 'name', '')!r})",
                              u_now)
        return out

    def update(self, **changes: Any) -> None:
        """Change parameters at run time without a jump in the output.

        ``changes`` are fields of the controller's config (e.g. ``lambda_=12.0``,
        ``tau=2e-3``, ``guards=Guards(...)``), validated by the config like at construction.
        The state is kept: RFPT re-derives its coefficients and carries the compartments over
        (their outputs unchanged) and the error integral absorbs a change of the prescription
        gains (order >= 3), so the next output continues from the last one; the baselines keep
        their state as it is.  ``variant`` and ``model`` cannot change at run time.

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
            if name in ("variant", "model"):
                raise ConfigError(name, "unchanged at run time (build a new Controller)",
                                  changes[name])
        new = dataclasses.replace(self.config, **changes)
        p_new = new.pack()
        if self._kind == CONTROLLER_RFPT:
            rfpt_rederive(self._params, p_new, self._state)
        self.config = new
        self._params = p_new

    @property
    def fault(self) -> Fault | None:
        """The fault of the latest cycle, or ``None`` when it was healthy."""
        code = int(self._state[N_DIAG - 1])
        if code == FAULT_NONE:
            return None
        return Fault(code, FAULT_REASONS.get(code, f"fault code {code}"))

    @property
    def diagnostics(self) -> dict[str, float]:
        """Internal signals of the latest cycle (desired and deformed accelerations, ...)."""
        return {name: float(v) for name, v in zip(DIAGNOSTIC_NAMES, self._state[:N_DIAG],
                                                    strict=True)}

    @property
    def state(self) -> np.ndarray:
        """A copy of the explicit controller state."""
        return self._state.copy()
