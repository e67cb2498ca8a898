"""The per-step controller API for real-time loops: build from a config, call once a cycle."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import _adrc, _pid, _smc
from ._adrc import ADRCConfig
from ._common import DIAGNOSTIC_NAMES, FAULT_NONE, FAULT_REASONS, N_DIAG
from ._ctc import CTCConfig
from ._dispatch import (
    CONTROLLER_ADRC,
    CONTROLLER_PID,
    CONTROLLER_RFPT,
    CONTROLLER_SMC,
    controller_step,
)
from ._pid import PIDConfig
from ._rfpt import N_STATE, RFPTConfig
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
        self._python_model = None
        model = getattr(config, "model", None)
        impl = getattr(model, "impl", None) if not isinstance(model, str) else None
        if impl is not None:  # a user approximate model: its specialized step
            from ..sim._specialize import model_dispatch, model_in_python

            self._step = model_dispatch(impl).controller_step
            self._python_model = impl if model_in_python(impl) else None

    def reset(self) -> None:
        """Forget every past sample: the next :meth:`step` starts like the first one."""
        self._state[:] = 0.0

    def step(self, q: float, q_nominal: float, dq_nominal: float = 0.0,
             ddq_nominal: float = 0.0, *, dq: float = math.nan, ddq: float = math.nan) -> float:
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

        Notes
        -----
        A NaN or infinite measurement never gives a NaN output: the last valid output is
        returned and :attr:`fault` says why.
        """
        if self._python_model is not None:
            from ..plants import _pymodel

            _pymodel.activate(self._python_model)
        return self._step(self._kind, self._params, self._state, float(q), float(dq),
                          float(ddq), float(q_nominal), float(dq_nominal), float(ddq_nominal))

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
