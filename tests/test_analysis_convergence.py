"""Convergence analysis: the simple map, basins, chaos, the filtered loop and the tuning helper."""

import warnings

import numpy as np
import pytest

from rfpt.analysis import (
    CONVERGED,
    FALSE_FIXED_POINT,
    basin_map_bc_ac,
    basin_map_gain_slope,
    bifurcation_diagram,
    classify_orbit,
    filtered_loop_spectral_radius,
    g_prime_along_run,
    iterate_filtered,
    iterate_map,
    lyapunov_exponent,
    measurement_response,
    recommend_deformation,
    response_slope_along_run,
    share_abs_ge_1,
    slope_range_from_mass_error,
)
from rfpt.blocks import contraction_factor_at_fixed_point, linear_response_fixed_point

K_C = 1e5
Q_DES = 150.0
OFFSET = 20.0


def test_basin_map_agrees_with_predicted_contraction():
    bm = basin_map_gain_slope(np.linspace(0.05, 6.0, 15), np.linspace(-2.0, 2.0, 15),
                              q_des=Q_DES, offset=OFFSET, k_c=K_C, b_c=-1.0)
    g = np.abs(bm.g_prime)
    inside = g < 0.95
    outside = g > 1.05
    assert inside.sum() > 20 and outside.sum() > 20
    assert np.all(bm.codes[inside] == CONVERGED)
    assert np.all(bm.codes[outside] != CONVERGED)


def test_wrong_sign_of_bc_runs_to_false_fixed_point():
    bm = basin_map_bc_ac(np.array([-1.0, 1.0]), np.geomspace(1e-5, 1e-4, 4), slope=2 / 3,
                         q_des=Q_DES, offset=OFFSET, k_c=K_C)
    assert np.all(bm.codes[:, 1] == FALSE_FIXED_POINT)
    assert np.all(bm.g_prime[:, 1] > 1)
    # the same orbit directly: q_def -> -K_c
    orbit = iterate_map(2 / 3, OFFSET, Q_DES, K_C, +1.0, 5e-5, n=400)
    assert orbit[-1] == pytest.approx(-K_C, rel=1e-9)


def test_period_doubling_and_chaos():
    slope = 2 / 3
    # G'(q*) = -1 at A_c K_c ~ 2 / F' = 3: a stable 2-cycle just beyond, chaos far beyond
    late = bifurcation_diagram(np.array([2.5, 3.3]), slope=slope, offset=OFFSET, q_des=Q_DES,
                               k_c=K_C, b_c=-1.0)
    assert np.ptp(late[0]) < 1e-6 * K_C  # fixed point
    assert len(np.unique(np.round(late[1] / K_C, 6))) == 2  # period 2
    assert lyapunov_exponent(0.9 / K_C, slope=slope, offset=OFFSET, q_des=Q_DES) < -0.5
    assert lyapunov_exponent(8.0 / K_C, slope=slope, offset=OFFSET, q_des=Q_DES) > 0.2


def test_measurement_response_of_eq32b():
    m = measurement_response(1e-3)
    assert m.sum() == pytest.approx(1.0)  # eq. 32b is exact on a constant acceleration
    assert m[0] == 0.0  # the estimate answers the previous input, never the present one
    assert np.allclose(m, [0.0, 1.0, 0.5, -0.5, 0, 0, 0, 0])
    assert np.allclose(measurement_response(1e-3, "ideal")[:3], [0, 1, 0])


@pytest.mark.parametrize("g", [0.9, 0.4, 0.0, -0.5, -1.3])
def test_unfiltered_ideal_loop_reduces_to_simple_map(g):
    rho = filtered_loop_spectral_radius(g, filtered=False, measurement="ideal")
    assert rho == pytest.approx(abs(g), abs=1e-9)


def _empirical_rate(orbit, x_star):
    """Contraction per cycle of the error envelope, above the rounding floor (~1e-8 here)."""
    e = np.abs(orbit[10:] - x_star)
    e = np.maximum.accumulate(e[::-1])[::-1]  # envelope, robust to oscillation
    k = np.flatnonzero((e > 1e-6 * e[0]) & (e > 1e-5))
    k = k[k < k[0] + 400]
    return float(np.exp(np.polyfit(k, np.log(e[k]), 1)[0]))


