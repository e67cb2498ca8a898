"""The rigid-body table as data: ``RigidBodyTable`` (the packed array of
``rfpt.plants._rigid_body_layout`` with its named fields) and its perturbations.

Perturbations (``RigidBodyTable.perturbed``) act on the table, in order, each a dict:

``{"link": NAME, "mass_scale": s}``
    the body's mass times ``s > 0`` (its rotational inertia with it: same shape, heavier);
``{"link": NAME, "inertia_scale": s}``
    the body's rotational inertia about its centre of mass times ``s > 0``;
``{"link": NAME, "inertia": I}``
    the body's rotational inertia about its centre of mass set to ``I`` [kg m^2] (3 principal
    values, the 6 values ``ixx ixy ixz iyy iyz izz`` or a 3 x 3 matrix, link frame);
``{"link": NAME, "com_shift": [dx, dy, dz]}``
    the body's centre of mass moved by the vector [m] (joint frame), its inertia about the
    centre of mass kept;
``{"link": NAME, "payload": {"mass": m, "com": [x, y, z], "inertia": I}}``
    a rigid body fixed to the link (any link moving with a joint, also one fixed to a body:
    ``tool0``), centre of mass [m] in that link's frame, inertia as for ``inertia``;
``{"joint": NAME, "damping": d, "coulomb": f, "coulomb_velocity": v, "armature": a}``
    any of the joint's friction values / armature set (>= 0).

``link`` names for the first four are the bodies the joints carry (``link_names``; links fixed
to a body are merged into it, as Pinocchio does).  A perturbed body must stay physically
consistent: mass > 0, rotational inertia symmetric with eigenvalues > 0 each at most the sum of
the other two; otherwise a one-line error names the perturbation and the link.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validate import ConfigError, finite_array, mapping, number, sequence, string
from ._rigid_body_layout import (
    H_G,
    H_N,
    HW,
    JOINT_TYPES,
    JW,
    MAX_TABLE_JOINTS,
    TABLE_JOINT,
    table_size,
)

__all__ = ["RigidBodyTable"]


def _sym6(m: np.ndarray) -> np.ndarray:
    return np.array([m[0, 0], m[0, 1], m[0, 2], m[1, 1], m[1, 2], m[2, 2]], dtype=float)


def _mat3(v: np.ndarray) -> np.ndarray:
    xx, xy, xz, yy, yz, zz = v
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], dtype=float)


_JOINT_SLICES = tuple((name, TABLE_JOINT.slice(name)) for name in TABLE_JOINT.fields)


def _joints_wrong(arrays: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Per check, which joints fail it, all joints at once: an axis not a unit vector, a
    rotation not a rotation matrix, a negative mass, an inertia not symmetric positive
    semi-definite (``from_arrays`` names the first failure in joint order)."""
    axes, rot, inr = arrays["axis"], arrays["rotation"], arrays["inertia"]
    orth = np.max(np.abs(rot @ np.swapaxes(rot, 1, 2) - np.eye(3)), axis=(1, 2))
    asym = np.max(np.abs(inr - np.swapaxes(inr, 1, 2)), axis=(1, 2))
    scale = np.maximum(1.0, np.max(np.abs(inr), axis=(1, 2)))
    low = np.linalg.eigvalsh(0.5 * (inr + np.swapaxes(inr, 1, 2)))[:, 0]
    return {"axis": np.abs(np.linalg.norm(axes, axis=1) - 1.0) > 1e-12,
            "rotation": (orth > 1e-12) | (np.linalg.det(rot) < 0.0),
            "mass": arrays["mass"] < 0.0,
            "inertia": (asym > 1e-12 * scale) | (low < -1e-12)}


