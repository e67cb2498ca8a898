"""Shared test settings.

Hypothesis's per-example deadline (200 ms) is off for the whole suite: the first example of a
property test may compile numba code, and on a loaded 2-core machine (CI, or the suite
running beside other work) a compiled example can take longer than the deadline without
being wrong.  Speed targets live in benchmarks/run.py, not in the tests.

Under pytest-xdist the workers compile each numba function once between them
(tests/_compile_share.py), and the test files are handed out heaviest first
(``HEAVY_FIRST``; docs/benchmarks.md, "Test suite time").
"""

import os

from hypothesis import settings

settings.register_profile("rfpt", deadline=None)
settings.load_profile("rfpt")

if os.environ.get("PYTEST_XDIST_WORKER"):
    from _compile_share import install

    install()

HEAVY_FIRST = (
    "test_firmware.py",  # the closed loop (_cycles) and the per-step controller, cold
    # no closed loop: the second worker's start, while the first compiles the loop
    "test_baseline_peers.py",  # the per-step controller (the firmware's golden vectors use it)
    "test_rigid_body.py",
    "test_firmware_safety.py",
    "test_trajectories.py",
    "test_urdf.py",
    "test_robots_models.py",
    "test_robots_trig.py",
    "test_analysis_filters.py",
    "test_blocks_compartment.py",
    # the long ones that compile the loop (and the batch kernel, MuJoCo, QEMU)
    "test_fmu.py",
    "test_tools_robots.py",  # the MuJoCo batch's cycle_all (minutes cold)
    "test_pil.py",
    "test_pil_robots.py",
    "test_user_models.py",
    "test_docs_site.py",
    "test_analysis_cli.py",
    "test_user_plants.py",
    "test_sweep_robots.py",  # cycle_all too: late enough to load it, not to wait for it
    "test_table_loop.py",
    "test_mujoco_batch.py",
    "test_user_model_start.py",
)
"""Test files in the order the xdist workers take them, before all others (which follow in
collection order): the longest first, so that no long file starts last and leaves one core
idle at the end; the second is one that does not compile the closed loop, so that the second
worker has work of its own while the first compiles it (cold times: docs/benchmarks.md)."""


def pytest_configure(config):
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False  # xdist: keep the order below, not by test count


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(HEAVY_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