@pytest.mark.parametrize("filtered, kappa, contracts", [
    (True, 0.3, True), (True, 1.0, True), (True, 2.5, True), (True, 3.4, False),
    (False, 0.5, True), (False, 1.5, False),
])
def test_filtered_loop_linearization_agrees_with_direct_iteration(filtered, kappa, contracts):
    slope = 2 / 3
    x_star = linear_response_fixed_point(Q_DES, slope, OFFSET)
    a_c = kappa / ((x_star + K_C) * slope)
    g = contraction_factor_at_fixed_point(x_star, slope, K_C, -1.0, a_c)
    assert g == pytest.approx(1 - kappa)
    rho = filtered_loop_spectral_radius(g, filtered=filtered)
    assert (rho < 1) == contracts
    orbit = iterate_filtered(slope, OFFSET, Q_DES, K_C, -1.0, a_c, filtered=filtered,
                             n_iter=3000)
    code = classify_orbit(orbit, x_star, K_C)
    assert (code == CONVERGED) == contracts
    if contracts and rho > 0.5:
        assert _empirical_rate(orbit, x_star) == pytest.approx(rho, abs=0.02)


def test_simple_map_and_filtered_loop_disagree():
    # G' = 0 is dead-beat for the simple map, but the loop the controller runs is far from it
    assert filtered_loop_spectral_radius(0.0) > 0.5
    # G' = -1.5 diverges in the simple map, yet the compartments keep the loop contracting
    assert filtered_loop_spectral_radius(-1.5) < 1
    # an Euler-discretized compartment (pure delay) never contracts
    assert filtered_loop_spectral_radius(0.5, method="euler") >= 1 - 1e-9


def test_recommendation_signs_ranges_and_warnings():
    rng = slope_range_from_mass_error(0.5)
    assert rng == pytest.approx((1 / 1.5, 2.0))
    rec = recommend_deformation(rng, K_C, (-2000.0, 2000.0), contraction=0.9)
    assert rec.b_c == -1.0 and not rec.warnings
    lo, hi = rec.a_c_range
    assert 0 < lo < rec.a_c_suggested < hi
    corners = [(f, s) for f in (-2000.0, 2000.0) for s in rng]
    for a in (lo, hi, rec.a_c_suggested):
        worst = max(abs(contraction_factor_at_fixed_point(f, s, K_C, rec.b_c, a))
                    for f, s in corners)
        assert worst <= 0.9 + 1e-9
    # and the iteration indeed converges for every slope in range at the suggestion
    for s in np.linspace(*rng, 5):
        x_star = linear_response_fixed_point(Q_DES, s, OFFSET)
        orbit = iterate_map(s, OFFSET, Q_DES, K_C, rec.b_c, rec.a_c_suggested)
        assert classify_orbit(orbit, x_star, K_C) == CONVERGED
    # negative response slope: B_c = +1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert recommend_deformation((-2.0, -0.5), K_C).b_c == 1.0
    # an A_c that allows |G'| >= 1 is warned about
    with pytest.warns(UserWarning, match=r"\|G'\| >= 1"):
        r = recommend_deformation(rng, K_C, a_c=1.5e-5)
    assert r.g_prime_range_at_a_c[0] < -1
    with pytest.raises(ValueError, match="slope_range"):
        recommend_deformation((-0.5, 1.0), K_C)


def test_recommendation_with_filtered_loop():
    rec = recommend_deformation((0.5, 1.5), K_C, (-500.0, 500.0), contraction=0.9,
                                loop={"tau_acc": 1e-3, "dt": 1e-3})
    lo, hi = rec.a_c_range_filtered
    assert 0 < lo < hi
    for a in (lo, hi):
        for s in (0.5, 1.5):
            g = contraction_factor_at_fixed_point(0.0, s, K_C, -1.0, a)
            assert filtered_loop_spectral_radius(g) <= 0.9 + 0.01


def test_g_prime_along_a_van_der_pol_run():
    from rfpt import Sensor, Trajectory, simulate, van_der_pol_plant
    from rfpt.controllers import RFPTConfig

    plant = van_der_pol_plant()
    cfg = RFPTConfig(variant="double_compartment")
    r = simulate(plant, cfg, Trajectory(), 2.0, sensor=Sensor(noise_sigma=5e-4), seed=1)
    slope = response_slope_along_run(r, plant, cfg)
    assert np.allclose(slope, 1.0 / 1.5, rtol=1e-6)  # F' = m~ / m
    g = g_prime_along_run(r, cfg, slope)
    assert np.isnan(g[0])
    # near the fixed point G' = 1 - A_c K_c (1 + q_def / K_c) F' ~ 1 - 0.9 * 2/3 = 0.4
    assert np.nanmedian(g) == pytest.approx(0.4, abs=0.02)
    assert share_abs_ge_1(g) == 0.0
    hot = RFPTConfig(variant="double_compartment", a_c=4.0e-5)
    g_hot = g_prime_along_run(r, hot, slope)  # same pair, a steeper deformation
    assert share_abs_ge_1(g_hot) > 0.9