def _inertia_value(path: str, value: Any) -> np.ndarray:
    """A rotational inertia [kg m^2] given as 3 principal values, 6 values or a 3 x 3 matrix."""
    arr = np.asarray(value, dtype=float) if isinstance(value, list | tuple | np.ndarray) \
        else None
    if arr is None or arr.shape not in ((3,), (6,), (3, 3)) or not np.all(np.isfinite(arr)):
        raise ConfigError(path, "3 principal values, the 6 values ixx ixy ixz iyy iyz izz or a "
                          "3 x 3 matrix of finite numbers [kg m^2]", value)
    if arr.shape == (3,):
        return np.diag(arr)
    if arr.shape == (6,):
        return _mat3(arr)
    if not np.allclose(arr, arr.T, rtol=0.0, atol=1e-12 * max(1.0, np.max(np.abs(arr)))):
        raise ConfigError(path, "a symmetric 3 x 3 matrix [kg m^2]", value)
    return 0.5 * (arr + arr.T)


def _consistent(path: str, what: str, mass: float, inertia: np.ndarray) -> None:
    """A rigid body's mass > 0 and rotational inertia positive definite with each principal
    moment at most the sum of the other two (physically realizable)."""
    eig = np.linalg.eigvalsh(inertia)
    tol = 1e-12 * max(1.0, float(np.max(np.abs(eig))))
    if not mass > 0.0:
        raise ConfigError(path, f"a change leaving {what} a mass > 0 [kg]", mass)
    if not (eig[0] > 0.0 and eig[2] <= eig[0] + eig[1] + tol):
        raise ConfigError(path, f"a change leaving the inertia of {what} positive definite "
                          "(principal moments > 0, each <= the sum of the other two) [kg m^2]",
                          [float(f"{e:.6g}") for e in eig])


