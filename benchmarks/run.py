"""rfpt benchmarks, each measured in the same run as its baseline.

    PYTHONPATH=src python benchmarks/run.py --json bench.json [--quick]

* single run: ns per control step of the van der Pol double-compartment loop (20 s,
  dt = 1 ms, 4 RK4 sub-steps, eq. 32 derivatives, noise), against the very same functions as
  plain Python (``NUMBA_DISABLE_JIT=1``, in a subprocess, shorter run, per step) and against a
  plain C loop (benchmarks/c/rfpt_loop.c, gcc -O2) whose final state is checked against rfpt's;
* batch: control steps per second over 1000 seeds with 1 and 2 numba threads, against the
  plain C loop over the same seeds with OpenMP on 1 and 2 threads (``batch_vs_c_openmp_*``;
  each run's max error checked against rfpt's; interleaved, best of 3 each);
* cold start: wall time of the CLI in a fresh process, JIT cache warm and empty;
* memory: peak RSS of a 100,000-run summary-only sweep (1 s runs), in a subprocess;
* per-step API: ns of one ``Controller.step`` call on one axis (median, p99), beside its
  compiled cycle called from a compiled loop (``per_step_api_over_cycle``);
* user plants: ns per control step of the same van der Pol run with the built-in plant and the
  plant written as a user's right-hand side, in place and returning (each in its compiled copy
  of the loop, interleaved in the same run), and called in Python (object mode);
* tuning page (``rfpt app``): ms from a slider change to updated plot data on the server, for
  the 20 s van der Pol case (``app_redraw_ms``, median over changes of every slider);
* processor in the loop (``pil_*``, benchmarks/bench_pil.py): lockstep cycles per second and
  round-trip times (median, p99) of the C controller on QEMU mps2-an500 over its UART, in
  lockstep and in real time (van der Pol), and lockstep for the 2-joint arm (the n-joint
  target); skipped with a note when arm-none-eabi-gcc or qemu-system-arm is missing;
* rigid-body table (``ur5_*``): ns per call of the table RNEA (``ur5_model_call_ns``) and
  forward dynamics on the UR5, inside a compiled loop and from Python, beside Pinocchio's
  RNEA/ABA called from Python.
* URDF robots compiled (``ur5_compiled_*``, ``ur5_batch_*``, ``joint_controller_step_us_ur5*``,
  docs/robots.md): us per closed-loop cycle of a UR5 scenario (RFPT with a perturbed model of
  the robot, RK4 x 4 per 1 ms) with the rigid-body table as plant and model in the compiled
  loop, beside the same scenario Pinocchio-stepped (``engine = "pinocchio"``) and with a
  MuJoCo plant (RK4 x 4), interleaved in the same run; the batch of such runs on 2 threads
  against 1 (bit-equal metrics checked); in its own part (``ur5_step``), ``Controller.step``
  with the table model of the UR5 (median and 99th percentile) beside its compiled cycle
  called from a compiled loop.
* trajectories (``reference_eval_*``): ns per ``rfpt.trajectories.reference_at`` call inside a
  compiled loop stepping through a 6-joint ruckig waypoint trajectory at 1 ms
  (``reference_eval_ns``), beside the same loop on the one-axis sine through today's
  ``nominal``, through ``reference_at`` and through the scalar path ``reference_scalar``, and
  the 6-joint cosine (interleaved, best of each).
* warm run (``warm_run_s``): wall time of ``rfpt run`` of shipped scenarios (van der Pol,
  arm2, UR5) in a fresh process on a warm JIT cache, median of 3, and its CPU time
  (``warm_run_cpu_s_*``); the key is the slowest scenario's.
* MuJoCo batch (``mujoco_batch_*``): a 16-run sweep of ``arm6_mujoco_pinocchio`` (seeds varied,
  0.5 s each) through ``mujoco.batch`` on 2 threads (``rfpt.sim._mujoco_batch``) against the
  same runs through the one loop run by run, interleaved, best of each; the metrics bit-equal
  (``mujoco_batch_speedup_2threads``, ``mujoco_batch_bit_equal``).

``--only NAME ...`` runs only the named parts (``single`` is the single-run figure the others
are compared with), e.g. ``--only pil``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
SCENARIO = "vdp_double_compartment_noisy"


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SRC) + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


def _loop_args(duration: float | None = None, plant=None, controller=None):
    """The arguments of one call of the one compiled loop on the benchmark scenario (optionally
    with another plant or controller config): ``(scenario, n_steps, make)``, ``make()`` building
    fresh arrays each time."""
    from rfpt.controllers import controller_kind
    from rfpt.controllers._dispatch import controller_function
    from rfpt.experiments import load_scenario
    from rfpt.plants._model import model_function
    from rfpt.sim import N_FAULT_FIELDS, N_TIMING
    from rfpt.sim._loop import n_log, n_metrics
    from rfpt.sim._run import plant_arguments

    sc = load_scenario(SCENARIO)
    if duration is not None:
        sc = sc.with_overrides({"duration": duration})
    plant = plant if plant is not None else sc.plant
    ctrl = controller if controller is not None else sc.controller
    kind, size = controller_kind(ctrl)
    n_steps = int(round(sc.duration / sc.controller.dt))
    ref, advance, derivative = plant_arguments(plant.kind, plant.impl, plant.n_joints)
    model_fn = model_function(getattr(ctrl, "model", None))
    controller_fn = controller_function(kind, ctrl.pack())

    def make():
        return (plant.kind, plant.params, ref, plant.x0.copy(), plant.output_indices, kind,
                ctrl.pack(), np.zeros(size), sc.trajectory.pack(), sc.sensor.pack(),
                sc.actuator.pack(), np.zeros(N_TIMING), float(sc.controller.dt), n_steps,
                sc.substeps, sc.seed, np.zeros((0, N_FAULT_FIELDS)), 1.0e6,
                np.zeros((0, n_log(plant.n_joints))), 1, np.zeros(n_metrics(plant.n_joints)),
                advance, derivative, model_fn, controller_fn)
    return sc, n_steps, make


def vdp_inverse(ddq, dq, q, p):
    """The built-in van der Pol model (eq. 31 inverted) written as a user's inverse."""
    k, a, b1, b2, m = p[0], p[1], p[2], p[3], p[4]
    return m * ddq + k * q - b1 * (a * a - q * q) * dq + b2 * dq


def _interleaved(makers: dict, repeats: int, n_steps: int) -> tuple[dict, dict]:
    """Best ns per step of each maker's run of the one loop, interleaved; final states."""
    from rfpt.sim._kernel import closed_loop

    finals, best = {}, dict.fromkeys(makers, np.inf)
    for r in range(repeats + 1):  # the first round compiles / loads the cache
        for key, make in makers.items():
            a = make()
            t0 = time.perf_counter()
            closed_loop(*a)
            if r:
                best[key] = min(best[key], (time.perf_counter() - t0) / n_steps * 1e9)
            finals[key] = a[3].copy()
    return best, finals


def bench_user_model(repeats: int) -> dict:
    """ns per control step of the van der Pol run with the built-in model and with the same
    model as a user's compiled inverse (the one loop, the model through its first-class
    function argument), interleaved, best of ``repeats``."""
    import rfpt

    sc, n_steps, make = _loop_args()
    model = rfpt.Model.from_function(vdp_inverse, params=sc.controller.model_params)
    _, _, make_user = _loop_args(controller=dataclasses.replace(sc.controller, model=model))
    best, finals = _interleaved({"builtin": make, "user": make_user}, repeats, n_steps)
    return {"builtin_model_ns_per_step": best["builtin"],
            "user_model_ns_per_step": best["user"],
            "user_model_vs_builtin_ratio": best["user"] / best["builtin"],
            "user_model_final_state_identical": bool(np.array_equal(finals["user"],
                                                                    finals["builtin"]))}


