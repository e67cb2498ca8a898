"""Computed-torque control with the approximate model and no adaptation (paper eq. 1-2).

``Q = Psi~(q_des, dq, q)`` with ``q_des`` from the kinematic prescription (eq. 14) on the raw
(unfiltered) measured position and eq. 32 velocity.  It is the RFPT controller with the
deformation switched off, so it shares every block (and the compiled step) with it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ..plants._arm2 import Arm2Parameters
from ..plants._model import Model
from ._rfpt_config import RFPTConfig, pack_rfpt


@dataclass(frozen=True)
class CTCConfig:
    """Parameters of plain computed-torque control (defaults: the van der Pol case).

    Attributes
    ----------
    lambda_ : float or sequence of float
        Prescription parameter Lambda [1/s] (eq. 14), one for all joints or one each.
    order : int
        Prescription order (eq. 7).
    dt : float
        Control period [s].
    derivatives : {"backward_difference", "measured"}
        Velocity/acceleration source (eq. 32 or given).
    model : {"van_der_pol", "affine", "arm2", "none"}, Arm2Parameters, Model or robot model
        The approximate inverse model Psi~, as in ``RFPTConfig``.
    model_params : dict or sequence of dict
        Parameters of a built-in one-axis model: ``k, a, b1, b2, m`` or ``a_m, b_m``.
    arm : Arm2Parameters
        ``model = "arm2"``: the arm model's parameters.
    n_joints : int or None
        Number of joints (``None``: as ``RFPTConfig`` infers it).
    """

    lambda_: float | Sequence[float] = 16.0
    order: int = 3
    dt: float = 1.0e-3
    derivatives: Literal["backward_difference", "measured"] = "backward_difference"
    model: Literal["van_der_pol", "affine", "arm2", "none"] | Arm2Parameters | Model | object = (
        "van_der_pol")
    model_params: Any = field(default_factory=lambda: {"k": 100.0, "a": 1.0, "b1": 1.0,
                                                        "b2": 2.0, "m": 1.0})
    arm: Arm2Parameters = field(default_factory=Arm2Parameters.approximate)
    n_joints: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_joints", self.as_rfpt().n_joints)  # the same validation

    def as_rfpt(self) -> RFPTConfig:
        """The RFPT configuration this is: ``exact_delay`` with the deformation off."""
        params = self.model_params
        return RFPTConfig(variant="exact_delay", lambda_=self.lambda_, order=self.order,
                          dt=self.dt, derivatives=self.derivatives, model=self.model,
                          model_params=dict(params) if isinstance(params, dict) else params,
                          arm=self.arm, n_joints=self.n_joints, adaptive=False)

    def pack(self) -> np.ndarray:
        """The flat parameter array (RFPT layout, adaptation off)."""
        return pack_rfpt(self.as_rfpt())
