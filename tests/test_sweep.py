"""Sweeps: description and validation, resume, CLI end to end."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from rfpt.cli import main
from rfpt.experiments import load_scenario
from rfpt.sweep import SweepError, load_sweep, run_sweep, sweep_from_dict

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def small_doc(**axes):
    return {
        "name": "small",
        "base": "vdp_double_compartment_noisy",
        "fixed": {"duration": 0.2},
        "sweep": {"chunk_size": 3},
        "axes": axes or {"controller.tau": [1.0e-3, 2.0e-3],
                         "sensor.noise_sigma": {"logspace": [1.0e-4, 1.0e-3], "num": 2},
                         "seed": {"range": [0, 3]}},
    }


def test_grid_points_and_runs_equal_single_runs(tmp_path):
    sweep = sweep_from_dict(small_doc())
    assert sweep.dims == ("controller.tau", "sensor.noise_sigma", "seed")
    assert sweep.shape == (2, 2, 3) and sweep.n_chunks == 4
    ds = run_sweep(sweep, tmp_path / "out", progress=False, report=False)
    assert ds.attrs["complete"] == 1
    base = load_scenario("vdp_double_compartment_noisy")
    for tau in (1.0e-3, 2.0e-3):
        for sigma in (1.0e-4, 1.0e-3):
            single = base.with_overrides({"duration": 0.2, "controller.tau": tau,
                                          "sensor.noise_sigma": sigma}).simulate(seed=2)
            got = ds.sel({"controller.tau": tau, "sensor.noise_sigma": sigma, "seed": 2})
            m = single.metrics()
            assert float(got.max_error) == m.max_error
            assert float(got.steady_state_max_error) == m.steady_state_max_error
            assert float(got.rms_error) == m.rms_error


def test_interrupted_and_resumed_equals_uninterrupted(tmp_path):
    sweep = sweep_from_dict(small_doc())
    full = run_sweep(sweep, tmp_path / "full", progress=False, report=False)
    part = run_sweep(sweep, tmp_path / "part", max_chunks=2, progress=False, report=False)
    assert part.attrs["complete"] == 0 and part.attrs["runs_done"] == 6
    assert int(part.run_done.sum()) == 6
    # a stray temporary file of an interrupted write is not a chunk
    (tmp_path / "part" / "chunks" / ".chunk_000003.npy.tmp123").write_bytes(b"garbage")
    with pytest.raises(SweepError, match="--resume"):
        run_sweep(sweep, tmp_path / "part", progress=False, report=False)
    resumed = run_sweep(sweep_from_dict(small_doc()), tmp_path / "part", resume=True,
                        progress=False, report=False)
    xr.testing.assert_identical(resumed, full)
    on_disk = xr.load_dataset(tmp_path / "part" / "sweep.nc")
    xr.testing.assert_identical(on_disk, xr.load_dataset(tmp_path / "full" / "sweep.nc"))


def test_resume_refuses_a_different_sweep(tmp_path):
    run_sweep(sweep_from_dict(small_doc()), tmp_path / "o", max_chunks=1, progress=False,
              report=False)
    other = small_doc()
    other["fixed"]["duration"] = 0.3
    with pytest.raises(SweepError, match="different sweep"):
        run_sweep(sweep_from_dict(other), tmp_path / "o", resume=True, progress=False)


@pytest.mark.parametrize("axes, match", [
    ({"controller.tua": [1.0e-3]}, r"axes\.controller\.tua.*unknown key"),
    ({"plant.mass": [1.0]}, r"axes\.plant\.mass"),
    ({"controller.tau": [1.0e-3, -1.0e-3]}, r"axes\.controller\.tau.*-0\.001"),
    ({"controller.tau": []}, r"axes\.controller\.tau: empty"),
    ({"seed": {"range": [5, 5]}}, r"axes\.seed\.range: empty range"),
    ({"controller.lambda": {"linspace": [1.0, 2.0], "num": 0}}, r"axes\.controller\.lambda\.num"),
    ({"plant.m": {"uniform": [2.0, 1.0], "num": 3}}, r"axes\.plant\.m\.uniform: empty range"),
    ({"seed": [-1]}, r"axes\.seed.*-1"),
    ({"sensor.noise_sigma": {"linspace": [-1.0, 1.0], "num": 3}},
     r"axes\.sensor\.noise_sigma.*-1\.0"),
])
def test_bad_axis_fails_before_any_run_naming_it(tmp_path, axes, match, capsys):
    with pytest.raises(SweepError, match=match):
        sweep_from_dict(small_doc(**axes))
    # through the CLI: exit 2, one line naming the axis, nothing written
    import tomli_w

    f = tmp_path / "bad.toml"
    f.write_text(tomli_w.dumps(small_doc(**axes)))
    assert main(["sweep", str(f), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rfpt: error: axes.") and "\n" not in err
    assert not (tmp_path / "out").exists()


def test_monte_carlo_is_reproducible():
    doc = small_doc(**{"plant.m": {"uniform": [1.0, 2.0]}, "seed": {"integers": [0, 1000]},
                       "controller.variant": ["exact_delay", "double_compartment"]})
    doc["sweep"] = {"mode": "monte_carlo", "samples": 5, "seed": 3}
    a, b = sweep_from_dict(doc), sweep_from_dict(doc)
    assert a.dims == ("controller.variant", "sample") and a.shape == (2, 5)
    assert a.axes[0].values == b.axes[0].values
    assert all(1.0 <= m <= 2.0 for m in a.axes[0].values)
    sc, seed = a.scenario_of(7)  # variant 1, sample 2
    assert sc.controller.variant == "double_compartment"
    assert sc.plant.params[4] == a.axes[0].values[2] and seed == a.axes[1].values[2]


def test_cli_end_to_end(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text("""
name = "cli"
base = "vdp_double_compartment_noisy"
[fixed]
duration = 0.2
[sweep]
chunk_size = 2
[axes]
"controller.tau" = [1.0e-3, 2.0e-3]
seed = { range = [0, 3] }
""")
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""  # no progress line: stderr is not a terminal (issue 15)
    assert "controller.tau" in cap.out and "complete" in cap.out
    ds = xr.load_dataset(out / "sweep.nc")
    assert ds["max_error"].dims == ("controller.tau", "seed")
    np.testing.assert_array_equal(ds["controller.tau"].values, [1.0e-3, 2.0e-3])
    assert "axes" in ds.attrs["sweep_json"] and "van_der_pol" in ds.attrs["scenario_json"]
    for name in ("summary.csv", "summary.md", "sweep.png"):
        assert (out / name).stat().st_size > 0
    # --resume on a finished sweep runs nothing and keeps the result
    assert main(["sweep", str(f), "--out", str(out), "--resume", "--no-report"]) == 0
    xr.testing.assert_identical(xr.load_dataset(out / "sweep.nc"), ds)


def test_shipped_examples_are_valid():
    """Every shipped sweep reads and validates; a Monte Carlo's points are validated over its
    first 32 draws (the UR5's 1,000 would take 8-12 s here: each builds two Pinocchio models)."""
    import tomllib

    files = sorted(EXAMPLES.glob("*.toml"))
    assert files
    for f in files:
        s = load_sweep(f, validate=False)
        assert s.size > 0
        assert "axes" in s.source
        doc = tomllib.loads(f.read_text(encoding="utf-8"))
        if doc["sweep"].get("mode") == "monte_carlo":
            doc["sweep"]["samples"] = min(int(doc["sweep"]["samples"]), 32)
        sweep_from_dict(doc, base_dir=f.parent)  # validates every (remaining) point
