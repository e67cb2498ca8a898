"""``rfpt identify``: read, map, identify, write (every check before anything is written)."""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from ..logs._log import LogError

RFPT_CSV = {"q": "q_measured", "u": "u_applied", "stamps": "t"}
"""The mapping of rfpt's own time series (``rfpt run``, ``rfpt pil``) when none is given."""


def _mapping(args: argparse.Namespace, log: Any):
    from ..logs._cli import mapping_from_args
    from ..logs._mapping import mapping_from_dict

    if args.q is None and not args.map:
        tp = next(iter(log.topics.values()))
        if len(log.topics) == 1 and all(c in tp.fields for c in RFPT_CSV.values()):
            return mapping_from_dict(RFPT_CSV)
    return mapping_from_args(args)


def axis_prior(scenario: Any) -> dict[str, Any]:
    """What identification takes from a template one-axis scenario: the DC motor's known
    constants (datasheet)."""
    from ..plants._motor import (
        MP_BACK_EMF,
        MP_PWM_MAX,
        MP_RESISTANCE,
        MP_SUPPLY,
        MP_TORQUE_CONSTANT,
    )

    out: dict[str, Any] = {}
    if scenario is not None and scenario.source.get("plant", {}).get("kind") == "dc_motor":
        p = scenario.plant.params
        out["motor"] = {"torque_constant": float(p[MP_TORQUE_CONSTANT]),
                        "back_emf_constant": float(p[MP_BACK_EMF]),
                        "resistance": float(p[MP_RESISTANCE]),
                        "supply_voltage": float(p[MP_SUPPLY]), "pwm_max": float(p[MP_PWM_MAX])}
    return out


def _excitation(args: argparse.Namespace) -> int:
    from ..logs._output import check_out, staged
    from ._excitation import excitation_trajectory

    if not args.urdf:
        raise LogError("identify --excitation: needs --urdf (the robot's kinematics and limits)")
    check_out(args.out)
    traj, cond = excitation_trajectory(args.urdf, seed=args.seed)
    t = np.arange(0.0, args.duration, 1e-3)
    q, dq, ddq = traj.sample(t)
    import json

    header = ",".join(["t"] + [f"q[{j}]" for j in range(traj.n_joints)]
                      + [f"dq[{j}]" for j in range(traj.n_joints)]
                      + [f"ddq[{j}]" for j in range(traj.n_joints)])
    with staged(args.out, "rfpt identify") as tmp:
        np.savetxt(tmp / "excitation.csv", np.column_stack([t, q, dq, ddq]), delimiter=",",
                   header=header, comments="", fmt="%.17g")
        (tmp / "excitation.json").write_text(json.dumps(
            {"period": traj.period, "q0": traj.q0, "a": traj.a, "b": traj.b,
             "condition_number": cond}, indent=1))
    print(f"excitation: {traj.n_joints} joints, period {traj.period:g} s, condition number "
          f"{cond:.4g}; wrote {args.out}/excitation.csv")
    return 0


def run_identify(args: argparse.Namespace) -> int:
    """The command (module docstring)."""
    from ..logs._adapter import load_any_scenario
    from ..logs._mapping import select
    from ..logs._output import check_out
    from ..logs._readers import read_log
    from ._report import write_identification
    from ._write import axis_scenario, identified_urdf, robot_scenario

    if args.excitation:
        return _excitation(args)
    if not args.log:
        raise LogError("identify: give the LOG (or --excitation)")
    check_out(args.out)
    template = load_any_scenario(args.scenario) if args.scenario else None
    log = read_log(args.log, args.format)
    sig = select(log, _mapping(args, log))
    if args.model == "robot":
        from ._robot import identify_robot

        urdf = args.urdf
        model = (template.source.get("controller") or {}).get("model") \
            if template is not None else None
        if urdf is None and isinstance(model, dict) and model.get("kind") == "pinocchio":
            from ..experiments._toml_plants import find_robot_file

            urdf = str(find_robot_file("controller.model.urdf", model.get("urdf"),
                                       template.base_dir))
        if urdf is None:
            raise LogError("identify --model robot: needs --urdf (or a robot --scenario with "
                           "model.urdf)")
        ident = identify_robot(sig, urdf, cutoff=args.cutoff, holdout=args.holdout)
        src = _template_doc(template, args.scenario)
        doc = robot_scenario(ident, src)
        write_identification(ident, doc, args.out, source=str(args.log),
                             urdf_text=identified_urdf(ident))
        worst = float(np.max(ident.holdout_nrmse))
        print(f"robot: {len(ident.base.names)} base parameters ({int(np.sum(ident.excited))} "
              f"excited), condition number {ident.fit.condition:.4g}, held-out torque NRMSE "
              f"max {worst:.3g}; wrote {args.out}/identified.toml")
        return 0
    from ._axis import identify_axis

    dt = None
    if template is not None and hasattr(template, "controller") and \
            hasattr(template.controller, "dt"):
        dt = float(template.controller.dt)
    ident = identify_axis(sig, args.model, cutoff=args.cutoff, holdout=args.holdout, dt=dt,
                          prior=axis_prior(template))
    doc = axis_scenario(ident, _template_doc(template, args.scenario), str(args.log))
    _check_axis_doc(doc)
    write_identification(ident, doc, args.out, source=str(args.log))
    print(f"{args.model}: " + ", ".join(
        f"{k} {v['value']:.4g} +- {v['se']:.2g}" for k, v in ident.physical.items()
        if not k.startswith("pwm_") and v["se"] > 0)
        + f"; delay {ident.delay * 1e3:.3g} ms, noise sigma {ident.noise.sigma:.3g}, held-out "
          f"NRMSE {ident.holdout_nrmse:.3g}; wrote {args.out}/identified.toml")
    return 0


def _template_doc(template: Any, path: str | None) -> dict | None:
    """The template scenario's TOML document."""
    return None if template is None else template.source


def _check_axis_doc(doc: dict) -> None:
    """The identified scenario must read back (every field checked) before it is written."""
    from ..experiments._scenario import scenario_from_dict

    try:
        scenario_from_dict(doc)
    except ValueError as exc:
        raise LogError(f"identify: the identified scenario does not validate: {exc}") from None
    if not all(math.isfinite(float(v)) for v in doc.get("timing", {}).values()
               if isinstance(v, float)):
        raise LogError("identify: non-finite timing")
