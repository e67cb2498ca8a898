"""rfpt: Robust Fixed Point Transformation adaptive control with double compartment filtering.

Reference implementation of Varga, Horvath, Tar, *FPI-Based Adaptive Control with Simultaneous
Noise Filtering and Low Frequency Delay*, Actuators 2025, 14, 490.
"""

from ._jit_cache import configure as _configure_jit_cache

_configure_jit_cache()

from typing import TYPE_CHECKING  # noqa: E402

from ._lazy import attach  # noqa: E402

if TYPE_CHECKING:  # imported when first used (rfpt._lazy): `import rfpt` stays light
    from . import blocks, controllers, experiments, plants, sim
    from .controllers import Controller, CTCConfig, RFPTConfig
    from .experiments import Scenario, load_scenario
    from .plants import Model, Stepper
    from .sim import (
        Actuator,
        BatchResult,
        Faults,
        InjectedFault,
        Plant,
        RunSpec,
        Sensor,
        SimulationResult,
        Timing,
        Trajectory,
        arm2_plant,
        dc_motor_plant,
        simulate,
        simulate_batch,
        van_der_pol_plant,
    )

__getattr__, __dir__ = attach(__name__, __file__)

__version__ = "0.1.0"

__all__ = [
    "Actuator",
    "BatchResult",
    "CTCConfig",
    "Controller",
    "Faults",
    "InjectedFault",
    "Model",
    "Plant",
    "RFPTConfig",
    "RunSpec",
    "Scenario",
    "Sensor",
    "SimulationResult",
    "Stepper",
    "Timing",
    "Trajectory",
    "__version__",
    "blocks",
    "controllers",
    "arm2_plant",
    "dc_motor_plant",
    "experiments",
    "load_scenario",
    "plants",
    "sim",
    "simulate",
    "simulate_batch",
    "van_der_pol_plant",
]
