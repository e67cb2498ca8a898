"""What keeps a warm ``rfpt run`` short (issue 22 item 6; the time itself is benchmarks/run.py
``warm_run_s``): the NetCDF file written by netCDF4 directly holds what xarray's
``to_netcdf`` wrote, the figure draws each line's min/max envelope (the data saved stays full),
and the run imports neither xarray, pandas nor pyplot."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from rfpt.io.plots import PLOT_BUCKETS, envelope, run_figure
from rfpt.sim._loop import JOINT_LOG_SIZE
from rfpt.sim._result import SimulationResult

netCDF4 = pytest.importorskip("netCDF4")


def _result(n: int, steps: int, seed: int = 0) -> SimulationResult:
    rng = np.random.default_rng(seed)
    data = np.cumsum(rng.normal(size=(steps, 1 + n * JOINT_LOG_SIZE)), axis=0)
    data[:, 0] = np.arange(steps) * 1e-3
    data[-7:, 1:] = np.nan  # a diverged run's rows after the stop
    return SimulationResult(data, np.zeros(40), {"scenario": "s", "seconds": 0.25, "seed": 3,
                                                 "joints": [1, 2]})


def _content(path) -> tuple:
    with netCDF4.Dataset(path) as ds:
        ds.set_auto_mask(False)
        return (ds.file_format, [(k, len(d)) for k, d in ds.dimensions.items()],
                [(k, type(ds.getncattr(k)), ds.getncattr(k)) for k in ds.ncattrs()],
                [(k, v.dtype, v.dimensions, v.chunking(), v.filters(),
                  [(a, type(v.getncattr(a)), str(v.getncattr(a))) for a in v.ncattrs()],
                  v[:].tobytes()) for k, v in ds.variables.items()])


@pytest.mark.parametrize("n", [1, 3])
def test_the_netcdf_file_holds_what_xarray_wrote(tmp_path, n):
    pytest.importorskip("xarray")
    res = _result(n, 500)
    res.to_xarray().to_netcdf(tmp_path / "xarray.nc")
    res.save(tmp_path / "rfpt.nc")
    assert _content(tmp_path / "rfpt.nc") == _content(tmp_path / "xarray.nc")


def test_the_envelope_keeps_every_buckets_extremes_in_time_order():
    rng = np.random.default_rng(1)
    t = np.arange(10_007) * 1e-3
    y = rng.normal(size=t.size)
    y[5000:5100] = np.nan
    y[5100:5103] = [50.0, -50.0, 7.0]
    te, ye = envelope(t, y, buckets=1000)
    size = -(-t.size // 1000)
    assert te.size == 2 * (t.size // size) + t.size % size
    assert np.all(np.diff(te) >= 0.0)
    assert np.nanmax(ye) == 50.0 and np.nanmin(ye) == -50.0
    for k in range(0, t.size // size, 97):  # each bucket's own min and max
        block = y[k * size:(k + 1) * size]
        if np.all(np.isnan(block)):
            assert np.all(np.isnan(ye[2 * k:2 * k + 2]))
        else:
            assert sorted(ye[2 * k:2 * k + 2]) == [np.nanmin(block), np.nanmax(block)]
    short = np.arange(2 * 1000)
    assert np.array_equal(envelope(short, short, buckets=1000)[1], short)


def test_the_run_figure_draws_envelopes_of_the_full_data():
    res = _result(2, 20_000)
    fig = run_figure(res, title="t")
    lines = [ln for ax in fig.axes for ln in ax.get_lines() if len(ln.get_xdata()) > 2]
    assert lines and all(len(ln.get_xdata()) <= 2 * PLOT_BUCKETS + 20_000 // PLOT_BUCKETS
                         for ln in lines)
    u = res.u_applied[:, 1]
    drawn = fig.axes[2].get_lines()[1].get_ydata()
    assert np.nanmax(drawn) == np.nanmax(u) and np.nanmin(drawn) == np.nanmin(u)


def test_rfpt_run_imports_neither_xarray_pandas_nor_pyplot(tmp_path):
    from rfpt.experiments._scenario import SCENARIO_DIR

    text = (SCENARIO_DIR / "vdp_double_compartment_noisy.toml").read_text()
    src = tmp_path / "short.toml"
    src.write_text(text.replace("duration = 20.0", "duration = 0.5"))
    code = ("import sys; from rfpt.cli import main; "
            f"rc = main(['run', {str(src)!r}, '--out', {str(tmp_path / 'o')!r}, '--quiet']); "
            "print(rc, sorted(m for m in ('xarray', 'pandas', 'matplotlib.pyplot', 'dask') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip().splitlines()[-1] == "0 []"
    assert sorted(p.suffix for p in (tmp_path / "o").iterdir()
                  if not p.name.startswith(".")) == [".json", ".nc", ".png"]


def test_the_controllers_import_without_scipy_special():
    # scipy.special (gammainc, the exact compartment discretization) is imported when a
    # controller is discretized, not with the package: a CTC run never imports it
    code = ("import sys; import rfpt.controllers, rfpt.experiments._scenario; "
            "print('scipy.special' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.split()[-1] == "False"


def test_the_command_line_keeps_mujoco_off_opengl():
    pytest.importorskip("mujoco")
    code = ("import os, sys; from rfpt.cli import main\n"
            "try:\n    main(['--version'])\nexcept SystemExit:\n    pass\n"
            "import mujoco\n"
            "print(os.environ['MUJOCO_GL'], 'glfw' in sys.modules)")
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env)
    assert out.stdout.split()[-2:] == ["disable", "False"]
    # a setting of the user's stays
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={**env, "MUJOCO_GL": "egl"})
    assert out.stdout.split()[-2] == "egl"


def test_the_run_figure_has_fixed_margins_that_hold_its_labels(tmp_path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    for n in (1, 3):
        res = _result(n, 4000)
        fig = run_figure(res, title="a title")
        assert fig.get_layout_engine() is None  # no measuring draw before the one that renders
        renderer = FigureCanvasAgg(fig).get_renderer()
        box = fig.bbox
        for ax in fig.axes:  # every label and tick label inside the figure
            tight = ax.get_tightbbox(renderer)
            assert tight.x0 >= box.x0 and tight.y0 >= box.y0 and tight.x1 <= box.x1 \
                and tight.y1 <= box.y1, (n, ax.get_ylabel(), tight, box)
        above = fig.axes[0].get_tightbbox(renderer).y1
        assert fig._suptitle.get_window_extent(renderer).y0 >= above  # the title clear of it


def test_the_program_ends_without_teardown_but_with_its_exit_handlers_and_output(tmp_path):
    # rfpt.cli.console: after the command, atexit handlers, flushed streams, os._exit(code)
    code = ("import atexit, sys; import rfpt.cli as c\n"
            "atexit.register(lambda: print('handler ran'))\n"
            "print('buffered', end='')\n"
            f"sys.argv = ['rfpt', 'run', 'no_such_scenario', '--out', {str(tmp_path)!r}]\n"
            "c.console()\n"
            "print('not reached')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 2
    assert out.stdout == "bufferedhandler ran\n"
    assert out.stderr.startswith("rfpt: error:") and "no_such_scenario" in out.stderr
