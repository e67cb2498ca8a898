"""A rigid-body table from a Pinocchio model, and Pinocchio's configuration vector for the
table's coordinates (Pinocchio is imported lazily: it is the ``robots`` extra)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import ConfigError
from ._rigid_body_layout import JOINT_CONTINUOUS, JOINT_PRISMATIC, JOINT_REVOLUTE
from ._rigid_body_table import RigidBodyTable

__all__ = ["pinocchio_configuration", "table_from_pinocchio", "table_of_model"]


def _axis_of(joint: Any) -> tuple[int, np.ndarray] | None:
    """(type code, axis) of a Pinocchio joint model, or None for a joint the table lacks."""
    name = joint.shortname()
    unit = {"X": np.array([1.0, 0.0, 0.0]), "Y": np.array([0.0, 1.0, 0.0]),
            "Z": np.array([0.0, 0.0, 1.0])}
    for prefix, code in (("JointModelRUB", JOINT_CONTINUOUS), ("JointModelR", JOINT_REVOLUTE),
                         ("JointModelP", JOINT_PRISMATIC)):
        if name.startswith(prefix) and name[len(prefix):] in unit:
            return code, unit[name[len(prefix):]]
    unaligned = {"JointModelRevoluteUnaligned": JOINT_REVOLUTE,
                 "JointModelRevoluteUnboundedUnaligned": JOINT_CONTINUOUS,
                 "JointModelPrismaticUnaligned": JOINT_PRISMATIC}
    if name in unaligned:
        ext = joint.extract()
        axis = np.array(ext.axis if hasattr(ext, "axis") else ext.getMotionAxis(), dtype=float)
        return unaligned[name], axis / np.linalg.norm(axis)
    return None


def table_from_pinocchio(model: Any, *, coulomb_velocity: float = 0.0, field: str = "model",
                         source: str = "") -> RigidBodyTable:
    """The table of a Pinocchio model (after ``pinocchio.buildReducedModel`` if joints are
    locked).

    Parameters
    ----------
    model : pinocchio.Model
        A fixed-base robot of revolute, continuous (``JointModelRUB*``) and prismatic joints,
        axis-aligned or not.
    coulomb_velocity : float
        Smoothing velocity of the Coulomb friction of every joint (0: a sign function).
    field : str
        Dotted name in error messages.
    source : str
        The URDF, for error messages.

    Returns
    -------
    RigidBodyTable
        Joint placements, inertias, ``model.armature``, ``model.damping`` (viscous) and
        ``model.friction`` (Coulomb), gravity ``model.gravity.linear``.

    Raises
    ------
    ConfigError
        A joint of another type (free flyer, spherical, planar, mimic, ...): one line naming it.
    """
    return RigidBodyTable.from_arrays(**_table_arrays(model, coulomb_velocity, field, source))


def _table_arrays(model: Any, coulomb_velocity: float, field: str, source: str) -> dict:
    """``RigidBodyTable.from_arrays``'s arguments for a Pinocchio model
    (``table_from_pinocchio``; ``table_of_model`` sets the Coulomb friction to 0)."""
    types, parents, axes, rots, poss, ms, cs, ins = [], [], [], [], [], [], [], []
    for i in range(1, model.njoints):
        got = _axis_of(model.joints[i])
        if got is None or model.nvs[i] != 1:
            raise ConfigError(f"{field}.urdf", "a robot of revolute, continuous and prismatic "
                              f"joints (joint {model.names[i]!r} is a "
                              f"{model.joints[i].shortname()})", source or model.name)
        types.append(got[0])
        axes.append(got[1])
        parents.append(int(model.parents[i]) - 1)
        placement = model.jointPlacements[i]
        rots.append(np.array(placement.rotation))
        poss.append(np.array(placement.translation))
        inertia = model.inertias[i]
        ms.append(float(inertia.mass))
        cs.append(np.array(inertia.lever))
        ins.append(np.array(inertia.inertia))
    idx_v = [int(model.idx_vs[i]) for i in range(1, model.njoints)]
    link_names: list[str] = []
    frames: dict[str, tuple[int, np.ndarray, np.ndarray]] = {}
    body = _pin_body_type(model)
    for fr in model.frames:
        if fr.type == body and fr.parentJoint > 0:
            frames.setdefault(str(fr.name), (int(fr.parentJoint) - 1,
                                             np.array(fr.placement.rotation),
                                             np.array(fr.placement.translation)))
    for i in range(1, model.njoints):
        first = next((name for name, (j, _, _) in frames.items() if j == i - 1), None)
        link_names.append(first if first is not None else f"{model.names[i]}_body")
    return dict(
        types=types, parents=parents, axes=np.array(axes), rotations=np.array(rots),
        translations=np.array(poss), masses=np.array(ms), coms=np.array(cs),
        inertias=np.array(ins), armature=np.array(model.armature)[idx_v],
        damping=np.array(model.damping)[idx_v], coulomb=np.array(model.friction)[idx_v],
        coulomb_velocity=coulomb_velocity, gravity=np.array(model.gravity.linear),
        joint_names=[str(model.names[i]) for i in range(1, model.njoints)],
        link_names=link_names, frames=frames, field=field)


def _pin_body_type(model: Any) -> Any:
    """Pinocchio's ``FrameType.BODY`` (imported lazily: Pinocchio is the ``robots`` extra)."""
    import pinocchio as pin

    return pin.FrameType.BODY


def pinocchio_configuration(table: RigidBodyTable, q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration vector for the table's coordinates ``q`` ((n,) or (k, n)):
    ``cos q, sin q`` for a continuous joint, ``q`` otherwise (joints in table order, as
    Pinocchio orders them)."""
    q = np.asarray(q, dtype=float)
    cols = []
    for i, t in enumerate(table.types):
        if t == JOINT_CONTINUOUS:
            cols += [np.cos(q[..., i]), np.sin(q[..., i])]
        else:
            cols.append(q[..., i])
    return np.stack(cols, axis=-1)


def _is_pinocchio_model(obj: Any) -> bool:
    """Whether ``obj`` is a ``pinocchio.Model``."""
    return type(obj).__name__ == "Model" and hasattr(obj, "jointPlacements")


def table_of_model(model: Any, field: str = "model") -> RigidBodyTable:
    """The table of a robot model: a ``RigidBodyTable`` as it is, a ``RigidBodyModel``'s table,
    a ``pinocchio.Model``'s (``table_from_pinocchio``), or the table of the equation of an
    ``rfpt.robots.PinocchioModel`` (``RNEA + D dq``: its Pinocchio model's table, perturbations
    applied, with the Coulomb friction it does not apply set to 0).

    Raises
    ------
    ConfigError
        Another object, or a robot with a joint the table lacks: one line naming ``field``.
    """
    from ._rigid_body_model import RigidBodyModel

    if isinstance(model, RigidBodyTable):
        return model
    if isinstance(model, RigidBodyModel):
        return model.table
    if _is_pinocchio_model(getattr(model, "model", None)) and hasattr(model,
                                                                     "inverse_dynamics"):
        # an rfpt.robots.PinocchioModel (known by its pinocchio.Model: plants/_pinocchio.py
        # imports this module)
        return RigidBodyTable.from_arrays(**{**_table_arrays(model.model, 0.0, field, ""),
                                             "coulomb": 0.0})
    if _is_pinocchio_model(model):
        return table_from_pinocchio(model, field=field)
    raise ConfigError(field, "a RigidBodyTable, RigidBodyModel, rfpt.robots.PinocchioModel or "
                      "pinocchio.Model", type(model).__name__)