def bench_single(repeats: int) -> dict:
    from rfpt.sim._kernel import closed_loop

    sc, n_steps, make = _loop_args()
    closed_loop(*make())  # compile / load the cache
    best = np.inf
    for _ in range(repeats):
        a = make()
        t0 = time.perf_counter()
        closed_loop(*a)
        best = min(best, (time.perf_counter() - t0) / n_steps * 1e9)
    final = a[3]
    return {"single_run_ns_per_step": best, "final_state": final.tolist(),
            "metrics": a[20].tolist(), "n_steps": n_steps}


def vdp_in_place(t, x, u, p, dx):
    """The built-in van der Pol (eq. 31) written as a user's in-place right-hand side."""
    k, a, b1, b2, m = p[0], p[1], p[2], p[3], p[4]
    dx[0] = x[1]
    dx[1] = (-k * x[0] + b1 * (a * a - x[0] * x[0]) * x[1] - b2 * x[1] + u) / m


def vdp_returning(t, x, u, p):
    """The same, returning a new array (SciPy's convention)."""
    k, a, b1, b2, m = p[0], p[1], p[2], p[3], p[4]
    return np.array([x[1], (-k * x[0] + b1 * (a * a - x[0] * x[0]) * x[1] - b2 * x[1] + u) / m])


def bench_user_plants(repeats: int, python_duration: float) -> dict:
    """ns per control step of the same van der Pol run: built-in plant, user rhs in place and
    returning (the one loop, the plant through its first-class function arguments), and the
    rhs called in Python; the compiled ones interleaved in the same run, best of
    ``repeats``."""
    import rfpt
    from rfpt.sim._kernel import closed_loop

    sc, n_steps, make = _loop_args()
    plants = {"builtin": sc.plant}
    for key, f, comp in (("user", vdp_in_place, True), ("user_returning", vdp_returning, True),
                         ("python", vdp_in_place, False)):
        plants[key] = rfpt.Plant.from_function(f, x0=sc.plant.x0, params=sc.plant.params,
                                               compiled=comp)
    makers = {k: _loop_args(plant=plants[k])[2] for k in ("builtin", "user", "user_returning")}
    best, finals = _interleaved(makers, repeats, n_steps)
    # the Python plant: a shorter run through the object-mode call
    _, n_py, make_py = _loop_args(python_duration, plant=plants["python"])
    closed_loop(*make_py())  # compile / load
    a = make_py()
    t0 = time.perf_counter()
    closed_loop(*a)
    py_ns = (time.perf_counter() - t0) / n_py * 1e9
    same = all(np.array_equal(finals[k], finals["builtin"]) for k in finals)
    return {"builtin_plant_ns_per_step": best["builtin"],
            "user_plant_ns_per_step": best["user"],
            "user_plant_returning_ns_per_step": best["user_returning"],
            "python_plant_ns_per_step": py_ns,
            "user_vs_builtin_ratio": best["user"] / best["builtin"],
            "user_plant_final_state_identical": same}


def legacy_c_arguments(controller, trajectory) -> tuple[list[float], list[float]]:
    """The controller and trajectory in the layouts the plain C baseline reads (the one-axis
    parameter block up to ``adaptive``, 33 entries; the sine ``[kind, A, omega, phase,
    offset, ramp]``), from the one controller's packed blocks."""
    from rfpt.controllers import _rfpt_config as c

    p = controller.pack()
    j = c.P_JOINTS
    ctrl = [p[c.P_VARIANT], p[c.P_ORDER], p[c.P_K_C], p[c.P_B_C], p[c.P_A_C], p[c.P_DT],
            p[c.P_FILTER_POSITION], p[c.P_FILTER_VELOCITY], p[c.P_DERIVATIVES],
            p[j + c.PJ_MODEL_KIND], *p[j + c.PJ_MODEL:j + c.PJ_MODEL + 5],
            *p[j + c.PJ_GAINS:j + c.PJ_GAINS + 5], *p[j + c.PJ_FILTER_QV:j + c.PJ_FILTER_QV + 6],
            *p[j + c.PJ_FILTER_ACC:j + c.PJ_FILTER_ACC + 6], p[c.P_ADAPTIVE]]
    traj = [0.0 if trajectory.kind == "sine" else 1.0, trajectory.amplitude, trajectory.omega,
            trajectory.phase, trajectory.offset, trajectory.ramp_time]
    return ctrl, traj


def bench_python(duration: float) -> dict:
    code = textwrap.dedent(f"""
        import json, sys, time
        sys.path.insert(0, {str(ROOT / 'benchmarks')!r})
        from run import _loop_args
        from rfpt.sim._kernel import closed_loop
        sc, n, make = _loop_args({duration!r})
        a = make()
        t0 = time.perf_counter()
        closed_loop(*a)
        print(json.dumps({{"ns": (time.perf_counter() - t0) / n * 1e9, "n": n}}))
    """)
    out = subprocess.run([sys.executable, "-c", code], env=_env(NUMBA_DISABLE_JIT="1"),
                         capture_output=True, text=True, check=True)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    return {"python_loop_ns_per_step": r["ns"], "python_loop_steps": r["n"]}


def bench_c(repeats: int, reference: dict) -> dict:
    gcc = shutil.which("gcc")
    if gcc is None:
        return {"c_loop_ns_per_step": None, "c_loop_note": "gcc not found"}
    sc, n_steps, _ = _loop_args()
    exe = _c_loop_exe()
    out = subprocess.run([str(exe), *_c_arguments(sc, repeats, n_steps, sc.seed)],
                         capture_output=True, text=True, check=True).stdout.split()
    ns, x0, x1 = float(out[0]), float(out[1]), float(out[2])
    ref = reference["final_state"]
    diff = max(abs(x0 - ref[0]), abs(x1 - ref[1]))
    return {"c_loop_ns_per_step": ns, "c_final_state": [x0, x1],
            "c_final_state_max_abs_diff": diff, "c_final_state_ok": diff <= 1e-9}


def _c_loop_exe(openmp: bool = False) -> Path | None:
    """benchmarks/c/rfpt_loop.c built with gcc -O2 (and -fopenmp); None without gcc."""
    gcc = shutil.which("gcc")
    if gcc is None:
        return None
    exe = Path(tempfile.mkdtemp(prefix="rfpt-bench-")) / "rfpt_loop"
    flags = ["-fopenmp"] if openmp else []
    subprocess.run([gcc, "-O2", *flags, "-o", str(exe),
                    str(ROOT / "benchmarks" / "c" / "rfpt_loop.c"), "-lm"], check=True)
    return exe


def _c_arguments(sc, repeats: int, n_steps: int, seed: int) -> list[str]:
    act = sc.actuator.pack()
    ctrl, traj = legacy_c_arguments(sc.controller, sc.trajectory)
    args = [repeats, sc.controller.dt, n_steps, sc.substeps, seed, *sc.plant.params,
            *ctrl, *traj, *sc.sensor.pack(), max(act[0], -1e308), min(act[1], 1e308)]
    return [str(a) if isinstance(a, int) else repr(float(a)) for a in args]


def _c_batch_once(exe: Path, sc, n_seeds: int, n_steps: int,
                  threads: int) -> tuple[float, np.ndarray]:
    """One run of the plain C loop as a batch over ``n_seeds`` seeds with OpenMP on
    ``threads`` threads: ``(steps per second, each run's max error)``."""
    res = subprocess.run([str(exe), *_c_arguments(sc, -n_seeds, n_steps, 0)],
                         env={**os.environ, "OMP_NUM_THREADS": str(threads)},
                         capture_output=True, text=True, check=True).stdout.split()
    return float(res[0]), np.array([float(v) for v in res[1:]])


