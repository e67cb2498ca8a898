"""Computed-torque control with the approximate model and no adaptation (paper eq. 1-2).

``Q = Psi~(q_des, dq, q)`` with ``q_des`` from the kinematic prescription (eq. 14) on the raw
(unfiltered) measured position and eq. 32 velocity.  It is the RFPT controller with the
deformation switched off, so it shares every block (and the compiled step) with it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..plants._model import Model
from ._rfpt import P_ADAPTIVE, RFPTConfig, pack_rfpt


@dataclass(frozen=True)
class CTCConfig:
    """Parameters of plain computed-torque control (defaults: the van der Pol case).

    Attributes
    ----------
    lambda_ : float
        Prescription parameter Lambda [1/s] (eq. 14).
    order : int
        Prescription order (eq. 7).
    dt : float
        Control period [s].
    derivatives : {"backward_difference", "measured"}
        Velocity/acceleration source (eq. 32 or given).
    model : {"van_der_pol", "affine"} or Model
        The approximate inverse model Psi~ (eq. 31 inverted, or eq. 33), or a user's
        (:meth:`rfpt.Model.from_function`), as in :class:`~rfpt.controllers.RFPTConfig`.
    model_params : dict
        Its parameters: ``k, a, b1, b2, m`` or ``a_m, b_m`` (not used with a ``Model``,
        which carries its own).
    """

    lambda_: float = 16.0
    order: int = 3
    dt: float = 1.0e-3
    derivatives: Literal["backward_difference", "measured"] = "backward_difference"
    model: Literal["van_der_pol", "affine"] | Model = "van_der_pol"
    model_params: dict = field(default_factory=lambda: {"k": 100.0, "a": 1.0, "b1": 1.0,
                                                         "b2": 2.0, "m": 1.0})

    def __post_init__(self) -> None:
        self._as_rfpt()  # the same validation

    def _as_rfpt(self) -> RFPTConfig:
        return RFPTConfig(variant="exact_delay", lambda_=self.lambda_, order=self.order,
                          dt=self.dt, derivatives=self.derivatives, model=self.model,
                          model_params=dict(self.model_params))

    def pack(self) -> np.ndarray:
        """The flat parameter array (RFPT layout, adaptation off)."""
        p = pack_rfpt(self._as_rfpt())
        p[P_ADAPTIVE] = 0.0
        return p
