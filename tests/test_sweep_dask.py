"""A sweep on a real loopback Dask LocalCluster gives the in-process dataset."""

from __future__ import annotations

import xarray as xr

from rfpt.sweep import run_sweep, sweep_from_dict


def test_local_cluster_equals_in_process(tmp_path):
    doc = {
        "name": "dask",
        "base": "vdp_double_compartment_noisy",
        "fixed": {"duration": 0.2},
        "sweep": {"chunk_size": 3},
        "axes": {"plant.m": [1.2, 1.5], "controller.tau": [1.0e-3, 3.0e-3],
                 "seed": {"range": [0, 4]}},
    }
    local = run_sweep(sweep_from_dict(doc), tmp_path / "local", progress=False, report=False)
    dist = run_sweep(sweep_from_dict(doc), tmp_path / "dask", workers=2, progress=False,
                     report=False)
    assert dist.attrs["complete"] == 1
    xr.testing.assert_identical(dist, local)
