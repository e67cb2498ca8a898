"""Analysis toolkit: the compartment filters (paper §3, Figs. 2-3) and the convergence of the
deformation (§2.2, eq. 15-21), including the loop the controller really iterates.

See ``docs/analysis.md``.
"""

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:
    from ._convergence import (
        DeformationRecommendation,
        g_prime_along_run,
        recommend_deformation,
        response_slope_along_run,
        share_abs_ge_1,
        slope_range_from_mass_error,
    )
    from ._convergence_maps import (
        CONVERGED,
        DIVERGED,
        FALSE_FIXED_POINT,
        ORBIT_CODE_NAMES,
        OSCILLATING,
        BasinMap,
        basin_map_bc_ac,
        basin_map_gain_slope,
        basin_start,
        bifurcation_diagram,
        classify_orbit,
        iterate_map,
        lyapunov_exponent,
    )
    from ._filtered_loop import (
        filtered_loop_poles,
        filtered_loop_spectral_radius,
        iterate_filtered,
        measurement_response,
    )
    from ._filters import (
        PAPER_DT,
        PAPER_OMEGA,
        PAPER_TAU,
        FormerTreatment,
        FrequencyResponse,
        compartment_discrete_state_space,
        compartment_discrete_transfer_function,
        compartment_state_space,
        compartment_transfer_function,
        difference_filter,
        filter_summary,
        former_treatment,
        frequency_response,
        group_delay,
        low_frequency_delay,
        noise_gain,
        phase_delay,
        simulated_noise_gain,
        unfiltered_noise_gain,
        unwrapped_phase,
        white_noise_gain,
    )

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "BasinMap",
    "CONVERGED",
    "DIVERGED",
    "DeformationRecommendation",
    "FALSE_FIXED_POINT",
    "FormerTreatment",
    "FrequencyResponse",
    "ORBIT_CODE_NAMES",
    "OSCILLATING",
    "PAPER_DT",
    "PAPER_OMEGA",
    "PAPER_TAU",
    "basin_map_bc_ac",
    "basin_map_gain_slope",
    "basin_start",
    "bifurcation_diagram",
    "classify_orbit",
    "compartment_discrete_state_space",
    "compartment_discrete_transfer_function",
    "compartment_state_space",
    "compartment_transfer_function",
    "difference_filter",
    "filter_summary",
    "filtered_loop_poles",
    "filtered_loop_spectral_radius",
    "former_treatment",
    "frequency_response",
    "g_prime_along_run",
    "group_delay",
    "iterate_filtered",
    "iterate_map",
    "low_frequency_delay",
    "lyapunov_exponent",
    "measurement_response",
    "noise_gain",
    "phase_delay",
    "recommend_deformation",
    "response_slope_along_run",
    "share_abs_ge_1",
    "simulated_noise_gain",
    "slope_range_from_mass_error",
    "unfiltered_noise_gain",
    "unwrapped_phase",
    "white_noise_gain",
]
