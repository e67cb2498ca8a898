"""Building blocks of RFPT control, each one equation of the paper in one place."""

from ._compartment import (
    CompartmentCoefficients,
    compartment_chain_matrices,
    compartment_chain_step,
    compartment_steady_state,
    discretize_compartments,
    double_compartment_matrices,
    double_compartment_step,
    double_compartment_update,
    filter_signal,
)
from ._deformation import (
    contraction_factor_at_fixed_point,
    deformation,
    deformation_slope,
    false_fixed_point,
    iterate_deformation,
    linear_response_fixed_point,
)
from ._delay import delay_line_state, delay_line_step
from ._differences import (
    ACCELERATION_NOISE_GAIN,
    VELOCITY_NOISE_GAIN,
    backward_acceleration,
    backward_acceleration_unequal,
    backward_velocity,
    backward_velocity_unequal,
)
from ._prescription import (
    MAX_ORDER,
    PIDGains,
    desired_acceleration,
    desired_acceleration_at,
    equivalent_pid_gains,
    integrate_error,
    integrate_error_at,
    prescription_gains,
)

__all__ = [
    "ACCELERATION_NOISE_GAIN",
    "CompartmentCoefficients",
    "MAX_ORDER",
    "PIDGains",
    "VELOCITY_NOISE_GAIN",
    "backward_acceleration",
    "backward_acceleration_unequal",
    "backward_velocity",
    "backward_velocity_unequal",
    "compartment_chain_matrices",
    "compartment_chain_step",
    "compartment_steady_state",
    "contraction_factor_at_fixed_point",
    "deformation",
    "deformation_slope",
    "delay_line_state",
    "delay_line_step",
    "desired_acceleration",
    "desired_acceleration_at",
    "discretize_compartments",
    "double_compartment_matrices",
    "double_compartment_step",
    "double_compartment_update",
    "equivalent_pid_gains",
    "false_fixed_point",
    "filter_signal",
    "integrate_error",
    "integrate_error_at",
    "iterate_deformation",
    "linear_response_fixed_point",
    "prescription_gains",
]
