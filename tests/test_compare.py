"""``rfpt compare`` end to end (quick mode), its JSON shape, tuning and Monte Carlo pieces."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rfpt.cli import main
from rfpt.compare import (
    CONTROLLER_NAMES,
    draw_plants,
    plant_context,
    roster,
    training_cost,
    tune,
)

KEYS = {"controller": str, "scenario": str, "max_error": float,
        "steady_state_max_error": float, "rms_error": float, "control_effort": float,
        "control_total_variation": float, "diverged": bool}


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp")
    code = main(["compare", "--plant", "vdp", "--out", str(out), "--quick",
                 "--monte-carlo", "3"])
    assert code == 0
    return out


def test_compare_writes_json_of_the_documented_shape(quick_run):
    doc = json.loads((quick_run / "comparison.json").read_text())
    assert set(doc) == {"rows"}
    rows = doc["rows"]
    for r in rows:
        assert set(r) == set(KEYS)
        for k, typ in KEYS.items():
            assert isinstance(r[k], typ), (k, r[k])
    names = {r["controller"] for r in rows}
    assert names == set(CONTROLLER_NAMES)
    required = {"pid", "ctc", "adrc", "smc", "rfpt_exact_delay", "rfpt_lowpass_delay",
                "rfpt_double_compartment"}
    assert required <= names
    scenarios = {r["scenario"] for r in rows}
    assert {s.split("/")[0] for s in scenarios} >= {"sine", "smooth_sine", "unseen"}
    assert {s.split("/")[1] for s in scenarios} == {"noise_free", "noisy_seed1"}
    # every controller ran in every scenario, exactly once
    assert len(rows) == len(names) * len(scenarios)
    # and they are real runs: the paper's double-compartment RFPT tracks
    dc = [r for r in rows if r["controller"] == "rfpt_double_compartment_paper"]
    assert all(not r["diverged"] and r["steady_state_max_error"] < 0.1 for r in dc)


def test_compare_report_states_the_tuning_and_marks_the_best(quick_run):
    text = (quick_run / "report.md").read_text()
    assert "## How each controller was tuned" in text
    assert "Same closed-loop bandwidth, same budget" in text
    for name in CONTROLLER_NAMES:
        assert f"| {name} |" in text
    assert "**" in text
    assert "## Robustness Monte Carlo" in text
    pngs = list(quick_run.glob("errors_*.png"))
    assert len(pngs) == 6 and all(p.stat().st_size > 10_000 for p in pngs)
    mc = json.loads((quick_run / "monte_carlo.json").read_text())
    assert mc["runs"] == 3 and set(mc["controllers"]) == set(CONTROLLER_NAMES)
    tuning = json.loads((quick_run / "tuning.json").read_text())
    assert {t["controller"] for t in tuning["controllers"]} == set(CONTROLLER_NAMES)


def test_compare_motor_runs_end_to_end(tmp_path):
    out = tmp_path / "motor"
    assert main(["compare", "--plant", "motor", "--quick", "--out", str(out)]) == 0
    rows = json.loads((out / "comparison.json").read_text())["rows"]
    assert {r["controller"] for r in rows} >= {"pid", "ctc", "rfpt_double_compartment"}
    finite = [r for r in rows if not r["diverged"]]
    assert finite and all(math.isfinite(r["steady_state_max_error"]) for r in finite)


def test_tuning_never_ends_worse_than_its_start_and_is_seeded():
    ctx = plant_context("vdp")
    entry = next(e for e in roster(ctx) if e.name == "adrc")
    a = tune(entry, ctx, budget=5, duration=2.0)
    b = tune(entry, ctx, budget=5, duration=2.0)
    assert a.best == b.best and a.best_cost <= a.start_cost and a.evaluations == 5
    assert training_cost(entry, a.best, ctx, 2.0) == pytest.approx(a.best_cost)
    # the bandwidth stays the paper's Lambda for every controller that has one
    assert entry.build(a.best).omega_c == ctx.rfpt.lambda_


def test_monte_carlo_draws_are_seeded_and_within_fifty_percent():
    plant = plant_context("vdp").base.plant
    d1 = draw_plants(plant, 200, seed=9)
    d2 = draw_plants(plant, 200, seed=9)
    f = np.array([p.params / plant.params for p in d1])
    assert np.array_equal(f, np.array([p.params / plant.params for p in d2]))
    assert f.min() >= 0.5 and f.max() <= 1.5 and f.min() < 0.55 and f.max() > 1.45
    assert not math.isclose(f[:, 0].std(), 0.0)


@pytest.mark.slow
@pytest.mark.skipif(not __import__("os").environ.get("RFPT_SLOW"),
                    reason="full comparison (~40 s): set RFPT_SLOW=1")
def test_full_compare_vdp_finishes_under_120_s(tmp_path):
    import time

    t0 = time.perf_counter()
    assert main(["compare", "--plant", "vdp", "--out", str(tmp_path)]) == 0
    assert time.perf_counter() - t0 < 120.0