def bench_batch(n_seeds: int, with_c: bool = True, rounds: int = 3) -> dict:
    """The batch engine over ``n_seeds`` seeds of the benchmark scenario on 1 and 2 numba
    threads and, interleaved with it (both see the same load), the plain C loop as a batch
    over the same seeds with OpenMP on 1 and 2 threads (its baseline; each run's max error
    checked against rfpt's); best of ``rounds`` each."""
    import numba

    from rfpt.experiments import load_scenario
    from rfpt.sim._batch import pack_runs, run_packed, run_spec, steps_of
    from rfpt.sim._loop import M_MAX_ERROR

    sc = load_scenario(SCENARIO)
    batch = pack_runs([run_spec(sc, seed=s) for s in range(n_seeds)])
    run_packed(batch.take(np.arange(2)), threads=1)  # compile / load the cache
    n_steps = int(round(sc.duration / sc.controller.dt))
    exe = _c_loop_exe(openmp=True) if with_c else None
    steps = steps_of(batch)
    out: dict = {"batch_runs": n_seeds, "batch_steps": steps}
    best = {("rfpt", t): 0.0 for t in (1, 2)} | {("c", t): 0.0 for t in (1, 2)}
    results, c_max_e = {}, None
    for _ in range(rounds):
        for threads in (1, 2):
            if threads > numba.config.NUMBA_NUM_THREADS:
                continue
            t0 = time.perf_counter()
            res = run_packed(batch, threads=threads)
            best["rfpt", threads] = max(best["rfpt", threads],
                                        steps / (time.perf_counter() - t0))
            results[threads] = res.metrics_array
            if exe is not None:
                rate, c_max_e = _c_batch_once(exe, sc, n_seeds, n_steps, threads)
                best["c", threads] = max(best["c", threads], rate)
    for threads in (1, 2):
        tag = f"{threads}_thread{'s' if threads > 1 else ''}"
        out[f"batch_steps_per_second_{tag}"] = best["rfpt", threads] or None
        if exe is not None:
            out[f"c_openmp_batch_steps_per_second_{tag}"] = best["c", threads]
            if best["rfpt", threads]:
                out[f"batch_vs_c_openmp_{tag}"] = best["rfpt", threads] / best["c", threads]
    if len(results) == 2:
        out["batch_1_vs_2_threads_identical"] = bool(np.array_equal(results[1], results[2]))
    if c_max_e is not None:
        out["c_openmp_batch_max_error_max_abs_diff"] = float(np.max(np.abs(
            c_max_e - results[1][:, M_MAX_ERROR])))
    elif with_c:
        out["c_batch_note"] = "gcc not found"
    return out


def _cli_command(out_dir: str) -> tuple[list[str], str]:
    """``rfpt reproduce vdp`` if it has landed, else ``rfpt run``, else a scenario run."""
    import importlib.util

    if importlib.util.find_spec("rfpt.experiments.reproduce_vdp") is not None:
        return ([sys.executable, "-m", "rfpt.cli", "reproduce", "vdp", "--out", out_dir],
                "rfpt reproduce vdp --out TMP")
    probe = subprocess.run([sys.executable, "-m", "rfpt.cli", "run", SCENARIO, "--out",
                            out_dir], env=_env(), capture_output=True, text=True)
    if probe.returncode == 0:
        return ([sys.executable, "-m", "rfpt.cli", "run", SCENARIO, "--out", out_dir],
                f"rfpt run {SCENARIO} --out TMP (reproduce vdp not landed)")
    code = (f"from rfpt.experiments import load_scenario; "
            f"print(load_scenario({SCENARIO!r}).simulate().metrics())")
    return ([sys.executable, "-c", code],
            f"python -c 'load_scenario({SCENARIO!r}).simulate()' (reproduce vdp not landed; "
            f"rfpt run failed: {probe.stderr.strip().splitlines()[-1][:120]})")


def bench_cold_start() -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="rfpt-cold-"))
    cmd, label = _cli_command(str(tmp / "out"))
    out = {"cold_start_command": label}
    for name in ("off", "on"):
        cache = tmp / f"cache-{name}"
        cache.mkdir()
        env = _env(NUMBA_CACHE_DIR=str(cache), RFPT_CACHE_DIR=str(cache))
        if name == "on":  # populate the cache first, then time a fresh process
            subprocess.run(cmd, env=env, capture_output=True, check=True)
        t0 = time.perf_counter()
        subprocess.run(cmd, env=env, capture_output=True, check=True)
        out[f"cold_start_s_cache_{name}"] = time.perf_counter() - t0
    out["cold_start_s"] = out["cold_start_s_cache_on"]
    shutil.rmtree(tmp, ignore_errors=True)
    return out


WARM_RUN_SCENARIOS = ("vdp_double_compartment_noisy", "arm2_benchmark", "ur5_waypoints")
"""Shipped scenarios ``warm_run_s`` times: the paper's one-axis case, the closed-form arm and the
UR5 (MuJoCo plant, Pinocchio model, ruckig waypoints)."""


def bench_warm_run(repeats: int = 3) -> dict:
    """``warm_run_s``: wall time of ``rfpt run SCENARIO --out TMP --quiet`` in a fresh process
    on a warm JIT cache (one untimed run first), median of ``repeats``, for each of
    ``WARM_RUN_SCENARIOS``; the key is the slowest scenario's median (issue 22: every shipped
    scenario <= 3 s). Beside it per scenario the wall and the CPU time (user + system of the
    child, ``resource.getrusage``) and the load average at the start.

    Warm includes Python's own cache: the children write and read bytecode (in a private
    ``PYTHONPYCACHEPREFIX``, whatever ``PYTHONDONTWRITEBYTECODE`` says), as an installed rfpt
    or a second run of a source tree does; without it every run compiles each rfpt module it
    imports again (0.3-0.5 s CPU at load 6)."""
    import resource

    out: dict = {"warm_run_loadavg": os.getloadavg() if hasattr(os, "getloadavg") else None}
    tmp = Path(tempfile.mkdtemp(prefix="rfpt-warm-"))
    env = _env(PYTHONPYCACHEPREFIX=str(tmp / "pycache"))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    for name in WARM_RUN_SCENARIOS:
        cmd = [sys.executable, "-m", "rfpt.cli", "run", name, "--out", str(tmp / name),
               "--quiet"]
        subprocess.run(cmd, env=env, capture_output=True, check=True)  # the caches warm
        wall, cpu = [], []
        for _ in range(repeats):
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, capture_output=True, check=True)
            wall.append(time.perf_counter() - t0)
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu.append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
        out[f"warm_run_s_{name}"] = float(np.median(wall))
        out[f"warm_run_cpu_s_{name}"] = float(np.median(cpu))
    out["warm_run_s"] = max(out[f"warm_run_s_{n}"] for n in WARM_RUN_SCENARIOS)
    out["warm_run_cpu_s"] = max(out[f"warm_run_cpu_s_{n}"] for n in WARM_RUN_SCENARIOS)
    shutil.rmtree(tmp, ignore_errors=True)
    return out


def bench_memory(runs: int, duration: float) -> dict:
    """Peak RSS of a fresh process running a ``runs``-run summary-only sweep.  The peak is the
    process's own high-water mark (``VmHWM`` of /proc/self/status), not ``ru_maxrss``: on
    Linux a child's ``ru_maxrss`` starts from its parent's peak at ``exec`` (the kernel keeps
    the larger of the two), so it reported this benchmark process's own 1.1 GB
    (docs/benchmarks.md, "Sweep memory")."""
    code = textwrap.dedent(f"""
        import json, re, resource, sys, tempfile, time
        from rfpt.sweep import run_sweep, sweep_from_dict
        doc = {{"name": "mem", "base": {SCENARIO!r}, "fixed": {{"duration": {duration!r}}},
               "sweep": {{"chunk_size": 5000}}, "axes": {{"seed": {{"range": [0, {runs}]}}}}}}
        t0 = time.perf_counter()
        ds = run_sweep(sweep_from_dict(doc), tempfile.mkdtemp(), progress=False, report=False)
        wall = time.perf_counter() - t0
        maxrss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        try:
            with open("/proc/self/status") as f:
                rss = int(re.search(r"VmHWM:\\s+(\\d+) kB", f.read()).group(1)) / 1024.0
        except (OSError, AttributeError):  # not Linux: ru_maxrss (own peak there)
            rss = maxrss
        print(json.dumps({{"rss": rss, "maxrss": maxrss, "wall": wall,
                          "done": int(ds.attrs["runs_done"])}}))
    """)
    out = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True,
                         text=True, check=True)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    return {"sweep_100k_peak_rss_mb": r["rss"], "sweep_100k_ru_maxrss_mb": r["maxrss"],
            "sweep_100k_runs": r["done"],
            "sweep_100k_run_duration_s": duration, "sweep_100k_wall_s": r["wall"]}


