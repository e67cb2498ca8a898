"""# A sweep on a Dask LocalCluster

The compartment time constant τ against the measurement noise σ on the paper's van der Pol case,
three noise seeds per point, shortened to 5 s runs. The sweep runs in chunks on a loopback
`LocalCluster` with two single-threaded worker processes (`workers=2`; `scheduler=ADDRESS`
sends the chunks to a cluster you started elsewhere), each chunk one compiled batch call; the
result is an `xarray.Dataset` (also written to `sweep.nc`).
"""

import shutil
from pathlib import Path

from rfpt.sweep import run_sweep, sweep_from_dict

if __name__ == "__main__":  # Dask starts worker processes that import this file
    sweep = sweep_from_dict({
        "name": "tau_noise_gallery",
        "base": "vdp_double_compartment_noisy",
        "fixed": {"duration": 5.0},
        "sweep": {"mode": "grid", "chunk_size": 12},
        "axes": {"controller.tau": {"logspace": [2.5e-4, 4.0e-3], "num": 4},
                 "sensor.noise_sigma": [0.0, 5.0e-4, 1.0e-3],
                 "seed": {"range": [0, 3]}},
    })
    print(f"{sweep.size} runs in {sweep.n_chunks} chunks")
    out = Path("sweep_out")
    shutil.rmtree(out, ignore_errors=True)
    ds = run_sweep(sweep, out, workers=2, progress=False)
    print(ds["steady_state_max_error"].median("seed").to_pandas().to_string(float_format="%.4f"))
    shutil.copy(out / "sweep.png", "sweep.png")
