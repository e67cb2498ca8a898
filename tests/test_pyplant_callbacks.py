"""Python plants reached from the compiled loop through C callbacks (``rfpt.plants._pyplant``):
nothing is compiled per process for them (numba's object-mode blocks were compiled again in
every process), and what the plant raises still reaches the caller, the run stopped."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import rfpt
from rfpt.experiments import load_scenario
from rfpt.plants import PLANT_PYTHON, PLANT_STEPPER, _pyplant
from rfpt.plants._user import UserCodeError
from rfpt.sim import simulate


def vdp_in_place(t, x, u, p, dx):
    """The built-in van der Pol (eq. 31), in place."""
    k, a, b1, b2, m = p[0], p[1], p[2], p[3], p[4]
    dx[0] = x[1]
    dx[1] = (-k * x[0] + b1 * (a * a - x[0] * x[0]) * x[1] - b2 * x[1] + u) / m


class Breaking:
    """A stepper (a unit mass under the input) whose ``advance`` raises from ``t_fail`` on."""

    def __init__(self, t_fail: float) -> None:
        self.t_fail = t_fail
        self.calls = 0

    def reset(self, x0, p):
        self.x = np.array(x0, dtype=float)

    def advance(self, t, length, u):
        self.calls += 1
        if t >= self.t_fail:
            raise RuntimeError(f"solver failed at {t:.3f}")
        self.x = self.x + length * np.array([self.x[1], u])
        return self.x


@pytest.fixture(scope="module")
def vdp():
    return dataclasses.replace(load_scenario("vdp_double_compartment_noisy"), duration=0.2)


def _run(sc, plant):
    return simulate(plant, sc.controller, sc.trajectory, sc.duration, sensor=sc.sensor,
                    actuator=sc.actuator, seed=sc.seed)


def test_a_stepper_that_raises_stops_the_run_and_the_error_reaches_the_caller(vdp):
    stepper = Breaking(0.0495)  # the 51st call, at t = 0.05 s (dt = 1 ms)
    plant = rfpt.Plant.from_stepper(stepper, x0=[0.0, 0.0])
    assert plant.kind == PLANT_STEPPER
    with pytest.raises(UserCodeError, match=r"^plant.stepper: Breaking.advance raised "
                       r"RuntimeError: solver failed at 0\.050, at t = 0\.05 s"):
        _run(vdp, plant)
    assert stepper.calls == 51  # the run stopped at the failing call: none after it
    # nothing is left behind: the next run of the same plant is a clean one
    stepper.t_fail = np.inf
    res = _run(vdp, plant)
    assert np.all(np.isfinite(res.q)) and not res.metrics().diverged


def test_a_python_rhs_gives_the_compiled_trajectory_bit_for_bit(vdp):
    kw = {"x0": vdp.plant.x0, "params": vdp.plant.params}
    python = rfpt.Plant.from_function(vdp_in_place, compiled=False, **kw)
    assert python.kind == PLANT_PYTHON
    builtin = _run(vdp, vdp.plant)
    assert np.array_equal(_run(vdp, python).data, builtin.data, equal_nan=True)


def test_the_callbacks_and_the_compiled_calls_share_one_argument_list():
    assert _pyplant.SYMBOLS == tuple(_pyplant._ARGUMENTS)
    for name, (func, kinds) in _pyplant._ARGUMENTS.items():
        assert func.__code__.co_argcount == len(kinds), name


def test_a_new_process_compiles_nothing_for_a_python_plant(vdp):
    kw = {"x0": vdp.plant.x0, "params": vdp.plant.params}
    _run(vdp, rfpt.Plant.from_function(vdp_in_place, compiled=False, **kw))  # the cache warm
    code = textwrap.dedent(f"""
        import dataclasses, json, sys
        sys.path.insert(0, {os.path.dirname(__file__)!r})
        from numba.core import event
        import rfpt
        from rfpt.experiments import load_scenario
        from rfpt.sim import simulate
        from test_pyplant_callbacks import vdp_in_place
        sc = dataclasses.replace(load_scenario("vdp_double_compartment_noisy"), duration=0.2)
        plant = rfpt.Plant.from_function(vdp_in_place, compiled=False, x0=sc.plant.x0,
                                         params=sc.plant.params)
        with event.install_recorder("numba:compile") as rec:
            simulate(plant, sc.controller, sc.trajectory, sc.duration, sensor=sc.sensor,
                     actuator=sc.actuator, seed=sc.seed)
        print(json.dumps([str(getattr(e.data["dispatcher"], "py_func", e.data["dispatcher"]))
                          for e in rec.buffer if e.is_start]))
        """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=dict(os.environ), timeout=600, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []
