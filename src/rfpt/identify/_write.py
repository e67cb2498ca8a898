"""The identified scenario: ``identified.toml`` -- the plant is the identified model with the
identified sensor noise and timing, the controller's model is the identified model, the rest
(controller gains, trajectory, actuator) is the template scenario's.  Both are documents of
the one scenario schema: ``axis_scenario`` for an identified axis, ``robot_scenario`` for an
identified robot (a URDF written beside it).
"""

from __future__ import annotations

import copy
import math
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np

from ._models import COULOMB_SPEED

DEFAULT_AXIS_TEMPLATE = "vdp_double_compartment"
"""Template of an identified one-axis scenario when none is given (its controller and
trajectory)."""


def _timing_table(timing: Any, delay: float, dt: float, template: dict) -> dict[str, Any]:
    tm = timing.timing
    out = {"jitter": tm.jitter, "jitter_scale": tm.jitter_scale,
           "jitter_model": tm.jitter_model,
           "controller_dt": template.get("timing", {}).get("controller_dt", "nominal"),
           "read_latency": 0.0, "output_latency": min(delay, 0.999 * dt),
           "miss_probability": tm.miss_probability}
    return out


def motor_datasheet(prior_sheet: dict[str, float], b: float, tc: float,
                    w_c: float = COULOMB_SPEED) -> tuple[dict[str, float], float]:
    """A datasheet (the TOML table's fields) with the prior's rated voltage, stall torque,
    stall current and gear ratio -- so the same ``R``, ``k_t`` -- whose no-load current and
    speed give the prior's ``k_e`` and the identified viscous ``b`` and Coulomb ``tc``
    friction through ``rfpt.plants.derive_motor_parameters``; returns it and its
    ``coulomb_fraction``."""
    from ..plants import KG_CM, RPM

    u_n = prior_sheet["rated_voltage"]
    i_s = prior_sheet["stall_current"]
    k_t = prior_sheet["stall_torque_kg_cm"] * KG_CM / i_s
    r = u_n / i_s
    w0_prior = prior_sheet["no_load_speed_rpm"] * RPM
    k_e = (u_n - r * prior_sheet["no_load_current"]) / w0_prior
    b = max(b, 0.0)
    tc = max(tc, 0.0)
    th = 1.0
    for _ in range(20):  # k_t I0 - Tc tanh(w0 / wc) = b w0, w0 = (U_N - R I0) / k_e
        i0 = (b * u_n / k_e + tc * th) / (k_t + b * r / k_e)
        w0 = (u_n - r * i0) / k_e
        th = math.tanh(w0 / w_c)
    sheet = dict(prior_sheet)
    sheet["no_load_current"] = i0
    sheet["no_load_speed_rpm"] = w0 / RPM
    return sheet, (tc / (k_t * i0) if i0 > 0 else 0.0)


def axis_scenario(ident: Any, template: dict[str, Any] | None,
                  source: str = "") -> dict[str, Any]:
    """The identified one-axis scenario document (module docstring)."""
    from ..experiments import load_scenario

    doc = copy.deepcopy(template) if template else copy.deepcopy(
        load_scenario(DEFAULT_AXIS_TEMPLATE).source)
    name = f"{doc.get('name', 'scenario')}_identified"
    doc["name"] = name
    doc["description"] = (f"identified from {source or 'a log'} by rfpt identify "
                          f"--model {ident.kind}")
    ph = {k: v["value"] for k, v in ident.physical.items()}
    ctrl = doc.setdefault("controller", {})
    dt = float(ctrl.get("dt", ident.timing.dt))
    q0 = float(ident.signals.q[0, 0])
    if ident.kind == "affine":
        params = {"m": ph["m"], "d": ph["d"], "c": ph["c"], "o": ph["o"], "w_c": ph["w_c"]}
        doc["plant"] = {"kind": "python", "function": "rfpt.identify:affine_friction_rhs",
                        "x0": [q0, 0.0], "params": params}
        ctrl["model"] = {"kind": "python", "function": "rfpt.identify:affine_friction_inverse",
                         "params": dict(params)}
    elif ident.kind == "van_der_pol":
        params = {k: ph[k] for k in ("k", "a", "b1", "b2", "m")}
        doc["plant"] = {"kind": "van_der_pol", **params, "initial": {"q": q0, "dq": 0.0}}
        ctrl["model"] = {"kind": "van_der_pol", **params}
    else:
        plant = copy.deepcopy(doc.get("plant", {}))
        sheet, cf = motor_datasheet(plant["datasheet"], ph["viscous_friction"],
                                    ph["coulomb_friction"])
        ratio = float(sheet["gear_ratio"])
        rotor = float(plant.get("rotor_inertia", 1e-6))
        load = ph["inertia"] - rotor * ratio * ratio
        if load < 0:
            rotor, load = ph["inertia"] / (ratio * ratio), 0.0
        plant.update(rotor_inertia=rotor, load_inertia=load, coulomb_fraction=cf,
                     coulomb_speed=COULOMB_SPEED, datasheet=sheet)
        k = ph["spring_stiffness"]
        if k > 0:
            plant["spring"] = {"stiffness": k, "lever_arm": 1.0,
                               "rest_angle": ph["spring_rest_angle"]}
        else:
            plant.pop("spring", None)
        plant["initial"] = {"q": q0, "dq": 0.0}
        doc["plant"] = plant
        ctrl["model"] = {"kind": "python", "function": "rfpt.identify:motor_pwm_inverse",
                         "params": {n: ph[f"pwm_{n}"] for n in ("a", "d", "c", "s", "o")}}
    sensor = doc.setdefault("sensor", {})
    sensor.pop("counts_per_revolution", None)
    sensor.pop("quantum", None)
    if ident.noise.quantum > 0:
        counts = 2.0 * math.pi / ident.noise.quantum
        if abs(counts - round(counts)) < 1e-3 * counts:
            sensor["counts_per_revolution"] = int(round(counts))
        else:
            sensor["quantum"] = ident.noise.quantum
        sensor["noise_sigma"] = ident.noise.sigma_beyond_quantization
    else:
        sensor["noise_sigma"] = ident.noise.sigma
    doc["timing"] = _timing_table(ident.timing, ident.delay, dt, doc)
    return doc


def identified_urdf(ident: Any) -> str:
    """The URDF of the identified robot: its kinematics with the physically consistent link
    inertias and the joints' ``<dynamics damping friction>`` (viscous, Coulomb)."""
    reg = ident.regressor
    pin = reg._pin
    root = ET.fromstring(reg.urdf_text)
    links = {lk.get("name"): lk for lk in root.findall("link")}
    joints = {jt.get("name"): jt for jt in root.findall("joint")}
    n = reg.n
    th = ident.theta
    for j, lname in enumerate(reg.link_names):
        inertia = pin.Inertia.FromDynamicParameters(np.asarray(th[10 * j:10 * j + 10]))
        link = links[lname]
        for el in link.findall("inertial"):
            link.remove(el)
        el = ET.SubElement(link, "inertial")
        c = inertia.lever
        ET.SubElement(el, "origin", xyz=" ".join(repr(float(x)) for x in c), rpy="0 0 0")
        ET.SubElement(el, "mass", value=repr(float(inertia.mass)))
        i3 = inertia.inertia
        ET.SubElement(el, "inertia", ixx=repr(float(i3[0, 0])), ixy=repr(float(i3[0, 1])),
                      ixz=repr(float(i3[0, 2])), iyy=repr(float(i3[1, 1])),
                      iyz=repr(float(i3[1, 2])), izz=repr(float(i3[2, 2])))
    for j, jname in enumerate(reg.joint_names):
        jt = joints[jname]
        for el in jt.findall("dynamics"):
            jt.remove(el)
        ET.SubElement(jt, "dynamics", damping=repr(float(th[11 * n + j])),
                      friction=repr(float(th[12 * n + j])))
    return ET.tostring(root, encoding="unicode")


def robot_scenario(ident: Any, template: dict[str, Any] | None,
                   urdf_name: str = "identified.urdf") -> dict[str, Any]:
    """The identified robot scenario document (docs/scenarios.md): MuJoCo plant and Pinocchio
    model on ``urdf_name`` (written beside it by ``identified_urdf``), the plant's
    armature, damping and friction loss the identified ones.  The Pinocchio model reads the
    URDF's damping but not its ``friction`` nor an armature: the controller's model in this
    file lacks the Coulomb friction and the armature (the report says so;
    ``RobotIdentification.model`` has them)."""
    n = ident.regressor.n
    th = ident.theta
    doc = copy.deepcopy(template) if template else {}
    doc.pop("kind", None)
    doc["name"] = f"{doc.get('name', 'robot')}_identified"
    doc["description"] = (f"identified from {ident.signals.rows} samples by rfpt identify "
                          "--model robot")
    doc.setdefault("duration", 10.0)
    doc["plant"] = {"kind": "mujoco", "path": urdf_name, "integrator": "RK4",
                    "armature": [float(x) for x in th[10 * n:11 * n]],
                    "damping": [float(x) for x in th[11 * n:12 * n]],
                    "frictionloss": [float(x) for x in th[12 * n:13 * n]]}
    doc.setdefault("simulation", {})["substeps"] = 4
    ctrl = doc.setdefault("controller", {"kind": "rfpt", "variant": "double_compartment_aligned",
                                         "lambda": 16.0, "k_c": 1e5, "b_c": -1.0,
                                         "a_c": 0.9e-5, "tau": 1e-3})
    ctrl["dt"] = float(ctrl.get("dt", ident.timing.dt))
    ctrl["model"] = {"kind": "pinocchio", "urdf": urdf_name}
    if "trajectory" not in doc:
        doc["trajectory"] = {"kind": "cosine", "amplitude": [10.0] * n, "frequency": 0.5}
    sigmas = [z.sigma for z in ident.noise]
    doc["seed"] = int(doc.get("seed", 1))
    doc["sensor"] = {"noise_sigma": float(np.mean(sigmas))}
    return doc
