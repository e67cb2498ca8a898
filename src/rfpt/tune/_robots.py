"""``rfpt tune`` on robots (a scenario whose plant has ``n > 1`` joints): the mismatch draws of
``--robust`` and the convergence constraint of the n-joint deformation.

Mismatch draws (each seeded, the controller's model unchanged):

- the closed-form arm (``plant.kind = "arm2"``): every nonzero physical parameter
  (``m1, l1, lc1, i1, me, lce, ie, delta_e, fv``) times ``U(1 - spread, 1 + spread)``, the
  plant rebuilt from them (a physical arm: its inertia matrix stays positive definite, which
  independent factors on the lumped ``a1..a4`` would not guarantee);
- a MuJoCo plant: each body's mass and rotational inertia times one factor
  ``U(1 - spread, 1 + spread)`` (the body's density), each joint's damping times its own;
- a Pinocchio plant: a ``mass_scale`` perturbation per link drawn the same way (appended to the
  scenario's ``plant.perturbations``);
- any other plant: every nonzero plant parameter, as for one axis.

Constraint (docs/robots.md §2, ``rfpt.analysis._robot_convergence``): the deformation
contracts locally iff ``rho(I + B_c c J) < 1`` with ``c = K_c A_c`` and ``J = H(q)^-1 H~(q)``;
the constraint value is ``max rho - 1`` over the eigenvalues of ``J`` along a 1 s run of the
scenario's controller on each training plant (every ``STRIDE``-th cycle), feasible when
``<= 0``.  ``B_c = -1`` when every eigenvalue has a positive real part (``+1`` when every one
has a negative one).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..sim import Plant, simulate

STRIDE = 10
"""Cycles between the configurations at which ``J`` is evaluated."""


def is_robot(scenario: Any) -> bool:
    """A scenario whose plant has more than one joint."""
    return int(getattr(scenario, "n_joints", 1)) > 1


def draw_robot_plants(scenario: Any, n: int, seed: int, spread: float
                      ) -> list[tuple[Plant, Any]]:
    """``n`` drawn plants of a robot scenario with their rigid-body dynamics (module
    docstring); ``(plant, dynamics)`` pairs (``dynamics`` has ``mass_matrix(q)``, or ``None``
    for a plant without one)."""
    from ..experiments import scenario_from_dict

    rng = np.random.default_rng(seed)
    plant = scenario.plant
    kind = scenario.source.get("plant", {}).get("kind")
    out: list[tuple[Plant, Any]] = []
    for _ in range(n):
        if kind == "arm2":
            from ..plants._arm2 import Arm2Model

            arm = plant.info["arm"]
            values = {k: v * (rng.uniform(1.0 - spread, 1.0 + spread) if v != 0 else 1.0)
                      for k, v in arm.__dict__.items()}
            new = type(arm)(**values)
            out.append((dataclasses.replace(plant, params=new.pack(), x0=plant.x0.copy(),
                                            info={**plant.info, "arm": new}), Arm2Model(new)))
        elif kind == "mujoco":
            sc = scenario_from_dict(scenario.source, scenario.base_dir)
            mj = sc.dynamics[0]
            m = mj.model
            f = rng.uniform(1.0 - spread, 1.0 + spread, m.nbody)
            f[0] = 1.0  # the world body
            m.body_mass[:] *= f
            m.body_inertia[:] *= f[:, None]
            m.dof_damping[:] *= rng.uniform(1.0 - spread, 1.0 + spread, m.nv)
            out.append((dataclasses.replace(sc.plant, info={**sc.plant.info,
                                                             "body_factors": f.tolist()}), mj))
        elif kind == "pinocchio":
            links = _pinocchio_links(scenario.dynamics[0])
            perts = list(scenario.source["plant"].get("perturbations", []))
            perts += [{"link": name, "mass_scale": float(rng.uniform(1.0 - spread,
                                                                     1.0 + spread))}
                      for name in links]
            doc = {**scenario.source, "plant": {**scenario.source["plant"],
                                                "perturbations": perts}}
            sc = scenario_from_dict(doc, scenario.base_dir)
            out.append((sc.plant, sc.dynamics[0]))
        else:
            from ._draws import draw_mismatch

            out.append((draw_mismatch(plant, 1, int(rng.integers(2**31)), spread)[0], None))
    return out


def _pinocchio_links(model: Any) -> list[str]:
    """The links moved by the joints of a Pinocchio model (its body frames), without the
    payload links its perturbations added (``NAME_payload_I``, not links of the URDF)."""
    import re

    return list(dict.fromkeys(str(f.name) for f in model.model.frames
                              if int(f.parentJoint) > 0 and str(f.type).endswith("BODY")
                              and not re.fullmatch(r".+_payload_\d+", str(f.name))))


def jacobian_eigenvalues(scenario: Any, plants: Sequence[tuple[Plant, Any]],
                         duration: float = 1.0) -> np.ndarray:
    """Eigenvalues of ``J = H(q)^-1 H~(q)`` along a short run of the scenario's controller on
    each plant (every ``STRIDE``-th cycle), all in one array.

    Raises
    ------
    ValueError
        When the scenario has no robot model or a plant has no inertia matrix.
    """
    from ..analysis._robot_convergence import response_jacobian

    model = scenario.dynamics[1]
    if model is None:
        raise ValueError("the controller's model has no inertia matrix (a robot "
                         "[controller.model] arm2 or pinocchio gives one)")
    out = []
    for plant, dyn in plants:
        if dyn is None:
            raise ValueError("the plant has no inertia matrix")
        res = simulate(plant, scenario.controller, scenario.trajectory,
                       min(duration, scenario.duration), sensor=scenario.sensor,
                       actuator=scenario.actuator, seed=0, substeps=scenario.substeps,
                       log_every=1, error_bound=scenario.error_bound)
        q = np.asarray(res.q)[::STRIDE]
        q = q[np.all(np.isfinite(q), axis=1)]
        h = np.array([dyn.mass_matrix(qk) for qk in q])
        hm = np.array([model.mass_matrix(qk) for qk in q])
        out.append(np.linalg.eigvals(response_jacobian(h, hm)).ravel())
    return np.concatenate(out) if out else np.zeros(0, dtype=complex)


def b_c_of(eigenvalues: np.ndarray) -> float:
    """``B_c`` that can contract with these eigenvalues of ``J`` (module docstring).

    Raises
    ------
    ValueError
        When the real parts change sign (no ``B_c`` contracts for every one).
    """
    re = np.real(eigenvalues)
    if re.size == 0:
        raise ValueError("no configuration along the run")
    if np.all(re > 0):
        return -1.0
    if np.all(re < 0):
        return 1.0
    return float("nan")


def rho_margin(eigenvalues: np.ndarray, kc_ac: float, b_c: float) -> float:
    """``max rho(I + B_c c J) - 1`` over the eigenvalues (the constraint, feasible ``<= 0``)."""
    return float(np.max(np.abs(1.0 + b_c * kc_ac * eigenvalues))) - 1.0
