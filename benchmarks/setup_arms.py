"""The setup rule on further arms of example-robot-data (docs/robots.md §5, "The setup rule on
other arms"): for each arm a scenario like the shipped UR5's -- MuJoCo plant from the URDF
(grippers locked; RK4 sub-steps by the RK4 step rule; Collada meshes, which MuJoCo does not
read, dropped), a perturbed Pinocchio model (a payload on the last link, one link 20 % light,
one 50 % more inertia), a ruckig waypoint motion near the arm's configuration of least gravity
torque, sigma = 1e-4 rad -- the rule's picks, then RFPT with them and CTC (the same model and
Lambda): per joint the RMS torque against the effort limit, the share of saturated cycles,
the steady-state max error and its ratio to CTC's.

    python benchmarks/setup_arms.py [--duration 10] [--probe SECONDS] [--json FILE] [ARM ...]

(ARM: kinova, z1, xarm7, z1_no_stiction, ur5, panda; default the first three.)  The scenario
files it builds are written beside the JSON (or into a temporary folder), so that any run can
be repeated with ``rfpt setup`` / ``rfpt run``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

ARMS = {
    # name: (URDF under example-robot-data/robots, joints to lock, payload link, mass)
    "kinova": ("kinova_description/robots/kinova.urdf", [], "j2s6s200_link_6", 0.4),
    "z1": ("z1_description/urdf/z1.urdf", ["jointGripper"], "link06", 0.3),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", [], "link7", 0.5),
}
PLANT_OVERRIDES = {"z1_no_stiction": ("z1", {"frictionloss": 0.0})}
"""Variants of an arm: the same scenario with ``[plant]`` keys set (the z1 without MuJoCo's
friction loss, to show what its stiction costs)."""


def _without_collada(rel: str, folder: Path) -> str:
    """The URDF as a ``package://`` name, or, when it has Collada (.dae) meshes, which MuJoCo
    does not read, a copy without its visual and collision geometry in ``folder`` (the
    dynamics come from ``<inertial>`` alone)."""
    import xml.etree.ElementTree as ET

    from rfpt.plants._urdf import example_robot_data_path

    path = example_robot_data_path(rel)
    if ".dae" not in path.read_text():
        return f"package://example-robot-data/robots/{rel}"
    root = ET.parse(path).getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    out = folder / f"{path.stem}_no_meshes.urdf"
    ET.ElementTree(root).write(out)
    return str(out)


def arm_scenario(name: str, duration: float, folder: Path) -> dict:
    """The scenario document of one arm (the one schema; TOML-ready)."""
    import pinocchio as pin

    from rfpt.plants import rk4_stiffness
    from rfpt.plants._urdf import example_robot_data_path, load_urdf

    base, plant_keys = PLANT_OVERRIDES.get(name, (name, {}))
    rel, lock, payload_link, mass = ARMS[base]
    urdf = _without_collada(rel, folder)
    robot = load_urdf(example_robot_data_path(rel), lock=lock, meshes="drop")
    m = robot.pinocchio_model()
    n = int(m.nv)
    links = [m.frames[i].name for i in range(m.nframes)
             if m.frames[i].type == pin.FrameType.BODY]
    lo, hi, vel = [], [], []
    for j in range(1, m.njoints):
        jm = m.joints[j]
        iq, iv = jm.idx_q, jm.idx_v
        if jm.nq == 2:  # continuous: an angle without limits (a range of +-1.5 rad here)
            lo.append(-1.5)
            hi.append(1.5)
        else:
            lo.append(float(m.lowerPositionLimit[iq]))
            hi.append(float(m.upperPositionLimit[iq]))
        vel.append(float(m.velocityLimit[iv]))
    lo, hi = np.array(lo), np.array(hi)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    limits = np.array([float(v) for v in m.effortLimit])
    # the centre: of 400 seeded configurations in the middle 60 % of the ranges, the one whose
    # gravity torques are the smallest share of the limits (an arm at ease, as a user would
    # start); the waypoints: seeded, within +-25 % of the half-ranges around it
    from rfpt.plants._pinocchio import PinocchioModel

    local = urdf if not urdf.startswith("package://") else str(example_robot_data_path(rel))
    model = PinocchioModel(local, lock=lock)
    rng = np.random.default_rng(7)
    configs = mid + half * rng.uniform(-0.6, 0.6, (400, n))
    load = [np.max(np.abs(model.inverse_dynamics(q, np.zeros(n), np.zeros(n))) / limits)
            for q in configs]
    centre = configs[int(np.argmin(load))]
    points = [centre] + [centre + half * rng.uniform(-0.25, 0.25, n) for _ in range(4)] + [
        centre]
    vmax = [round(min(1.0, 0.5 * v), 3) for v in vel]
    perts = [{"link": payload_link, "payload": {"mass": mass, "com": [0.0, 0.0, 0.03],
                                                "inertia": [mass * 2e-3] * 3}}]
    body = [link for link in links if link != payload_link]
    if len(body) > 3:
        perts.append({"link": body[len(body) // 2], "mass_scale": 0.8})
        perts.append({"link": body[-1], "inertia_scale": 1.5})
    substeps = max(4, rk4_stiffness(robot.table(), 1e-3).n_sub)  # docs/robots.md, the RK4 rule
    return {
        "name": f"{name}_waypoints", "duration": duration, "seed": 1,
        "plant": {"kind": "mujoco", "path": urdf, "integrator": "RK4", "lock": lock,
                  "torque_limit": [float(v) for v in limits], **plant_keys},
        "controller": {"kind": "rfpt", "variant": "double_compartment_aligned",
                       "deformation": "projection", "lambda": 16.0, "order": 3,
                       "k_c": 1.0e5, "b_c": -1.0, "a_c": 9.0e-6, "dt": 0.001, "tau": 0.001,
                       "tau_acc": 0.005,
                       "model": {"kind": "pinocchio", "urdf": urdf, "lock": lock,
                                 "perturbations": perts}},
        "trajectory": {"kind": "waypoints", "mode": "pass",
                       "waypoints": [[round(float(x), 4) for x in p] for p in points],
                       "max_velocity": vmax, "max_acceleration": [2.0 * v for v in vmax],
                       "max_jerk": [10.0 * v for v in vmax]},
        "sensor": {"noise_sigma": 1.0e-4},
        "simulation": {"substeps": substeps},
    }


def measure_arm(path: Path, probe: float | None = None) -> dict:
    """The rule on the scenario file ``path``, then RFPT with its picks and CTC; with
    ``probe`` [s], the rule ranks under the model error identified from a probe run first
    (as ``rfpt setup --probe``)."""
    import tomllib

    from rfpt.calibrate import _setup as S
    from rfpt.calibrate._setup_model_error import model_error_from_log, probe_run
    from rfpt.experiments import load_scenario, scenario_from_dict

    sc = load_scenario(str(path))
    t0 = time.perf_counter()
    estimate = None
    if probe is not None:
        log = probe_run(sc, S.setup_text(S.setup_rule(sc), path.read_text()), path.parent,
                        probe, path.with_suffix(".probe.csv"))
        estimate = model_error_from_log(sc, log)
    rule = S.setup_rule(sc, model_error=estimate)
    rule_s = time.perf_counter() - t0
    text = S.setup_text(rule, path.read_text())
    path.write_text(text)
    picked = scenario_from_dict(tomllib.loads(text), path.parent)
    m = S.measure(picked)
    doc = tomllib.loads(text)
    c = doc["controller"]
    doc["controller"] = {"kind": "ctc", "lambda": rule.lambda_, "order": c["order"],
                         "dt": c["dt"], "model": c["model"]}
    ctc = scenario_from_dict(doc, path.parent).simulate()
    limit = np.array(rule.torque_limit)
    return {
        "arm": path.stem, "n_joints": sc.n_joints, "rule_seconds": rule_s, "probe_s": probe,
        "variant": rule.variant, "lambda": rule.lambda_, "tau": rule.tau,
        "tau_acc": rule.tau_acc, "torque_limit": rule.torque_limit,
        "predicted_rms": rule.predicted_rms, "measured_rms": m["rms"],
        "predicted_noise_rms": rule.predicted_noise_rms, "measured_noise_rms": m["noise_rms"],
        "rms_share": list(np.array(m["rms"]) / limit),
        "predicted_peak": rule.predicted_peak, "measured_peak": m["peak"],
        "peak_share": list(np.array(m["peak"]) / limit),
        "saturated_share": m["saturated_share"],
        "ctc_saturated_share": S.saturated_share(ctc.u_command, limit),
        "steady_state_max_error": m["steady_state_max_error"],
        "ctc_steady_state_max_error": list(ctc.steady_state_max_error),
        "ratio": list(ctc.steady_state_max_error / np.array(m["steady_state_max_error"])),
        "diverged": m["diverged"] or bool(ctc.diverged),
    }


def main() -> None:
    import tomli_w

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("arms", nargs="*", default=list(ARMS))
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--probe", type=float, default=None, metavar="SECONDS",
                    help="rank under the model error identified from a probe run of SECONDS "
                         "(as rfpt setup --probe; docs/robots.md section 5)")
    args = ap.parse_args()
    folder = Path(args.json).parent if args.json else Path(tempfile.mkdtemp())
    out = []
    for name in args.arms:
        if name in ("ur5", "panda"):
            from rfpt.experiments._scenario import SCENARIO_DIR

            path = folder / f"{name}_waypoints.toml"
            path.write_text((SCENARIO_DIR / f"{name}_waypoints.toml").read_text())
        else:
            path = folder / f"{name}_waypoints.toml"
            path.write_text(tomli_w.dumps(arm_scenario(name, args.duration, folder)))
        r = measure_arm(path, args.probe)
        out.append(r)
        print(json.dumps(r))
        print(f"{name}: RMS share max {max(r['rms_share']):.3f}, saturated "
              f"{r['saturated_share']:.4f}, worst ratio to CTC {min(r['ratio']):.2f}",
              flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