def _cycle_alone_ns(ctrl, q, q_nom, calls: int = 100, chunks: int = 400) -> float:
    """ns per cycle of a ``Controller``'s compiled step called from a compiled loop, no Python
    between the calls: the baseline of the per-step API timed in the same run (the position
    varied like the timed calls; the median over ``chunks`` loops of ``calls`` cycles, so that
    on a loaded machine it is as robust as the median of the timed calls)."""
    from numba import njit

    from rfpt.controllers._dispatch import controller_step_function

    fn, cfn, step = ctrl._model_fn, ctrl._controller_fn, controller_step_function()
    scale = 1e-4 if q.size == 1 else 1e-5

    @njit(error_model="numpy")
    def loop(kind, p, s, q, q_nom, calls):
        nan, z, u = np.full(q.size, np.nan), np.zeros(q.size), np.zeros(q.size)
        for k in range(calls):
            q[0] = scale * (k % 100)
            step(kind, p, s, q, nan, nan, q_nom, z, z, u, fn, cfn)
        return u[0]

    p, s, q = ctrl._params.copy(), ctrl._state.copy(), q.copy()
    loop(ctrl._kind, p, s, q, q_nom, 200)
    times = np.empty(chunks)
    clock = time.perf_counter_ns
    for i in range(chunks):
        t0 = clock()
        loop(ctrl._kind, p, s, q, q_nom, calls)
        times[i] = (clock() - t0) / calls
    return float(np.median(times))


def bench_api(n: int = 20000) -> dict:
    """``Controller.step`` on one axis, numbers in and out (median, p99), beside its compiled
    cycle alone (``_cycle_alone_ns``) in the same run."""
    from rfpt.controllers import Controller, RFPTConfig

    ctrl = Controller(RFPTConfig())
    for _ in range(100):
        ctrl.step(0.0, 0.0, 0.0, 0.0)
    times = np.empty(n)
    clock = time.perf_counter_ns
    for i in range(n):
        q = 1.0e-4 * (i % 100)
        t0 = clock()
        ctrl.step(q, 0.0, 0.0, 0.0)
        times[i] = clock() - t0
    alone = _cycle_alone_ns(ctrl, np.zeros(1), np.zeros(1))
    median = float(np.median(times))
    return {"per_step_api_median_ns": median,
            "per_step_api_p99_ns": float(np.percentile(times, 99)),
            "per_step_api_cycle_alone_ns": alone, "per_step_api_over_cycle": median / alone}


def bench_ur5_step(n: int = 20000) -> dict:
    """``Controller.step`` with the UR5's table model (the ``urdf`` part's scenario), vectors
    of 6 in and out (median, p99), beside its compiled cycle alone in the same run."""
    from rfpt.controllers import Controller
    from rfpt.experiments._scenario import scenario_from_dict

    ctrl = Controller(scenario_from_dict(_ur5_doc(), None).controller)
    q, qn, z = np.zeros(6), np.full(6, 0.1), np.zeros(6)
    for _ in range(200):
        ctrl.step(q, qn, z, z)
    times = np.empty(n)
    clock = time.perf_counter_ns
    for i in range(n):
        q[0] = 1e-5 * (i % 100)
        t0 = clock()
        ctrl.step(q, qn, z, z)
        times[i] = clock() - t0
    alone = _cycle_alone_ns(ctrl, np.zeros(6), qn)
    median = float(np.median(times))
    return {"joint_controller_step_us_ur5": median / 1e3,
            "joint_controller_step_us_ur5_p99": float(np.percentile(times, 99)) / 1e3,
            "joint_controller_step_us_ur5_cycle_alone": alone / 1e3,
            "joint_controller_step_ur5_over_cycle": median / alone}


def bench_app(n_rounds: int) -> dict:
    from rfpt.app import SLIDERS, TuningPage, TuningSession
    from rfpt.experiments import load_scenario

    page = TuningPage(TuningSession(load_scenario(SCENARIO)))  # compiles / loads the cache
    wall, compute = [], []
    for _ in range(n_rounds):
        for key, (_label, _lo, hi, step) in SLIDERS.items():
            start = page.widgets[key].value
            value = start + step if start + step <= hi else start - step
            for v in (value, start):  # a change and back
                t0 = time.perf_counter()
                page.set(key, v)
                wall.append((time.perf_counter() - t0) * 1e3)
                compute.append(page.data.compute_ms)
        for v in ("exact_delay", "double_compartment"):
            t0 = time.perf_counter()
            page.set("variant", v)
            wall.append((time.perf_counter() - t0) * 1e3)
            compute.append(page.data.compute_ms)
    return {"app_redraw_ms": float(np.median(wall)), "app_redraw_ms_max": float(np.max(wall)),
            "app_redraw_compute_ms": float(np.median(compute)), "app_redraw_changes": len(wall),
            "app_redraw_points_per_curve": int(len(page.data.t))}