def _combine(m1: float, c1: np.ndarray, i1: np.ndarray, m2: float, c2: np.ndarray,
             i2: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Two rigid bodies in one frame as one (parallel-axis theorem)."""
    m = m1 + m2
    c = (m1 * c1 + m2 * c2) / m
    out = np.zeros((3, 3))
    for mk, ck, ik in ((m1, c1, i1), (m2, c2, i2)):
        d = ck - c
        out += ik + mk * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return m, c, out


@dataclass(frozen=True)
class RigidBodyTable:
    """A robot's rigid-body model as one flat array (``rfpt.plants._rigid_body_layout``).

    Build one with ``table_from_pinocchio`` (any URDF through Pinocchio) or
    ``from_arrays``; change it with ``perturbed``.

    Attributes
    ----------
    data : ndarray
        The packed table (``TABLE_HEAD`` then ``n_joints`` times ``TABLE_JOINT``), read-only.
    joint_names : tuple of str
        One name per joint.
    link_names : tuple of str
        The body each joint carries (links fixed to it are merged into it).
    frames : dict
        Every link moving with a joint: ``name -> (joint index, rotation 3 x 3, translation
        3)``, its frame in the joint's frame (where a payload can be fixed).
    """

    data: np.ndarray
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    frames: Mapping[str, tuple[int, np.ndarray, np.ndarray]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.data.setflags(write=False)

    # -- reading the packed fields --
    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self.data[H_N])

    def _joint_field(self, name: str) -> np.ndarray:
        n = self.n_joints
        block = self.data[HW:HW + n * JW].reshape(n, JW)
        return block[:, TABLE_JOINT.slice(name)].copy()

    @property
    def gravity(self) -> np.ndarray:
        """Gravity [m/s^2] in the world frame."""
        return self.data[H_G:H_G + 3].copy()

    @property
    def types(self) -> np.ndarray:
        """Joint type codes (``JOINT_REVOLUTE``, ...)."""
        return self._joint_field("type")[:, 0].astype(int)

    @property
    def parents(self) -> np.ndarray:
        """Parent joint of each joint (-1: the world)."""
        return self._joint_field("parent")[:, 0].astype(int)

    @property
    def axes(self) -> np.ndarray:
        """Joint axes (n, 3), joint frame."""
        return self._joint_field("axis")

    @property
    def rotations(self) -> np.ndarray:
        """Joint placement rotations (n, 3, 3) in the parent joint's frame."""
        return self._joint_field("rotation").reshape(-1, 3, 3)

    @property
    def translations(self) -> np.ndarray:
        """Joint placement translations (n, 3) [m] in the parent joint's frame."""
        return self._joint_field("translation")

    @property
    def masses(self) -> np.ndarray:
        """Mass of each joint's body [kg]."""
        return self._joint_field("mass")[:, 0]

    @property
    def coms(self) -> np.ndarray:
        """Centre of mass of each body (n, 3) [m], joint frame."""
        return self._joint_field("com")

    @property
    def inertias(self) -> np.ndarray:
        """Rotational inertia of each body about its centre of mass (n, 3, 3) [kg m^2]."""
        return np.array([_mat3(v) for v in self._joint_field("inertia")]).reshape(-1, 3, 3)

    @property
    def armature(self) -> np.ndarray:
        """Armature (rotor inertia) of each joint."""
        return self._joint_field("armature")[:, 0]

    @property
    def damping(self) -> np.ndarray:
        """Viscous friction of each joint [N m s/rad or N s/m]."""
        return self._joint_field("damping")[:, 0]

    @property
    def coulomb(self) -> np.ndarray:
        """Coulomb friction of each joint [N m or N]."""
        return self._joint_field("coulomb")[:, 0]

    @property
    def coulomb_velocity(self) -> np.ndarray:
        """Smoothing velocity of each joint's Coulomb friction [rad/s or m/s] (0: sign)."""
        return self._joint_field("coulomb_velocity")[:, 0]

    # -- building --
    @classmethod
    def from_arrays(cls, *, types: Sequence[int], parents: Sequence[int], axes: Any,
                    rotations: Any, translations: Any, masses: Any, coms: Any, inertias: Any,
                    armature: Any = 0.0, damping: Any = 0.0, coulomb: Any = 0.0,
                    coulomb_velocity: Any = 0.0, gravity: Sequence[float] = (0.0, 0.0, -9.81),
                    joint_names: Sequence[str] | None = None,
                    link_names: Sequence[str] | None = None,
                    frames: Mapping[str, tuple[int, np.ndarray, np.ndarray]] | None = None,
                    field: str = "table") -> RigidBodyTable:
        """A checked table from per-joint arrays (names as the attributes; ``inertias`` (n, 3,
        3) about each centre of mass; friction values scalar or per joint).

        Raises
        ------
        ConfigError
            A field out of range (``table.parent[2]``, ``table.axis[0]``, ...): one line.
        """
        n = len(types)
        if not 1 <= n <= MAX_TABLE_JOINTS:
            raise ConfigError(f"{field}.n_joints", f"in 1..{MAX_TABLE_JOINTS}", n)
        data = np.zeros(table_size(n))
        data[H_N] = n
        data[H_G:H_G + 3] = finite_array(f"{field}.gravity", gravity, shape=(3,))
        arrays = {
            "axis": finite_array(f"{field}.axis", axes, shape=(n, 3)),
            "rotation": finite_array(f"{field}.rotation", rotations, shape=(n, 3, 3)),
            "translation": finite_array(f"{field}.translation", translations, shape=(n, 3)),
            "mass": finite_array(f"{field}.mass", masses, shape=(n,)),
            "com": finite_array(f"{field}.com", coms, shape=(n, 3)),
            "inertia": finite_array(f"{field}.inertia", inertias, shape=(n, 3, 3)),
        }
        for name, value in (("armature", armature), ("damping", damping), ("coulomb", coulomb),
                            ("coulomb_velocity", coulomb_velocity)):
            arr = np.broadcast_to(finite_array(f"{field}.{name}", value), (n,)) \
                if np.ndim(value) == 0 else finite_array(f"{field}.{name}", value, shape=(n,))
            negative = np.flatnonzero(~(arr >= 0.0))
            if negative.size:  # the first one below 0: its message
                number(f"{field}.{name}[{negative[0]}]", float(arr[negative[0]]), ge=0.0)
            arrays[name] = np.asarray(arr, dtype=float)
        wrong = _joints_wrong(arrays)  # each check on all joints at once, named in joint order
        for i in range(n):
            b = HW + i * JW
            t = types[i]
            if t not in JOINT_TYPES.values():
                raise ConfigError(f"{field}.type[{i}]", "one of " + ", ".join(
                    f"{v} ({k})" for k, v in JOINT_TYPES.items()), t)
            p = parents[i]
            if not (isinstance(p, int | np.integer) and -1 <= p < i):
                raise ConfigError(f"{field}.parent[{i}]", f"a joint before it (-1..{i - 1})", p)
            a = arrays["axis"][i]
            rot = arrays["rotation"][i]
            m = float(arrays["mass"][i])
            inr = arrays["inertia"][i]
            if wrong["axis"][i]:
                raise ConfigError(f"{field}.axis[{i}]", "a unit vector", a.tolist())
            if wrong["rotation"][i]:
                raise ConfigError(f"{field}.rotation[{i}]", "a rotation matrix", rot.tolist())
            if wrong["mass"][i]:
                raise ConfigError(f"{field}.mass[{i}]", "a finite number >= 0 [kg]", m)
            if wrong["inertia"][i]:
                raise ConfigError(f"{field}.inertia[{i}]", "a symmetric positive semi-definite "
                                  "3 x 3 matrix [kg m^2]", inr.tolist())
            fields = {"type": t, "parent": p, "axis": a, "rotation": rot.reshape(9),
                      "mass": m, "inertia": _sym6(0.5 * (inr + inr.T))}
            row = data[b:b + JW]
            for name, where in _JOINT_SLICES:
                row[where] = fields[name] if name in fields else arrays[name][i]
        jn = tuple(joint_names) if joint_names is not None else tuple(
            f"joint{i + 1}" for i in range(n))
        ln = tuple(link_names) if link_names is not None else tuple(f"link{i + 1}"
                                                                   for i in range(n))
        if len(jn) != n or len(ln) != n:
            raise ConfigError(f"{field}.joint_names", f"{n} joint and link names",
                              (len(jn), len(ln)))
        fr = dict(frames) if frames is not None else {}
        for i, name in enumerate(ln):
            fr.setdefault(name, (i, np.eye(3), np.zeros(3)))
        return cls(data, jn, ln, fr)

    def _arrays(self) -> dict[str, Any]:
        return {"types": list(self.types), "parents": [int(p) for p in self.parents],
                "axes": self.axes, "rotations": self.rotations,
                "translations": self.translations, "masses": self.masses, "coms": self.coms,
                "inertias": self.inertias, "armature": self.armature, "damping": self.damping,
                "coulomb": self.coulomb, "coulomb_velocity": self.coulomb_velocity,
                "gravity": self.gravity, "joint_names": self.joint_names,
                "link_names": self.link_names, "frames": self.frames}

    def replace(self, field: str = "table", **values: Any) -> RigidBodyTable:
        """A checked copy with the named arrays of ``from_arrays`` replaced."""
        arrays = self._arrays()
        unknown = set(values) - set(arrays)
        if unknown:
            raise ConfigError(f"{field}.{sorted(unknown)[0]}", "a field of the table ("
                              + ", ".join(arrays) + ")", values[sorted(unknown)[0]])
        arrays.update(values)
        return RigidBodyTable.from_arrays(**arrays, field=field)

    def without_friction(self) -> RigidBodyTable:
        """The same robot with viscous and Coulomb friction 0 (what ``pinocchio.rnea`` sees)."""
        return self.replace(damping=0.0, coulomb=0.0)

    def perturbed(self, perturbations: Sequence[Mapping[str, Any]],
                  field: str = "model.perturbations") -> RigidBodyTable:
        """A copy with the perturbations of the module docstring applied, in order.

        Raises
        ------
        ConfigError
            An unknown key, link or joint, a scale <= 0, a body left without a positive mass
            or with an inertia that is not positive definite: one line naming the entry
            (``model.perturbations[1].payload.inertia``).
        """
        a = self._arrays()
        masses = a["masses"].copy()
        coms = a["coms"].copy()
        inertias = a["inertias"].copy()
        joint_values = {k: a[k].copy() for k in ("damping", "coulomb", "coulomb_velocity",
                                                 "armature")}
        sequence(field, perturbations, what="a list of tables")
        body_keys = ("mass_scale", "inertia_scale", "inertia", "com_shift", "payload")
        for i, pert in enumerate(perturbations):
            path = f"{field}[{i}]"
            mapping(path, pert)
            if "joint" in pert:
                unknown = set(pert) - {"joint", *joint_values}
                if unknown:
                    key = sorted(unknown)[0]
                    raise ConfigError(f"{path}.{key}", "one of joint, " + ", ".join(
                        joint_values), pert[key])
                name = pert["joint"]
                if name not in self.joint_names:
                    raise ConfigError(f"{path}.joint", "a joint of the table (" + ", ".join(
                        self.joint_names) + ")", name)
                j = self.joint_names.index(name)
                for key in joint_values:
                    if key in pert:
                        joint_values[key][j] = number(f"{path}.{key}", pert[key], ge=0.0)
                continue
            unknown = set(pert) - {"link", *body_keys}
            if unknown:
                key = sorted(unknown)[0]
                raise ConfigError(f"{path}.{key}", "one of link, joint, " + ", ".join(
                    body_keys), pert[key])
            name = pert.get("link")
            string(f"{path}.link", name, nonempty=True)
            if "payload" in pert:
                if name not in self.frames:
                    raise ConfigError(f"{path}.link", "a link moving with a joint (" + ", ".join(
                        self.frames) + ")", name)
                j, rot, pos = self.frames[name]
                pl = mapping(f"{path}.payload", pert["payload"],
                             what="a table with mass, com, inertia")
                bad = set(pl) - {"mass", "com", "inertia"}
                if bad:
                    key = sorted(bad)[0]
                    raise ConfigError(f"{path}.payload.{key}", "one of mass, com, inertia",
                                      pl[key])
                m2 = number(f"{path}.payload.mass", pl.get("mass"), gt=0.0, unit="kg")
                c2 = finite_array(f"{path}.payload.com", pl.get("com", [0.0, 0.0, 0.0]),
                                  shape=(3,))
                i2 = _inertia_value(f"{path}.payload.inertia", pl.get("inertia", [0.0] * 3))
                eig = np.linalg.eigvalsh(i2)
                if eig[0] < 0.0 or eig[2] > eig[0] + eig[1] + 1e-12 * max(1.0, eig[2]):
                    raise ConfigError(f"{path}.payload.inertia", "a physically consistent "
                                      "inertia (principal moments >= 0, each <= the sum of "
                                      "the other two) [kg m^2]", pl.get("inertia"))
                c2j = rot @ c2 + pos
                i2j = rot @ i2 @ rot.T
                if masses[j] > 0.0:
                    masses[j], coms[j], inertias[j] = _combine(masses[j], coms[j], inertias[j],
                                                               m2, c2j, i2j)
                else:
                    masses[j], coms[j], inertias[j] = m2, c2j, i2j
                extra = set(pert) - {"link", "payload"}
                if extra:
                    key = sorted(extra)[0]
                    raise ConfigError(f"{path}.{key}", "left out beside payload (one change "
                                      "per entry)", pert[key])
                continue
            if name not in self.link_names:
                raise ConfigError(f"{path}.link", "a body the joints carry (" + ", ".join(
                    self.link_names) + "; links fixed to a body are merged into it)", name)
            j = self.link_names.index(name)
            what = f"link {name!r}"
            if "mass_scale" in pert:
                s = number(f"{path}.mass_scale", pert["mass_scale"], gt=0.0)
                masses[j] *= s
                inertias[j] = inertias[j] * s
                _consistent(f"{path}.mass_scale", what, masses[j], inertias[j])
            if "inertia_scale" in pert:
                s = number(f"{path}.inertia_scale", pert["inertia_scale"], gt=0.0)
                inertias[j] = inertias[j] * s
                _consistent(f"{path}.inertia_scale", what, masses[j], inertias[j])
            if "inertia" in pert:
                inertias[j] = _inertia_value(f"{path}.inertia", pert["inertia"])
                _consistent(f"{path}.inertia", what, masses[j], inertias[j])
            if "com_shift" in pert:
                coms[j] = coms[j] + finite_array(f"{path}.com_shift", pert["com_shift"],
                                                 shape=(3,))
        a.update(masses=masses, coms=coms, inertias=inertias, **joint_values)
        return RigidBodyTable.from_arrays(**a, field="table")
