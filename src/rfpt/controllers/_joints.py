"""A one-axis baseline on every joint: ``JointsConfig`` holds one ``PIDConfig``,
``ADRCConfig`` or ``SMCConfig`` per joint (all of one kind); the dispatch runs the one-axis
step joint by joint, each with its own parameter and state block."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import ConfigError
from . import _adrc, _pid, _smc
from ._adrc import ADRCConfig
from ._pid import PIDConfig
from ._smc import SMCConfig

ONE_AXIS_BASELINES = {PIDConfig: _pid.N_STATE, ADRCConfig: _adrc.N_STATE,
                      SMCConfig: _smc.N_STATE}
"""The one-axis baselines a ``JointsConfig`` can hold, with their state size per joint."""


@dataclass(frozen=True)
class JointsConfig:
    """A one-axis baseline on every joint (``joints``: one config per joint, all of one
    type: ``PIDConfig``, ``ADRCConfig`` or ``SMCConfig``; one control period)."""

    joints: tuple[PIDConfig | ADRCConfig | SMCConfig, ...]

    def __post_init__(self) -> None:
        joints = tuple(self.joints) if isinstance(self.joints, list | tuple) else ()
        kinds = {type(j) for j in joints}
        if not joints or len(kinds) != 1 or not kinds <= set(ONE_AXIS_BASELINES):
            raise ConfigError("controller.joints", "a non-empty list of configs of one "
                              "baseline (PIDConfig, ADRCConfig or SMCConfig)", self.joints)
        if len({j.dt for j in joints}) != 1:
            raise ConfigError("controller.joints", "configs of one control period dt",
                              [j.dt for j in joints])
        object.__setattr__(self, "joints", joints)

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return len(self.joints)

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return float(self.joints[0].dt)

    @property
    def baseline(self) -> type:
        """The config type of every joint."""
        return type(self.joints[0])

    def pack(self) -> np.ndarray:
        """The joints' parameter arrays one after another."""
        return np.concatenate([j.pack() for j in self.joints])

    def _state_size(self) -> int:
        """Length of the state array."""
        return self.n_joints * ONE_AXIS_BASELINES[self.baseline]
