"""Robot models from a URDF through Pinocchio: RNEA inverse dynamics, ABA forward dynamics,
CRBA inertia matrix, and the documented perturbations that make an approximate model.

The torques of a model are ``tau = RNEA(q, dq, ddq) + D dq`` with ``D`` the URDF joints'
viscous damping (``<dynamics damping>``; RNEA itself knows no friction), so the exact model
of a robot with joint friction and its closed form agree (docs/robots.md §4).

Perturbations (applied to the URDF before Pinocchio reads it, so every algorithm sees them):

``{"link": NAME, "mass_scale": s}``
    the link's mass times ``s`` (its inertia tensor scales with it: same shape, heavier);
``{"link": NAME, "inertia_scale": s}``
    the link's rotational inertia about its centre of mass times ``s``;
``{"link": NAME, "com_shift": [dx, dy, dz]}``
    the link's centre of mass moved by the vector [m] (link frame);
``{"link": NAME, "payload": {"mass": m, "com": [x, y, z], "inertia": [ixx, iyy, izz]}}``
    an extra rigid body fixed to the link (mass [kg], centre of mass [m] in the link frame,
    principal inertias [kg m^2] about it) -- the load the controller's model does not know;
``{"joint": NAME, "damping": d}``
    the joint's viscous damping [N m s] set to ``d`` (0: friction not modelled).
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._validate import ConfigError, finite_array, number

PERTURBATION_KEYS = ("mass_scale", "inertia_scale", "com_shift", "payload", "damping")


def _inertial(link: ET.Element) -> ET.Element:
    inertial = link.find("inertial")
    if inertial is None:
        inertial = ET.SubElement(link, "inertial")
    if inertial.find("origin") is None:
        ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    if inertial.find("mass") is None:
        ET.SubElement(inertial, "mass", value="0")
    if inertial.find("inertia") is None:
        ET.SubElement(inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy="0", iyz="0",
                      izz="0")
    return inertial


def _floats(text: str | None) -> list[float]:
    return [float(v) for v in (text or "0 0 0").split()]


def apply_perturbations(tree: ET.ElementTree, perturbations: Sequence[dict],
                        field: str = "model.perturbations", *,
                        in_place: bool = False) -> ET.ElementTree:
    """A copy of the URDF ``tree`` with the perturbations of the module docstring applied
    (``in_place``: ``tree`` itself, edited -- for a tree just parsed, which nobody else holds;
    a deep copy of the UR5's tree costs 1.6 ms, most of a sweep point's reading)."""
    if not in_place:
        tree = copy.deepcopy(tree)
    root = tree.getroot()
    links = {link.get("name"): link for link in root.findall("link")}
    joints = {joint.get("name"): joint for joint in root.findall("joint")}
    for i, pert in enumerate(perturbations):
        path = f"{field}[{i}]"
        if not isinstance(pert, dict):
            raise ConfigError(path, "a table", pert)
        unknown = set(pert) - {"link", "joint", *PERTURBATION_KEYS}
        if unknown:
            raise ConfigError(f"{path}.{sorted(unknown)[0]}", "one of link, joint, "
                              + ", ".join(PERTURBATION_KEYS), pert[sorted(unknown)[0]])
        if "joint" in pert:
            name = pert["joint"]
            if name not in joints:
                raise ConfigError(f"{path}.joint", f"a joint of the URDF ({', '.join(joints)})",
                                  name)
            d = number(f"{path}.damping", pert.get("damping"), ge=0.0)
            dyn = joints[name].find("dynamics")
            if dyn is None:
                dyn = ET.SubElement(joints[name], "dynamics")
            dyn.set("damping", repr(d))
            continue
        name = pert.get("link")
        if name not in links:
            raise ConfigError(f"{path}.link", f"a link of the URDF ({', '.join(links)})", name)
        inertial = _inertial(links[name])
        mass_el = inertial.find("mass")
        inertia_el = inertial.find("inertia")
        origin = inertial.find("origin")
        if "mass_scale" in pert:
            s = number(f"{path}.mass_scale", pert["mass_scale"], gt=0.0)
            mass_el.set("value", repr(float(mass_el.get("value")) * s))
            for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                inertia_el.set(k, repr(float(inertia_el.get(k, "0")) * s))
        if "inertia_scale" in pert:
            s = number(f"{path}.inertia_scale", pert["inertia_scale"], gt=0.0)
            for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                inertia_el.set(k, repr(float(inertia_el.get(k, "0")) * s))
        if "com_shift" in pert:
            d = finite_array(f"{path}.com_shift", pert["com_shift"], shape=(3,))
            xyz = np.array(_floats(origin.get("xyz"))) + d
            origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
        if "payload" in pert:
            pl = pert["payload"]
            if not isinstance(pl, dict):
                raise ConfigError(f"{path}.payload", "a table with mass, com, inertia", pl)
            m = number(f"{path}.payload.mass", pl.get("mass"), gt=0.0)
            com = finite_array(f"{path}.payload.com", pl.get("com", [0.0, 0.0, 0.0]),
                               shape=(3,))
            inr = finite_array(f"{path}.payload.inertia", pl.get("inertia", [0.0, 0.0, 0.0]),
                               shape=(3,))
            lo, hi = float(np.min(inr)), float(np.max(inr))
            if lo < 0.0 or hi > float(np.sum(inr)) - hi + 1e-12 * max(1.0, hi):
                raise ConfigError(f"{path}.payload.inertia", "a physically consistent inertia "
                                  "(principal moments >= 0, each <= the sum of the other two) "
                                  "[kg m^2]", pl.get("inertia"))
            pname = f"{name}_payload_{i}"
            link = ET.SubElement(root, "link", name=pname)
            inn = ET.SubElement(link, "inertial")
            ET.SubElement(inn, "origin", xyz=" ".join(repr(float(v)) for v in com),
                          rpy="0 0 0")
            ET.SubElement(inn, "mass", value=repr(m))
            ET.SubElement(inn, "inertia", ixx=repr(float(inr[0])), ixy="0", ixz="0",
                          iyy=repr(float(inr[1])), iyz="0", izz=repr(float(inr[2])))
            joint = ET.SubElement(root, "joint", name=f"{pname}_fixed", type="fixed")
            ET.SubElement(joint, "parent", link=name)
            ET.SubElement(joint, "child", link=pname)
            ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    return tree


class PinocchioModel:
    """A robot model from a URDF (Pinocchio), optionally perturbed.

    Parameters
    ----------
    urdf : str or Path
        The URDF file.
    perturbations : list of dict, optional
        See the module docstring; applied in order.
    gravity : sequence of 3 floats, optional
        Gravity [m/s^2] in the world frame (Pinocchio's default ``[0, 0, -9.81]``).
    lock : list of str or mapping
        Joints to lock (at 0 or the given position; ``pinocchio.buildReducedModel`` through
        ``rfpt.plants._urdf.load_urdf``, as the MuJoCo plant of the same URDF does).
    field : str
        Dotted name of this model in error messages (``model``, ``plant``).

    Notes
    -----
    Continuous joints are angles here (Pinocchio's ``cos, sin`` pair is formed inside).
    """

    def __init__(self, urdf: str | Path, perturbations: Sequence[dict] = (),
                 gravity: Sequence[float] | None = None,
                 lock: Sequence[str] | dict[str, float] = (), field: str = "model") -> None:
        import pinocchio as pin

        from ..plants._urdf import _read_urdf, load_urdf

        tree = apply_perturbations(ET.ElementTree(_read_urdf(Path(urdf), None, field)),
                                   perturbations, f"{field}.perturbations",
                                   in_place=True)  # just parsed
        robot = load_urdf(urdf, lock=lock, meshes="drop", field=field, root=tree.getroot())
        self.model = robot.pinocchio_model()
        if gravity is not None:
            self.model.gravity.linear = finite_array(f"{field}.gravity", gravity, shape=(3,))
        # continuous joints: angle -> (cos, sin) at these configuration indices
        self._continuous = [(int(self.model.idx_vs[j]), int(self.model.idx_qs[j]))
                            for j in range(1, self.model.njoints) if self.model.nqs[j] == 2]
        self._q_of_v = np.array([int(self.model.idx_vs[j]) for j in range(1, self.model.njoints)
                                 for _ in range(int(self.model.nqs[j]))])
        self.data = self.model.createData()
        self.n_joints = int(self.model.nv)
        self.damping = np.array(self.model.damping, dtype=float)
        self.joint_names = [str(n) for n in self.model.names[1:]]
        self.urdf_text = robot.text  # the perturbed URDF Pinocchio read (meshes dropped)
        self._pin = pin

    def _q(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration of the joint angles/positions ``q``."""
        if not self._continuous:
            return q
        out = np.array(q, dtype=float)[self._q_of_v]
        for iv, iq in self._continuous:
            out[iq], out[iq + 1] = np.cos(q[iv]), np.sin(q[iv])
        return out

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Torques [N m]: ``RNEA(q, dq, ddq) + D dq`` (module docstring)."""
        return self._pin.rnea(self.model, self.data, self._q(q), dq, ddq) + self.damping * dq

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Accelerations [rad/s^2]: ``ABA(q, dq, tau - D dq)``."""
        return self._pin.aba(self.model, self.data, self._q(q), dq, tau - self.damping * dq)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix ``H(q)`` (CRBA, symmetrized)."""
        m = self._pin.crba(self.model, self.data, self._q(q))
        return np.triu(m) + np.triu(m, 1).T
