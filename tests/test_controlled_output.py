"""The controlled output of a one-axis user plant (issue 22, item 5): ``output`` (an index or a
state name) with its velocity, the relative-degree check before any simulation, divergence
judged relative to the reference; the first-use compile notice and the Python fallback
warning (item 6); the default model warning (item 7)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import rfpt
from rfpt import _progress
from rfpt.cli import main
from rfpt.controllers import RFPTConfig
from rfpt.experiments import ScenarioError, scenario_from_dict
from rfpt.plants._user import PythonFallbackWarning
from rfpt.sim import Trajectory, simulate
from rfpt.sim._loop import L_Q, L_QN, M_DIVERGED_AT
from rfpt.sim._run import DIVERGENCE_FACTOR, reference_scale
from rfpt.sim._simulate import DefaultModelWarning

M1, M2, K, C = 1.0, 0.5, 40.0, 0.4  # kg, kg, N/m, N s/m
PARAMS = {"m1": M1, "m2": M2, "k": K, "c": C}
NAMES = ["x1", "v1", "x2", "v2"]


def two_mass(t, x, u, p, dx):
    """Driven mass 1 (position x1, input force u), spring and damper, load mass 2:
    states [x1, v1, x2, v2]."""
    m1, m2, k, c = p[0], p[1], p[2], p[3]
    f = k * (x[0] - x[2]) + c * (x[1] - x[3])
    dx[0] = x[1]
    dx[1] = (u - f) / m1
    dx[2] = x[3]
    dx[3] = f / m2


def two_mass_reordered(t, x, u, p, dx):
    """The same system with the load first: states [x2, v2, x1, v1]."""
    m1, m2, k, c = p[0], p[1], p[2], p[3]
    f = k * (x[2] - x[0]) + c * (x[3] - x[1])
    dx[0] = x[1]
    dx[1] = f / m2
    dx[2] = x[3]
    dx[3] = (u - f) / m1


REFERENCE = Trajectory("smooth_sine", amplitude=0.05, omega=3.0, ramp_time=0.5)
CONTROLLER = RFPTConfig(model="affine", model_params={"a_m": 0.8 * M1, "b_m": 0.0})


def _doc(**plant):
    return {"name": "two_mass", "duration": 4.0, "seed": 1,
            "plant": {"kind": "python", "function": f"{__file__}:two_mass",
                      "x0": [0.0] * 4, "params": PARAMS, **plant},
            "controller": {"kind": "rfpt", "variant": "double_compartment_aligned",
                           "dt": 1e-3, "lambda": 16.0, "order": 3, "k_c": 1e5, "b_c": -1,
                           "a_c": 9e-6, "tau": 1e-3,
                           "model": {"kind": "affine", "a_m": 0.8 * M1, "b_m": 0.0}},
            "trajectory": {"kind": "smooth_sine", "amplitude": 0.05, "omega": 3.0,
                           "ramp_time": 0.5},
            "sensor": {"noise_sigma": 1e-5}}


def test_output_0_the_driven_mass_tracks():
    plant = rfpt.Plant.from_function(two_mass, x0=[0.0] * 4, params=PARAMS, output=0)
    assert plant.outputs == ((0, 1),)  # the velocity found from the rhs
    named = rfpt.Plant.from_function(two_mass, x0=[0.0] * 4, params=PARAMS, output="x1",
                                     states=NAMES)
    assert named.outputs == ((0, 1),) and named.info["states"] == tuple(NAMES)
    m = simulate(plant, CONTROLLER, REFERENCE, 4.0, seed=1).metrics()
    assert not m.diverged
    assert m.steady_state_max_error < 1e-2 * REFERENCE.amplitude
    sc = scenario_from_dict(_doc(output="x1", states=NAMES))  # the same through a scenario
    assert sc.plant.outputs == ((0, 1),)
    got = sc.simulate().metrics()
    assert not got.diverged and got.steady_state_max_error < 1e-2 * REFERENCE.amplitude


@pytest.mark.parametrize("output", [2, "x2"])
def test_output_2_the_load_mass_is_a_one_line_error_before_any_simulation(output, tmp_path,
                                                                         capsys):
    plant = rfpt.Plant.from_function(two_mass, x0=[0.0] * 4, params=PARAMS, output=output,
                                     states=NAMES)
    assert plant.outputs == ((2, 3),)
    with pytest.raises(ValueError, match=r"^plant\.output must be a state whose acceleration "
                                         r"the input drives \(relative degree 2\)") as err:
        simulate(plant, CONTROLLER, REFERENCE, 4.0)
    assert "\n" not in str(err.value) and "relative degree > 2" in str(err.value)
    with pytest.raises(ScenarioError, match="plant.output:? must be .*relative degree 2"):
        scenario_from_dict(_doc(output=output, states=NAMES))  # at load: no run
    import tomli_w

    path = tmp_path / "load.toml"
    path.write_text(tomli_w.dumps(_doc(output=output, states=NAMES)))
    out = tmp_path / "out"
    capsys.readouterr()
    try:
        assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    finally:
        _progress.set_quiet(False)  # main leaves it set for the process
    err_lines = capsys.readouterr().err.strip().splitlines()
    assert len(err_lines) == 1 and "plant.output" in err_lines[0] \
        and "relative degree" in err_lines[0]
    assert not out.exists()


def test_the_load_controlled_after_reordering_states_is_refused_not_a_silent_divergence():
    """Issue 22: with the load mass first the default output (0, 1) is the load; it ran and
    reported ``diverged: false`` with a max error of 2.5e5."""
    plant = rfpt.Plant.from_function(two_mass_reordered, x0=[0.0] * 4, params=PARAMS)
    with pytest.raises(ValueError, match="plant.output:? must be .*relative degree 2"):
        simulate(plant, CONTROLLER, REFERENCE, 4.0)


class _ReorderedStepper:
    """The reordered two-mass system as a stepper (no right-hand side to check: the
    divergence rule must catch it)."""

    def reset(self, x0, p):
        self.x = np.array(x0, dtype=float)
        self.p = np.array(p, dtype=float)

    def advance(self, t, length, u):
        dx = np.zeros(4)
        h = length / 4
        for _ in range(4):  # RK4
            k1 = np.zeros(4)
            two_mass_reordered(t, self.x, u, self.p, k1)
            k2 = np.zeros(4)
            two_mass_reordered(t, self.x + h / 2 * k1, u, self.p, k2)
            k3 = np.zeros(4)
            two_mass_reordered(t, self.x + h / 2 * k2, u, self.p, k3)
            k4 = np.zeros(4)
            two_mass_reordered(t, self.x + h * k3, u, self.p, k4)
            dx = (k1 + 2 * k2 + 2 * k3 + k4) / 6
            self.x = self.x + h * dx
        return self.x


def test_a_plant_that_leaves_the_reference_is_diverged_relative_to_it():
    plant = rfpt.Plant.from_stepper(_ReorderedStepper(), x0=[0.0] * 4,
                                    params=list(PARAMS.values()))
    r = simulate(plant, CONTROLLER, REFERENCE, 4.0, seed=1)
    scale = reference_scale(REFERENCE.pack(), 1e-3, 4000, plant.x0, plant.output_indices)
    assert scale == pytest.approx(2 * REFERENCE.amplitude, rel=1e-3)  # its range
    assert r.metrics().diverged
    t_div = r.metrics_array[M_DIVERGED_AT]
    ran = np.isfinite(r.t)
    e = np.abs(r.data[ran][:, L_Q] - r.data[ran][:, L_QN])  # |q - q_N| up to the stop
    assert 0.0 < t_div < 4.0 and r.t[ran][-1] < t_div
    assert np.max(e) <= DIVERGENCE_FACTOR * scale < 1e6  # stopped at 10 x the reference
    assert np.max(e) > 0.5 * DIVERGENCE_FACTOR * scale  # ... and not before it left it
    # a tighter absolute bound still wins
    early = simulate(plant, CONTROLLER, REFERENCE, 4.0, seed=1, error_bound=0.01)
    assert early.metrics().diverged and early.metrics_array[M_DIVERGED_AT] < t_div


@pytest.mark.parametrize(("kw", "message"), [
    ({"output": 7}, r"plant\.output must be an integer in 0\.\.3, got 7"),
    ({"output": "x9", "states": NAMES}, r"plant\.output must be a state index or one of "),
    ({"output": 1}, r"plant\.output must be a state whose derivative is another state "
                    r"\(its velocity\): none is the derivative of state 1"),
    ({"output": 0, "outputs": [[0, 1]]}, r"plant\.output must be left out when plant\.outputs"),
    ({"states": ["a", "b"]}, r"plant\.states must be a list of 4 state names"),
    ({"states": ["a", "a", "b", "c"]}, r"plant\.states must be distinct names"),
])
def test_bad_output_and_state_names_are_one_line_errors(kw, message):
    with pytest.raises(ValueError, match=message) as err:
        rfpt.Plant.from_function(two_mass, x0=[0.0] * 4, params=PARAMS, **kw)
    assert "\n" not in str(err.value)


def test_bad_output_in_a_scenario_names_the_field():
    with pytest.raises(ScenarioError, match=r"plant\.output: must be a state index or a name "):
        scenario_from_dict(_doc(output="x2"))  # no plant.states
    with pytest.raises(ScenarioError, match=r"plant\.output: must be an integer"):
        scenario_from_dict(_doc(output=1.5))


def _fresh_function(tag: str):
    """A right-hand side no other test compiled (its code differs by a constant)."""
    scope: dict = {}
    exec(f"def fresh_rhs_{tag}(t, x, u, p, dx):\n"  # noqa: S102 -- a test's own code
         f"    dx[0] = x[1]\n    dx[1] = u - {len(tag)}.0 * x[0] - 0.{len(tag)} * x[1]\n",
         scope)
    return scope[f"fresh_rhs_{tag}"]


def test_first_use_of_a_user_function_says_it_compiles_unless_quiet(capsys):
    _progress.set_quiet(False)  # (a CLI call of another test may have left it quiet)
    f = _fresh_function("notice")
    rfpt.Plant.from_function(f, x0=[0.0, 0.0])
    err = capsys.readouterr().err
    assert "rfpt: compiling a loop for `fresh_rhs_notice` (first use" in err
    rfpt.Plant.from_function(f, x0=[0.0, 0.0])  # compiled once per process
    assert "compiling" not in capsys.readouterr().err
    _progress.set_quiet(True)
    try:
        rfpt.Plant.from_function(_fresh_function("quiet_"), x0=[0.0, 0.0])
    finally:
        _progress.set_quiet(False)
    assert capsys.readouterr().err == ""


_GAINS = {"k": 3.0}


def not_numba(t, x, u, p):
    """numba cannot compile this (a global dict)."""
    return [x[1], u - _GAINS["k"] * x[0]]


def test_a_python_fallback_warns_once_with_the_reason():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        a = rfpt.Plant.from_function(not_numba, x0=[0.0, 0.0])
        b = rfpt.Plant.from_function(not_numba, x0=[0.0, 0.0])
    fall = [w for w in caught if issubclass(w.category, PythonFallbackWarning)]
    assert a.impl.__class__.__name__ == b.impl.__class__.__name__ == "PythonRhs"
    assert len(fall) == 1, [str(w.message) for w in caught]
    text = str(fall[0].message)
    assert text.startswith("plant.function: numba cannot compile `not_numba` (")
    assert "runs in Python" in text and len(text.splitlines()) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rfpt.Plant.from_function(not_numba, x0=[0.0, 0.0], compiled=False)  # asked: silent


def test_leaving_out_the_model_warns_that_the_van_der_pol_model_is_used():
    plant = rfpt.Plant.from_function(two_mass, x0=[0.0] * 4, params=PARAMS, output=0)
    with pytest.warns(DefaultModelWarning, match=r"controller\.model: not given, so "
                                                 r"RFPTConfig uses its default, the paper's "
                                                 r"van der Pol model"):
        simulate(plant, RFPTConfig(), REFERENCE, 0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DefaultModelWarning)
        simulate(rfpt.van_der_pol_plant(), RFPTConfig(), REFERENCE, 0.01)  # its own plant
        simulate(plant, CONTROLLER, REFERENCE, 0.01)  # a model given


def test_trajectory_evaluate_at_one_time_gives_numbers_the_controller_takes():
    """Issue 22: ``Trajectory.evaluate(float)`` returned 1-element arrays that
    ``Controller.step`` rejected (fixed before this session; kept by this test)."""
    qn, dqn, ddqn = REFERENCE.evaluate(0.7)
    assert all(type(v) is float for v in (qn, dqn, ddqn))
    q, dq, ddq = REFERENCE.evaluate(np.array([0.7]))
    assert (qn, dqn, ddqn) == (q[0], dq[0], ddq[0])
    u = rfpt.Controller(CONTROLLER).step(0.0, qn, dqn, ddqn)
    assert math.isfinite(u)