def bench_robots(repeats: int) -> dict:
    """n-joint loops (docs/robots.md): the compiled 2-joint loop on the closed-form arm (the
    benchmark run with sigma = 1e-4, like the SISO loop's noisy scenario; timed interleaved with
    the SISO loop, best of ``repeats`` each, for the ratio) and the Python-level
    MuJoCo + Pinocchio loops of the shipped arm2 / arm6 scenarios, with MuJoCo's default
    (semi-implicit Euler) integrator stepping once per control period, and with the scenarios'
    RK4 x 4 sub-steps."""
    from rfpt.experiments import load_scenario
    from rfpt.robots import JointRFPTConfig, simulate_arm2
    from rfpt.sim import closed_loop

    cfg = JointRFPTConfig()
    simulate_arm2(cfg, 0.1, noise_sigma=1e-4, seed=1)  # compile / load the cache
    _, n_siso, make = _loop_args()
    n_arm, make_arm = _arm2_loop_args(cfg)
    closed_loop(*make())
    best, best_siso, best_sim = np.inf, np.inf, np.inf
    for _ in range(repeats):  # interleaved with the SISO loop: both see the same load
        a = make()
        t0 = time.perf_counter()
        closed_loop(*a)
        best_siso = min(best_siso, (time.perf_counter() - t0) / n_siso * 1e9)
        a = make_arm()  # the compiled loop alone, as the SISO figure (no log, packed before)
        t0 = time.perf_counter()
        closed_loop(*a)
        best = min(best, (time.perf_counter() - t0) / n_arm * 1e9)
        t0 = time.perf_counter()  # the whole rfpt.robots.simulate_arm2 call, with its full log
        run = simulate_arm2(cfg, 10.0, noise_sigma=1e-4, seed=1)
        best_sim = min(best_sim, (time.perf_counter() - t0) / n_arm * 1e9)
    out: dict = {"arm2_compiled_ns_per_step": best, "siso_interleaved_ns_per_step": best_siso,
                 "arm2_compiled_vs_siso_ratio": best / best_siso,
                 "arm2_simulate_ns_per_step": best_sim,
                 "arm2_compiled_metrics_identical": bool(np.array_equal(
                     a[20], run.metrics_array))}
    for key, name in (("arm2", "arm2_mujoco_pinocchio"), ("arm6", "arm6_mujoco_pinocchio")):
        base = load_scenario(name)
        base.simulate(duration=0.1)
        for suffix, integrator, n_sub in (("", "Euler", 1), ("_rk4x4", "RK4", 4)):
            sc = base.with_overrides({"plant.integrator": integrator,
                                      "simulation.substeps": n_sub})
            t = min(sc.simulate(duration=1.0).seconds for _ in range(max(repeats // 3, 2)))
            out[f"{key}_mujoco_pinocchio{suffix}_us_per_step"] = t / 1000 * 1e6
    return out


def bench_mujoco_batch(repeats: int, runs: int = 16, duration: float = 0.5) -> dict:
    """``mujoco_batch_speedup_2threads``: the serial loop's wall time over the MuJoCo batch's on
    2 threads, the same runs of ``arm6_mujoco_pinocchio`` (MuJoCo RK4 x 4, the Pinocchio model
    in object mode), interleaved so that both see the same load, best of ``repeats`` each."""
    from rfpt.experiments import load_scenario
    from rfpt.sim._batch import run_spec
    from rfpt.sim._mujoco_batch import run_mujoco_batch

    base = load_scenario("arm6_mujoco_pinocchio").with_overrides({"duration": duration})
    seeds = list(range(1, runs + 1))
    specs = [run_spec(base, s, base.error_bound) for s in seeds]
    base.simulate(seed=1, duration=0.01)  # compile / load the caches
    run_mujoco_batch(specs[:2], threads=2)
    serial_best, equal = np.inf, True
    best = {1: np.inf, 2: np.inf}
    for _ in range(repeats):
        t0 = time.perf_counter()
        serial = np.array([base.simulate(seed=s).metrics_array for s in seeds])
        serial_best = min(serial_best, time.perf_counter() - t0)
        for threads in (2, 1):
            t0 = time.perf_counter()
            res = run_mujoco_batch(specs, threads=threads)
            best[threads] = min(best[threads], time.perf_counter() - t0)
            equal = equal and bool(np.array_equal(serial,
                                                  res.metrics_array[:, :serial.shape[1]]))
    cycles = runs * round(duration / float(base.controller.dt))
    return {"mujoco_batch_speedup_2threads": serial_best / best[2],
            "mujoco_batch_speedup_1thread": serial_best / best[1],
            "mujoco_batch_bit_equal": equal, "mujoco_batch_runs": runs,
            "mujoco_batch_serial_us_per_cycle": serial_best / cycles * 1e6,
            "mujoco_batch_2threads_us_per_cycle": best[2] / cycles * 1e6,
            "mujoco_batch_1thread_us_per_cycle": best[1] / cycles * 1e6}


def _arm2_loop_args(cfg):
    """``(n_steps, make)`` of the one compiled loop on the closed-form arm: the arguments
    ``rfpt.robots.simulate_arm2(cfg, 10.0, noise_sigma=1e-4, seed=1)`` passes, but without the
    log (as ``_loop_args``: the figure is the loop's, its arguments packed outside the timer)."""
    from rfpt.controllers import controller_kind
    from rfpt.controllers._dispatch import controller_function
    from rfpt.plants._arm2 import Arm2Parameters
    from rfpt.plants._model import model_function
    from rfpt.robots._loop import CosineTrajectory
    from rfpt.sim import N_FAULT_FIELDS, N_TIMING, Actuator, Sensor, arm2_plant
    from rfpt.sim._loop import n_log, n_metrics
    from rfpt.sim._run import plant_arguments

    plant = arm2_plant(Arm2Parameters())
    kind, size = controller_kind(cfg)
    n_steps = int(round(10.0 / cfg.dt))
    ref, advance, derivative = plant_arguments(plant.kind, plant.impl, plant.n_joints)
    model_fn = model_function(getattr(cfg, "model", None))
    controller_fn = controller_function(kind, cfg.pack())
    traj, sensor, actuator = (CosineTrajectory().pack(), Sensor(noise_sigma=1e-4).pack(),
                              Actuator().pack())

    def make():
        return (plant.kind, plant.params, ref, plant.x0.copy(), plant.output_indices, kind,
                cfg.pack(), np.zeros(size), traj, sensor, actuator, np.zeros(N_TIMING),
                float(cfg.dt), n_steps, 4, 1, np.zeros((0, N_FAULT_FIELDS)), 10.0,
                np.zeros((0, n_log(plant.n_joints))), 1, np.zeros(n_metrics(plant.n_joints)),
                advance, derivative, model_fn, controller_fn)
    return n_steps, make


def _rigid_body_loops():
    """Compiled loops of ``n`` calls of the table RNEA / forward dynamics (one position moved a
    little each call, so that nothing is hoisted out of the loop)."""
    from numba import njit

    from rfpt.plants._rigid_body import forward_dynamics_into, rnea_into

    @njit(cache=True, error_model="numpy")
    def rnea_calls(table, q, dq, ddq, tau, work, n):  # pragma: no cover - compiled
        q0 = q[0]
        for k in range(n):
            q[0] = q0 + k * 1e-9
            rnea_into(table, q, dq, ddq, tau, work)
        q[0] = q0

    @njit(cache=True, error_model="numpy")
    def fd_calls(table, q, dq, tau, ddq, work, n):  # pragma: no cover - compiled
        q0 = q[0]
        for k in range(n):
            q[0] = q0 + k * 1e-9
            forward_dynamics_into(table, q, dq, tau, ddq, work)
        q[0] = q0

    return rnea_calls, fd_calls


def bench_rigid_body(repeats: int, calls: int = 20_000) -> dict:
    """The rigid-body table on the UR5 of example-robot-data (docs/robots.md, "The rigid-body
    table"): ns per compiled RNEA call (``ur5_model_call_ns``) and forward dynamics call,
    measured inside a compiled loop of ``calls`` calls (median over ``repeats`` loops), and
    per call from Python (the numba dispatcher) beside ``pinocchio.rnea`` / ``pinocchio.aba``
    called from Python, all interleaved in the same run."""
    import pinocchio as pin

    from rfpt.plants._rigid_body import (
        forward_dynamics_into,
        pinocchio_configuration,
        rnea_into,
        work_size,
    )
    from rfpt.plants._urdf import example_robot_data_path, load_urdf

    robot = load_urdf(example_robot_data_path("ur_description/urdf/ur5_robot.urdf"))
    table = robot.table()
    model = robot.pinocchio_model()
    data = model.createData()
    rng = np.random.default_rng(0)
    q, dq, ddq = (rng.uniform(-1.0, 1.0, 6) for _ in range(3))
    tau, out, work = np.zeros(6), np.zeros(6), np.zeros(work_size(6))
    t = np.ascontiguousarray(table.data)
    rnea_calls, fd_calls = _rigid_body_loops()
    rnea_calls(t, q, dq, ddq, tau, work, 10)  # compile / load the cache
    fd_calls(t, q, dq, tau, out, work, 10)
    rnea_into(t, q, dq, ddq, tau, work)
    forward_dynamics_into(t, q, dq, tau, out, work)

    def python_loop(fn, *args):
        def run(n):
            for _ in range(n):
                fn(*args)
        return run

    qp = pinocchio_configuration(table, q)
    cases = {  # key: (function of n calls, n); interleaved, so that all see the same load
        "ur5_model_call_ns": (lambda n: rnea_calls(t, q, dq, ddq, tau, work, n), calls),
        "ur5_forward_dynamics_call_ns": (lambda n: fd_calls(t, q, dq, tau, out, work, n),
                                         calls),
        "ur5_model_python_call_ns": (python_loop(rnea_into, t, q, dq, ddq, tau, work),
                                     calls // 10),
        "ur5_forward_dynamics_python_call_ns": (
            python_loop(forward_dynamics_into, t, q, dq, tau, out, work), calls // 10),
        "ur5_pinocchio_rnea_python_call_ns": (python_loop(pin.rnea, model, data, qp, dq, ddq),
                                              calls // 10),
        "ur5_pinocchio_aba_python_call_ns": (python_loop(pin.aba, model, data, qp, dq, tau),
                                             calls // 10),
    }
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(repeats):
        for key, (fn, n) in cases.items():
            t0 = time.perf_counter_ns()
            fn(n)
            times[key].append((time.perf_counter_ns() - t0) / n)
    return {k: float(np.median(v)) for k, v in times.items()}


def _ur5_doc(engine: str = "compiled", plant: str = "pinocchio") -> dict:
    """The UR5 benchmark scenario (example-robot-data): RFPT (projection form) with a model
    carrying a 0.5 kg payload the arm does not, a 20 % light forearm and a shifted upper-arm
    centre of mass; RK4 x 4 per 1 ms."""
    from rfpt.plants._urdf import example_robot_data_path

    ur5 = str(example_robot_data_path("ur_description/urdf/ur5_robot.urdf"))
    plant_t = {"kind": "pinocchio", "urdf": ur5, "engine": engine} if plant == "pinocchio" \
        else {"kind": "mujoco", "path": ur5, "integrator": "RK4"}
    return {
        "name": "ur5_bench", "duration": 1.0, "seed": 3, "plant": plant_t,
        "controller": {
            "kind": "rfpt", "variant": "double_compartment_aligned",
            "deformation": "projection", "lambda": 16.0, "order": 3, "k_c": 1.0e5, "b_c": -1,
            "a_c": 9.0e-6, "dt": 0.001, "tau": 0.001,
            "model": {"kind": "pinocchio", "urdf": ur5, "engine": engine, "perturbations": [
                {"link": "wrist_3_link", "payload": {"mass": 0.5, "com": [0.0, 0.0, 0.05],
                                                     "inertia": [4e-4, 4e-4, 2e-4]}},
                {"link": "forearm_link", "mass_scale": 0.8},
                {"link": "upper_arm_link", "com_shift": [0.01, 0.0, -0.02]}]}},
        "trajectory": {"kind": "cosine", "amplitude": [30.0, 20.0, 25.0, 30.0, 30.0, 45.0],
                       "offset": [0.0, -60.0, 60.0, 0.0, 30.0, 0.0], "frequency": 0.5},
        "sensor": {"noise_sigma": 1.0e-4},
        "simulation": {"substeps": 4},
    }


def bench_urdf(repeats: int, n_runs: int = 32) -> dict:
    """URDF robots compiled (module docstring): the UR5 scenario's whole closed-loop cycle
    with the table plant and model, against the Pinocchio-stepped and the MuJoCo-plant loops of
    the same scenario (interleaved, best of each); its batch of ``n_runs`` payload variants on
    1 and 2 threads; ``Controller.step`` with the UR5 table model."""
    import copy

    from rfpt.experiments import load_scenario
    from rfpt.experiments._scenario import scenario_from_dict
    from rfpt.sim import simulate_batch
    from rfpt.sim._batch import pack_runs, run_packed, run_spec
    from rfpt.sim._kernel import closed_loop

    compiled = scenario_from_dict(_ur5_doc(), None)
    stepped = scenario_from_dict(_ur5_doc("pinocchio"), None)
    spec = run_spec(compiled)
    batch1 = pack_runs([spec])
    n_steps = int(batch1.n_steps[0])
    _, n_siso, make = _loop_args(plant=compiled.plant, controller=compiled.controller)

    def make_ur5():
        a = list(make())
        a[3] = compiled.plant.x0.copy()
        a[8] = spec.trajectory.pack()
        a[9], a[10] = compiled.sensor.pack(), compiled.actuator.pack()
        a[13], a[15] = n_steps, compiled.seed
        a[18] = np.zeros((0, a[18].shape[1]))
        return a

    closed_loop(*make_ur5())  # compile / load the cache
    cases = {"ur5_compiled": (lambda: closed_loop(*make_ur5()), n_steps),
             "ur5_pinocchio_stepped": (lambda: stepped.simulate(duration=0.2), 200)}
    try:
        mujoco = scenario_from_dict(_ur5_doc(plant="mujoco"), None)
        mujoco.simulate(duration=0.01)
        cases["ur5_mujoco_pinocchio_rk4x4"] = (lambda: mujoco.simulate(duration=0.2), 200)
    except Exception as exc:  # noqa: BLE001 -- a note in the results, not a failure
        mujoco_note = f"{type(exc).__name__}: {str(exc).splitlines()[0][:120]}"
    else:
        mujoco_note = ""
    stepped.simulate(duration=0.01)
    # wall time and this process's CPU time (the machine may be shared: CPU time is what
    # the cycle costs on a core of its own)
    best = {f"{k}_{c}us_per_step": np.inf for k in cases for c in ("", "cpu_")}
    for _ in range(repeats):
        for key, (fn, cycles) in cases.items():
            c0, t0 = time.process_time(), time.perf_counter()
            fn()
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            best[f"{key}_us_per_step"] = min(best[f"{key}_us_per_step"], wall / cycles * 1e6)
            best[f"{key}_cpu_us_per_step"] = min(best[f"{key}_cpu_us_per_step"],
                                                 cpu / cycles * 1e6)
    out: dict = dict(best)
    for c in ("", "cpu_"):
        slow = [v for k, v in best.items() if k.endswith(f"_{c}us_per_step")
                and not k.startswith("ur5_compiled") and (c or "_cpu_" not in k)]
        out[f"ur5_compiled_{c}speedup_vs_python_stepped"] = min(slow) / best[
            f"ur5_compiled_{c}us_per_step"]
    if mujoco_note:
        out["ur5_mujoco_note"] = mujoco_note
    # the batch: payload variants, bit-equal to the single runs, 1 vs 2 threads
    scs = []
    for i in range(n_runs):
        d = _ur5_doc()
        d["plant"]["perturbations"] = [{"link": "tool0", "payload": {"mass": 0.1 + 0.05 * i}}]
        scs.append(scenario_from_dict(copy.deepcopy(d), None))
    packed = pack_runs([run_spec(s) for s in scs])
    run_packed(packed.take(np.arange(2)), threads=2)
    # the same for the SISO batch (64 seeds x 4 s of the benchmark scenario): on a shared
    # machine its scaling, measured interleaved, says what the cores allowed
    siso = load_scenario(SCENARIO).with_overrides({"duration": 4.0})
    siso_packed = pack_runs([run_spec(siso, seed=i) for i in range(64)])
    run_packed(siso_packed.take(np.arange(2)), threads=2)
    wall, cpu = {1: np.inf, 2: np.inf}, {1: np.inf, 2: np.inf}
    siso_wall = {1: np.inf, 2: np.inf}
    for _ in range(max(repeats // 2, 2)):  # interleaved: both see the same load
        for threads in (1, 2):
            c0, t0 = time.process_time(), time.perf_counter()
            res = run_packed(packed, threads=threads)
            wall[threads] = min(wall[threads], time.perf_counter() - t0)
            cpu[threads] = min(cpu[threads], time.process_time() - c0)
            t0 = time.perf_counter()
            run_packed(siso_packed, threads=threads)
            siso_wall[threads] = min(siso_wall[threads], time.perf_counter() - t0)
    single = simulate_batch(scs[:2], threads=1).metrics_array
    out["ur5_batch_runs"] = n_runs
    out["ur5_batch_us_per_step_1_thread"] = wall[1] / (n_runs * n_steps) * 1e6
    out["ur5_batch_us_per_step_2_threads"] = wall[2] / (n_runs * n_steps) * 1e6
    out["ur5_batch_speedup_2threads"] = wall[1] / wall[2]
    # CPU time of both threads over that of one: 1.0 is perfect scaling given 2 free cores
    out["ur5_batch_cpu_2threads_over_1"] = cpu[2] / cpu[1]
    out["siso_batch_speedup_2threads_same_run"] = siso_wall[1] / siso_wall[2]
    out["ur5_batch_bit_equal"] = bool(np.array_equal(res.metrics_array[:2], single))
    return out


def bench_trajectories(repeats: int) -> dict:
    """The trajectory evaluator in a compiled loop (module docstring): 6-joint ruckig
    waypoints (8 seeded waypoints, UR5-like limits), the SISO sine by today's ``nominal`` and
    by ``reference_at``, the 6-joint cosine; each loop over the same 1 ms instants."""
    from numba import njit

    from rfpt.sim import nominal
    from rfpt.trajectories import Cosine, Sine, Waypoints, reference_at, reference_scalar

    rng = np.random.default_rng(0)
    points = np.vstack([np.zeros(6), rng.uniform(-1.5, 1.5, (7, 6))])
    ruck = Waypoints(points, [3.15, 3.15, 3.15, 3.2, 3.2, 3.2], [8.0, 8.0, 8.0, 12.0, 12.0, 12.0],
                     [80.0, 80.0, 80.0, 120.0, 120.0, 120.0], mode="pass")
    t = np.arange(int(ruck.duration / 1e-3)) * 1e-3

    @njit(cache=False, error_model="numpy")
    def loop(p, t, n):
        q, dq, ddq = np.empty(n), np.empty(n), np.empty(n)
        acc = 0.0
        for i in range(t.size):
            reference_at(p, t[i], q, dq, ddq)
            acc += q[0] + dq[n - 1] + ddq[0]
        return acc

    @njit(cache=False, error_model="numpy")
    def loop_nominal(p, t):
        acc = 0.0
        for i in range(t.size):
            q, dq, ddq = nominal(p, t[i])
            acc += q + dq + ddq
        return acc

    @njit(cache=False, error_model="numpy")
    def loop_scalar(p, t):
        acc = 0.0
        for i in range(t.size):
            q, dq, ddq = reference_scalar(p, t[i])
            acc += q + dq + ddq
        return acc

    from rfpt import Trajectory

    packs = {"ruckig": ruck.pack(), "sine": Sine().pack(), "nominal": Trajectory().pack(),
             "cosine": Cosine([0.5, 0.3, 0.4, 0.5, 0.5, 0.8], 0.5).pack()}
    cases = {"reference_eval_ns": lambda: loop(packs["ruckig"], t, 6),
             "reference_eval_sine_ns": lambda: loop(packs["sine"], t, 1),
             "reference_eval_scalar_sine_ns": lambda: loop_scalar(packs["sine"], t),
             "reference_eval_nominal_ns": lambda: loop_nominal(packs["nominal"], t),
             "reference_eval_cosine6_ns": lambda: loop(packs["cosine"], t, 6)}
    best = dict.fromkeys(cases, np.inf)
    for f in cases.values():
        f()  # compile
    for _ in range(repeats):
        for key, f in cases.items():
            t0 = time.perf_counter()
            f()
            best[key] = min(best[key], (time.perf_counter() - t0) / t.size * 1e9)
    return best | {"reference_eval_intervals": int(ruck.breakpoints.size - 1),
                   "reference_eval_steps": int(t.size),
                   "reference_eval_vs_nominal_ratio": best["reference_eval_ns"]
                   / best["reference_eval_nominal_ns"],
                   "reference_eval_sine_vs_nominal_ratio": best["reference_eval_sine_ns"]
                   / best["reference_eval_nominal_ns"],
                   "reference_eval_scalar_sine_vs_nominal_ratio":
                   best["reference_eval_scalar_sine_ns"] / best["reference_eval_nominal_ns"]}


def bench_pil_keys(cycles: int) -> dict:
    """The ``pil_*`` keys of benchmarks/bench_pil.py (QEMU): lockstep cycles per second and
    round-trip times, lockstep and real time."""
    if shutil.which("arm-none-eabi-gcc") is None or shutil.which("qemu-system-arm") is None:
        return {"pil_skipped": "arm-none-eabi-gcc or qemu-system-arm not found"}
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_pil

    return bench_pil.run(cycles)


def machine() -> dict:
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    except OSError:
        lscpu = ""
    info = {ln.split(":", 1)[0].strip(): ln.split(":", 1)[1].strip()
            for ln in lscpu.splitlines() if ":" in ln}
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    import numba

    return {"model": info.get("Model name"), "cpus": info.get("CPU(s)"),
            "python": platform.python_version(), "numba": numba.__version__,
            "loadavg_at_start": load}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the results to this JSON file")
    ap.add_argument("--quick", action="store_true", help="fewer seeds and runs (smoke test)")
    parts = ["single", "python", "c", "batch", "cold", "memory", "api", "app", "robots", "user",
             "model", "pil", "rigid_body", "trajectories", "mujoco_batch", "urdf", "warm_run",
             "ur5_step"]
    ap.add_argument("--skip", nargs="*", default=[], choices=parts[1:])
    ap.add_argument("--only", nargs="*", default=None, choices=parts,
                    help="run only these parts (e.g. --only pil)")
    ap.add_argument("--pil-cycles", type=int, default=None,
                    help="cycles of each PIL run (default 5000, --quick 1000)")
    ap.add_argument("--mem-duration", type=float, default=1.0,
                    help="simulated seconds of each run of the 100,000-run sweep")
    args = ap.parse_args()
    if args.only is not None:
        args.skip = [p for p in parts if p not in args.only]
    sys.path.insert(0, str(SRC))
    res: dict = {"command": " ".join(["python", "benchmarks/run.py", *sys.argv[1:]]),
                 "machine": machine()}
    print(f"machine: {res['machine']}", flush=True)
    if "single" not in args.skip:
        res.update(bench_single(repeats=5 if args.quick else 15))
        print(f"single run: {res['single_run_ns_per_step']:.1f} ns/step", flush=True)
    else:  # the parts compared with it need it
        args.skip = sorted(set(args.skip) | {"c", "python"})
    if "c" not in args.skip:
        res.update(bench_c(5 if args.quick else 15, res))
        print(f"C loop: {res['c_loop_ns_per_step']:.1f} ns/step; final state {res['c_final_state']}"
              f" vs rfpt {res['final_state']} (max diff {res['c_final_state_max_abs_diff']:.3g}"
              f", ok={res['c_final_state_ok']})", flush=True)
        res["single_vs_c_ratio"] = res["single_run_ns_per_step"] / res["c_loop_ns_per_step"]
    if "python" not in args.skip:
        res.update(bench_python(0.1 if args.quick else 0.5))
        res["python_vs_single_speedup"] = (res["python_loop_ns_per_step"]
                                           / res["single_run_ns_per_step"])
        print(f"plain Python: {res['python_loop_ns_per_step']:.0f} ns/step "
              f"({res['python_vs_single_speedup']:.0f}x slower)", flush=True)
    if "user" not in args.skip:
        res.update(bench_user_plants(5 if args.quick else 15, 0.1 if args.quick else 0.5))
        print(f"user plants: built-in {res['builtin_plant_ns_per_step']:.1f}, in place "
              f"{res['user_plant_ns_per_step']:.1f} ({res['user_vs_builtin_ratio']:.3f}x), "
              f"returning {res['user_plant_returning_ns_per_step']:.1f}, Python "
              f"{res['python_plant_ns_per_step']:.0f} ns/step; final states identical: "
              f"{res['user_plant_final_state_identical']}", flush=True)
    if "model" not in args.skip:
        res.update(bench_user_model(5 if args.quick else 15))
        print(f"user model: built-in {res['builtin_model_ns_per_step']:.1f}, compiled user "
              f"inverse {res['user_model_ns_per_step']:.1f} ns/step "
              f"({res['user_model_vs_builtin_ratio']:.3f}x); final states identical: "
              f"{res['user_model_final_state_identical']}", flush=True)
    if "api" not in args.skip:
        res.update(bench_api())
        print(f"Controller.step (one axis): median {res['per_step_api_median_ns']:.0f} ns, p99 "
              f"{res['per_step_api_p99_ns']:.0f} ns ({res['per_step_api_over_cycle']:.2f}x "
              f"its compiled cycle alone, {res['per_step_api_cycle_alone_ns']:.0f} ns)",
              flush=True)
    if "app" not in args.skip:
        res.update(bench_app(1 if args.quick else 3))
        print(f"rfpt app redraw: median {res['app_redraw_ms']:.1f} ms, max "
              f"{res['app_redraw_ms_max']:.1f} ms over {res['app_redraw_changes']} changes",
              flush=True)
    if "robots" not in args.skip:
        res.update(bench_robots(3 if args.quick else 15))
        print(f"robots: arm2 compiled {res['arm2_compiled_ns_per_step']:.0f} ns/step "
              f"({res['arm2_compiled_vs_siso_ratio']:.2f}x the SISO loop; simulate_arm2 "
              f"{res['arm2_simulate_ns_per_step']:.0f} ns/step, metrics identical: "
              f"{res['arm2_compiled_metrics_identical']}); MuJoCo + Pinocchio "
              f"arm2 {res['arm2_mujoco_pinocchio_us_per_step']:.1f} us/step, arm6 "
              f"{res['arm6_mujoco_pinocchio_us_per_step']:.1f} us/step (RK4 x 4: "
              f"{res['arm2_mujoco_pinocchio_rk4x4_us_per_step']:.1f}, "
              f"{res['arm6_mujoco_pinocchio_rk4x4_us_per_step']:.1f})", flush=True)
    if "rigid_body" not in args.skip:
        res.update(bench_rigid_body(5 if args.quick else 31))
        print(f"rigid-body table (UR5): RNEA {res['ur5_model_call_ns']:.0f} ns, forward "
              f"dynamics {res['ur5_forward_dynamics_call_ns']:.0f} ns per compiled call; from "
              f"Python {res['ur5_model_python_call_ns']:.0f} / "
              f"{res['ur5_forward_dynamics_python_call_ns']:.0f} ns (pinocchio.rnea "
              f"{res['ur5_pinocchio_rnea_python_call_ns']:.0f}, pinocchio.aba "
              f"{res['ur5_pinocchio_aba_python_call_ns']:.0f} ns)", flush=True)
    if "urdf" not in args.skip:
        res.update(bench_urdf(3 if args.quick else 7))
        print(f"URDF robots (UR5, RK4 x 4 per 1 ms): compiled {res['ur5_compiled_us_per_step']:.1f}"
              f" us/cycle (CPU {res['ur5_compiled_cpu_us_per_step']:.1f}), Pinocchio-stepped "
              f"{res['ur5_pinocchio_stepped_us_per_step']:.1f}, MuJoCo plant "
              f"{res.get('ur5_mujoco_pinocchio_rk4x4_us_per_step', float('nan')):.1f} "
              f"({res['ur5_compiled_speedup_vs_python_stepped']:.1f}x; CPU "
              f"{res['ur5_compiled_cpu_speedup_vs_python_stepped']:.1f}x); batch 2 threads "
              f"{res['ur5_batch_speedup_2threads']:.2f}x 1 (SISO batch in the same run "
              f"{res['siso_batch_speedup_2threads_same_run']:.2f}x; bit-equal "
              f"{res['ur5_batch_bit_equal']})", flush=True)
    if "ur5_step" not in args.skip:
        res.update(bench_ur5_step())
        print(f"Controller.step (UR5 table model): median "
              f"{res['joint_controller_step_us_ur5']:.2f} us, p99 "
              f"{res['joint_controller_step_us_ur5_p99']:.2f} us "
              f"({res['joint_controller_step_ur5_over_cycle']:.2f}x its compiled cycle alone, "
              f"{res['joint_controller_step_us_ur5_cycle_alone']:.2f} us)", flush=True)
    if "trajectories" not in args.skip:
        res.update(bench_trajectories(3 if args.quick else 15))
        print(f"trajectories: 6-joint ruckig {res['reference_eval_ns']:.1f} ns/eval "
              f"({res['reference_eval_intervals']} pieces; "
              f"{res['reference_eval_vs_nominal_ratio']:.2f}x today's one-axis nominal "
              f"{res['reference_eval_nominal_ns']:.1f} ns), sine "
              f"{res['reference_eval_sine_ns']:.1f} ns (scalar path "
              f"{res['reference_eval_scalar_sine_ns']:.1f} ns), 6-joint cosine "
              f"{res['reference_eval_cosine6_ns']:.1f} ns", flush=True)
    if "mujoco_batch" not in args.skip:
        res.update(bench_mujoco_batch(2 if args.quick else 5))
        print(f"MuJoCo batch (arm6, {res['mujoco_batch_runs']} runs): "
              f"{res['mujoco_batch_speedup_2threads']:.2f}x the serial loop on 2 threads, "
              f"{res['mujoco_batch_speedup_1thread']:.2f}x on 1 "
              f"({res['mujoco_batch_2threads_us_per_cycle']:.1f} vs "
              f"{res['mujoco_batch_serial_us_per_cycle']:.1f} us per run-cycle), bit-equal: "
              f"{res['mujoco_batch_bit_equal']}", flush=True)
    if "batch" not in args.skip:
        res.update(bench_batch(100 if args.quick else 1000, with_c="c" not in args.skip,
                               rounds=1 if args.quick else 3))
        s1, s2 = res["batch_steps_per_second_1_thread"], res["batch_steps_per_second_2_threads"]
        if s1 and s2:
            res["batch_scaling_1_to_2"] = s2 / s1
        print(f"batch: {s1:.3g} steps/s (1 thread), {s2:.3g} steps/s (2 threads)", flush=True)
        if "batch_vs_c_openmp_2_threads" in res:
            print(f"C + OpenMP batch: {res['c_openmp_batch_steps_per_second_1_thread']:.3g} / "
                  f"{res['c_openmp_batch_steps_per_second_2_threads']:.3g} steps/s; rfpt / C "
                  f"{res['batch_vs_c_openmp_1_thread']:.3f} (1 thread), "
                  f"{res['batch_vs_c_openmp_2_threads']:.3f} (2 threads); max error differs by "
                  f"{res['c_openmp_batch_max_error_max_abs_diff']:.3g}", flush=True)
    if "cold" not in args.skip:
        res.update(bench_cold_start())
        print(f"cold start ({res['cold_start_command']}): cache on "
              f"{res['cold_start_s_cache_on']:.2f} s, off {res['cold_start_s_cache_off']:.2f} s",
              flush=True)
    if "warm_run" not in args.skip:
        res.update(bench_warm_run())
        print("warm rfpt run (median of 3): " + ", ".join(
            f"{n} {res[f'warm_run_s_{n}']:.2f} s (CPU {res[f'warm_run_cpu_s_{n}']:.2f} s)"
            for n in WARM_RUN_SCENARIOS) + f"; load average {res['warm_run_loadavg']}",
            flush=True)
    if "memory" not in args.skip:
        res.update(bench_memory(10_000 if args.quick else 100_000, args.mem_duration))
        print(f"sweep of {res['sweep_100k_runs']} runs: peak RSS "
              f"{res['sweep_100k_peak_rss_mb']:.0f} MB, {res['sweep_100k_wall_s']:.1f} s",
              flush=True)
    if "pil" not in args.skip:
        res.update(bench_pil_keys(args.pil_cycles or (1000 if args.quick else 5000)))
        if "pil_skipped" in res:
            print(f"PIL: skipped ({res['pil_skipped']})", flush=True)
        else:
            print(f"PIL (QEMU): lockstep {res['pil_lockstep_cycles_per_s']:.0f} cycles/s, RTT "
                  f"median {res['pil_lockstep_rtt_us_median']:.0f} us, p99 "
                  f"{res['pil_lockstep_rtt_us_p99']:.0f} us; real time RTT median "
                  f"{res['pil_realtime_rtt_us_median']:.0f} us, p99 "
                  f"{res['pil_realtime_rtt_us_p99']:.0f} us, deadline misses "
                  f"{res['pil_realtime_deadline_misses']}; arm2 lockstep "
                  f"{res['pil_arm2_lockstep_cycles_per_s']:.0f} cycles/s", flush=True)
    res["loadavg_at_end"] = os.getloadavg() if hasattr(os, "getloadavg") else None
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
