"""One URDF, one joint selection, three models: Pinocchio, the rigid-body table, MuJoCo.

``load_urdf`` reads a URDF as a real robot description comes (ROS packages, meshes,
grippers, continuous joints) and prepares it once for every plant and model built from it:

* **meshes**: ``package://NAME/...`` resolved through, in this order, an explicit map
  (``packages={"NAME": FOLDER}``), ``ROS_PACKAGE_PATH`` (each entry a package folder or a
  folder of packages, named by their folder) and the package folder of ``example-robot-data``
  when it is installed; ``file://`` and absolute paths as given, relative paths against the
  URDF's folder.  A mesh that does not resolve to a file is a one-line error.
  ``meshes="drop"`` removes every mesh geometry instead (the dynamics come from ``<inertial>``
  alone, as in Pinocchio), with a note.
* **joints locked by name** (``lock=["panda_finger_joint1", ...]`` at 0, or a mapping to the
  position): ``pinocchio.buildReducedModel`` for Pinocchio (and so the table), a fixed joint at
  that position in the URDF MuJoCo reads.  A mimic joint must be locked (the table and
  Pinocchio's default parse have no mimic coupling).
* **continuous joints**: the table's coordinate is the angle; MuJoCo reads them as unlimited
  hinges; Pinocchio's ``cos, sin`` pair is converted by ``pinocchio_configuration``.
* **friction and damping**: ``<dynamics damping>`` is the viscous friction of every model
  (Pinocchio ``model.damping``, table ``damping``, MuJoCo ``dof_damping``).
  ``<dynamics friction>`` is Coulomb friction: the table's ``coulomb * phi(dq)`` (no
  stiction), MuJoCo's ``frictionloss`` (a constraint with stiction) -- they differ near zero
  velocity, which the notes state at load; ``friction="drop"`` sets it to 0 in every model.

The MuJoCo model is compiled from the same URDF text with ``strippath="false"`` (absolute mesh
paths kept), ``discardvisual="true"``, ``fusestatic="true"`` and ``inertiafromgeom="false"``
(a link without ``<inertial>`` has no mass, as in Pinocchio, instead of one from its collision
meshes), and with contacts off unless ``collisions=True`` (the table and Pinocchio plants have
none).  MuJoCo enforces the URDF's position limits; the table and Pinocchio plants do not: a
note says so (in ``UrdfRobot.notes``; only the friction difference, which acts in every run,
is also warned as a ``UrdfNote`` when the MuJoCo model is built).
"""

from __future__ import annotations

import dataclasses
import functools
import os
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import ConfigError, choice, number, string
from ._rigid_body_pinocchio import table_from_pinocchio
from ._rigid_body_table import RigidBodyTable

__all__ = ["UrdfNote", "UrdfRobot", "example_robot_data_path", "load_urdf", "package_folders"]

EXAMPLE_ROBOT_DATA = "example-robot-data"
"""The pip package (and ROS package name) of the example robots."""

MOVING = ("revolute", "continuous", "prismatic")
"""URDF joint types the models keep as joints (``fixed`` joints merge their links)."""
LOCKED_SUFFIX = "__locked"
"""Appended to a locked joint's name that a link also carries, in Pinocchio's input only
(``UrdfRobot.pinocchio_model``)."""


class UrdfNote(UserWarning):
    """A difference between the models built from one URDF, stated when the MuJoCo model is
    built (e.g. Coulomb friction with and without stiction, position limits)."""


@functools.cache  # the package's place does not change while the process runs
def _example_robot_data_share() -> Path | None:
    """The folder of the ``example-robot-data`` ROS package, if the pip package is installed
    (looked up once per process: a scenario of a Monte Carlo sweep asks for it per point)."""
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        dist = distribution(EXAMPLE_ROBOT_DATA)
    except PackageNotFoundError:
        return None
    folder = Path(str(dist.locate_file(f"cmeel.prefix/share/{EXAMPLE_ROBOT_DATA}")))
    return folder if folder.is_dir() else None


def example_robot_data_path(relative: str) -> Path:
    """A file of ``example-robot-data`` (``"ur_description/urdf/ur5_robot.urdf"``, under its
    ``robots/`` folder).

    Raises
    ------
    ConfigError
        The package is not installed (``pip install example-robot-data``, the ``robots`` extra)
        or has no such file.
    """
    share = _example_robot_data_share()
    if share is None:
        raise ConfigError("robot", "a file of example-robot-data, which is not installed "
                          "(pip install example-robot-data)", relative)
    path = share / "robots" / relative
    if not path.is_file():
        raise ConfigError("robot", f"a file under {share / 'robots'}", relative)
    return path


def package_folders(packages: Mapping[str, str | Path] | None = None) -> dict[str, Path]:
    """The ROS package folders ``package://`` URIs resolve against, by package name.

    Parameters
    ----------
    packages : mapping, optional
        Explicit ``{name: folder}``; it overrides the others.

    Returns
    -------
    dict
        ``example-robot-data`` (when installed), then every ``ROS_PACKAGE_PATH`` entry (a
        package folder, named by its folder, or a folder whose sub-folders are packages: those
        with a ``package.xml``), then ``packages``; later sources win.
    """
    found: dict[str, Path] = {}
    share = _example_robot_data_share()
    if share is not None:
        found[EXAMPLE_ROBOT_DATA] = share
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if not entry:
            continue
        d = Path(entry)
        if (d / "package.xml").is_file():
            found[d.name] = d
        elif d.is_dir():
            for sub in sorted(d.iterdir()):
                if (sub / "package.xml").is_file():
                    found[sub.name] = sub
    for name, folder in (packages or {}).items():
        found[str(name)] = Path(folder)
    return found


def _resolve(uri: str, base: Path, packages: Mapping[str, Path]) -> Path | str:
    """The file of a mesh URI, or the reason it has none."""
    if uri.startswith("package://"):
        name, _, rest = uri[len("package://"):].partition("/")
        if name not in packages:
            return (f"package {name!r} is in neither the package map, ROS_PACKAGE_PATH nor "
                    f"example-robot-data (known: {', '.join(sorted(packages)) or 'none'})")
        path = packages[name] / rest
    elif uri.startswith("file://"):
        path = Path(uri[len("file://"):])
    else:
        path = Path(uri)
        if not path.is_absolute():
            path = base / path
    return path.resolve() if path.is_file() else f"no file {path}"


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", rpy).as_matrix()


def _matrix_rpy(m: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(m).as_euler("xyz")


def _floats(text: str | None, default: str) -> np.ndarray:
    return np.array([float(v) for v in (text or default).split()])


def _fix_joint(joint: ET.Element, position: float) -> None:
    """Turn a moving joint into a fixed one at ``position`` (its origin times its motion)."""
    origin = joint.find("origin")
    xyz = _floats(origin.get("xyz") if origin is not None else None, "0 0 0")
    rpy = _floats(origin.get("rpy") if origin is not None else None, "0 0 0")
    axis_el = joint.find("axis")
    axis = _floats(axis_el.get("xyz") if axis_el is not None else None, "1 0 0")
    axis = axis / np.linalg.norm(axis)
    rot = _rpy_matrix(rpy)
    if joint.get("type") == "prismatic":
        xyz = xyz + rot @ (axis * position)
    else:
        from scipy.spatial.transform import Rotation

        rot = rot @ Rotation.from_rotvec(axis * position).as_matrix()
    for tag in ("axis", "limit", "dynamics", "mimic", "calibration", "safety_controller"):
        for el in joint.findall(tag):
            joint.remove(el)
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
    origin.set("rpy", " ".join(repr(float(v)) for v in _matrix_rpy(rot)))
    joint.set("type", "fixed")


@dataclass(frozen=True)
class UrdfRobot:
    """A URDF prepared for every model (``load_urdf``).

    Attributes
    ----------
    path : Path
        The URDF file.
    text : str
        The URDF with meshes resolved (or dropped) and friction as chosen; all joints still
        moving (Pinocchio's input before ``buildReducedModel``).
    joint_names : tuple of str
        The joints kept, in model order (Pinocchio's, the table's and MuJoCo's).
    locked : dict
        Locked joints and their positions [rad or m].
    notes : tuple of str
        What the loader changed or what differs between the models.
    collisions : bool
        Whether the MuJoCo model keeps its contacts.
    """

    path: Path
    text: str
    joint_names: tuple[str, ...]
    locked: Mapping[str, float]
    notes: tuple[str, ...]
    collisions: bool = False
    field: str = "model"
    _built: list = dataclasses.field(default_factory=list, repr=False, compare=False)

    def pinocchio_model(self) -> Any:
        """The Pinocchio model with the locked joints removed (``pinocchio.buildReducedModel``
        at their positions); friction in ``model.damping`` / ``model.friction``.  Each call
        returns a model of its own (the first, the one ``load_urdf`` built to check the
        URDF)."""
        import pinocchio as pin

        if self._built:
            return self._built.pop()
        if not self.locked:
            return pin.buildModelFromXML(self.text)
        model = pin.buildModelFromXML(self._locks_renamed())
        q_ref = pin.neutral(model)
        ids = []
        for name, pos in self.locked.items():
            j = model.getJointId(f"{name}{LOCKED_SUFFIX}" if model.existJointName(
                f"{name}{LOCKED_SUFFIX}") else name)
            ids.append(j)
            iq = model.idx_qs[j]
            if model.nqs[j] == 2:  # continuous: cos, sin
                q_ref[iq], q_ref[iq + 1] = np.cos(pos), np.sin(pos)
            else:
                q_ref[iq] = pos
        return pin.buildReducedModel(model, sorted(ids), q_ref)

    def _locks_renamed(self) -> str:
        """The URDF text with every locked joint that shares its name with a link renamed
        (``LOCKED_SUFFIX``): ``pinocchio.buildReducedModel`` looks a removed joint's frame up
        by name and refuses a name two frames carry (the SO-100's ``gripper`` joint and link)."""
        root = ET.fromstring(self.text)
        links = {link.get("name") for link in root.findall("link")}
        hit = False
        for joint in root.findall("joint"):
            if joint.get("name") in self.locked and joint.get("name") in links:
                joint.set("name", f"{joint.get('name')}{LOCKED_SUFFIX}")
                hit = True
        return ET.tostring(root, encoding="unicode") if hit else self.text

    def table(self, coulomb_velocity: float = 0.0) -> RigidBodyTable:
        """The rigid-body table of ``pinocchio_model`` (``table_from_pinocchio``)."""
        return table_from_pinocchio(self.pinocchio_model(), coulomb_velocity=coulomb_velocity,
                                    field=self.field, source=str(self.path))

    def mjcf_urdf(self) -> str:
        """The URDF text MuJoCo compiles: locked joints fixed, the ``<mujoco><compiler>``
        options of the module docstring."""
        root = ET.fromstring(self.text)
        for joint in root.findall("joint"):
            if joint.get("name") in self.locked:
                _fix_joint(joint, self.locked[joint.get("name")])
        ext = root.find("mujoco")
        if ext is None:
            ext = ET.Element("mujoco")
            root.insert(0, ext)
        compiler = ext.find("compiler")
        if compiler is None:
            compiler = ET.SubElement(ext, "compiler")
        compiler.set("strippath", "false")
        compiler.set("discardvisual", "true")
        compiler.set("fusestatic", "true")
        compiler.set("inertiafromgeom", "false")
        return ET.tostring(root, encoding="unicode")

    def mujoco_model(self, *, warn: bool = True) -> Any:
        """The ``mujoco.MjModel`` of the same robot and joint selection.

        Parameters
        ----------
        warn : bool
            Issue the notes that are model differences as one ``UrdfNote``.

        Raises
        ------
        ConfigError
            MuJoCo refuses the URDF (first line of its message), or orders the joints
            differently from Pinocchio.
        """
        import mujoco

        try:
            model = mujoco.MjModel.from_xml_string(self.mjcf_urdf())
        except Exception as err:  # MuJoCo raises ValueError with a long message
            raise ConfigError(f"{self.field}.urdf", "a URDF MuJoCo can load ("
                              + str(err).splitlines()[0][:160] + ")", str(self.path)) from None
        names = tuple(model.joint(i).name for i in range(model.njnt))
        if names != self.joint_names:
            raise ConfigError(f"{self.field}.urdf", "a robot whose joints MuJoCo and Pinocchio "
                              f"order alike (Pinocchio {list(self.joint_names)})", list(names))
        if not self.collisions:
            model.geom_contype[:] = 0
            model.geom_conaffinity[:] = 0
        if warn:
            diffs = [n for n in self.notes if n.startswith("differs:")]
            if diffs:
                warnings.warn(f"{self.path.name}: " + "; ".join(d[len("differs: "):]
                                                                 for d in diffs),
                              UrdfNote, stacklevel=2)
        return model


def _lock_positions(lock: Any, field: str) -> dict[str, Any]:
    if isinstance(lock, Mapping):
        return {string(f"{field}.lock", k, nonempty=True): v for k, v in lock.items()}
    if isinstance(lock, str) or not isinstance(lock, Sequence):
        raise ConfigError(f"{field}.lock", "a list of joint names or a table of joint "
                          "positions", lock)
    return {string(f"{field}.lock[{i}]", k, nonempty=True): 0.0 for i, k in enumerate(lock)}


def _read_urdf(path: Path, text: str | None, field: str,
               root: ET.Element | None = None) -> ET.Element:
    """The URDF's root element: ``root`` as given, else parsed afresh from ``text`` or the
    file (the caller's own tree: it edits it)."""
    if root is None:
        try:
            root = ET.fromstring(text) if text is not None else ET.parse(str(path)).getroot()
        except (OSError, ET.ParseError) as err:
            raise ConfigError(f"{field}.urdf", f"a readable URDF file ({type(err).__name__}: "
                              f"{str(err).splitlines()[0]})", str(path)) from None
    if root.tag != "robot":
        raise ConfigError(f"{field}.urdf", "a URDF file (root element <robot>)", str(path))
    return root


def _check_locks(lock: Sequence[str] | Mapping[str, float], moving: dict, field: str
                 ) -> dict[str, float]:
    """The lock positions, each a moving joint within its limits; every mimic joint locked."""
    locked = _lock_positions(lock, field)
    for name, value in locked.items():
        if name not in moving:
            what = "a moving joint of the URDF (" + ", ".join(moving) + ")"
            raise ConfigError(f"{field}.lock", what, name)
        pos = number(f"{field}.lock.{name}", value)
        limit = moving[name].find("limit")
        if moving[name].get("type") != "continuous" and limit is not None \
                and limit.get("lower") is not None and limit.get("upper") is not None:
            lo, hi = float(limit.get("lower")), float(limit.get("upper"))
            if not lo <= pos <= hi:
                raise ConfigError(f"{field}.lock.{name}", f"within the joint's limits "
                                  f"[{lo:g}, {hi:g}]", pos)
        locked[name] = pos
    for name, joint in moving.items():
        mimic = joint.find("mimic")
        if mimic is not None and name not in locked:
            raise ConfigError(f"{field}.lock", f"a list naming the mimic joint {name!r} (it "
                              f"follows {mimic.get('joint')!r}; the models have no mimic "
                              "coupling)", sorted(locked))
    return locked


def _place_meshes(root: ET.Element, meshes: str, path: Path,
                  packages: Mapping[str, str | Path] | None, field: str) -> int:
    """Resolve (or drop) the mesh files of every visual and collision; the dropped count."""
    pkgs = package_folders(packages)
    n_dropped = 0
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                mesh = el.find("geometry/mesh")
                if mesh is None:
                    continue
                if meshes == "drop":
                    link.remove(el)
                    n_dropped += 1
                    continue
                uri = mesh.get("filename", "")
                got = _resolve(uri, path.parent, pkgs)
                if isinstance(got, str):
                    raise ConfigError(f"{field}.meshes", f"resolvable mesh paths (link "
                                      f"{link.get('name')!r}: {got}; give packages= or "
                                      "meshes='drop')", uri)
                mesh.set("filename", str(got))
    return n_dropped


def _friction_notes(moving: dict, locked: dict[str, float], friction: str) -> list[str]:
    """Apply ``friction`` to the moving joints' ``<dynamics friction>``; what differs."""
    notes: list[str] = []
    with_friction = []
    for name, joint in moving.items():
        dyn = joint.find("dynamics")
        if dyn is None or name in locked:
            continue
        if float(dyn.get("friction", "0") or 0.0) != 0.0:
            if friction == "drop":
                dyn.set("friction", "0")
            else:
                with_friction.append(name)
    if friction == "drop":
        notes.append("<dynamics friction> set to 0 in every model")
    elif with_friction:
        notes.append("differs: Coulomb friction (<dynamics friction>) of "
                     + ", ".join(with_friction) + " is MuJoCo's frictionloss (a constraint "
                     "with stiction) but the table's coulomb * phi(dq) (no stiction) and not "
                     "applied by PinocchioModel; friction='drop' removes it from all")
    return notes


def load_urdf(path: str | Path, *, lock: Sequence[str] | Mapping[str, float] = (),
              packages: Mapping[str, str | Path] | None = None, meshes: str = "resolve",
              friction: str = "apply", collisions: bool = False, field: str = "model",
              text: str | None = None, root: ET.Element | None = None) -> UrdfRobot:
    """Read a URDF for Pinocchio, the table and MuJoCo alike (module docstring).

    Parameters
    ----------
    path : str or Path
        The URDF file.
    lock : list of str or mapping
        Joints to lock, at 0 or at the given position [rad or m] (within the joint's limits).
    packages : mapping, optional
        ``{package name: folder}`` for ``package://`` meshes (see ``package_folders``).
    meshes : {"resolve", "drop"}
        Resolve every mesh path (a missing file is an error) or drop the mesh geometries.
    friction : {"apply", "drop"}
        ``<dynamics friction>`` as Coulomb friction in every model, or 0 in every model.
    collisions : bool
        Keep MuJoCo's contacts (off by default: the other plants have none).
    field : str
        Dotted name in error messages.
    text : str, optional
        The URDF's content, if already read (and e.g. perturbed); ``path`` then only places
        relative meshes and names the file in messages.
    root : xml.etree.ElementTree.Element, optional
        The URDF already parsed (and e.g. perturbed), instead of ``text``; edited in place.

    Returns
    -------
    UrdfRobot

    Raises
    ------
    ConfigError
        An unreadable URDF, an unknown or fixed joint to lock, a lock position outside the
        joint's limits, an unlocked mimic joint, a joint type the table lacks, a mesh that
        does not resolve: one line naming the field and the value.
    """
    choice(f"{field}.meshes", meshes, ("resolve", "drop"))
    choice(f"{field}.friction", friction, ("apply", "drop"))
    path = Path(path)
    root = _read_urdf(path, text, field, root)
    joints = {j.get("name"): j for j in root.findall("joint")}
    moving = {n: j for n, j in joints.items() if j.get("type") in MOVING}
    for name, joint in joints.items():
        kind = joint.get("type")
        if kind not in (*MOVING, "fixed"):
            raise ConfigError(f"{field}.urdf", "a robot of revolute, continuous, prismatic and "
                              f"fixed joints (joint {name!r} is {kind!r})", str(path))
    locked = _check_locks(lock, moving, field)
    notes: list[str] = []
    n_dropped = _place_meshes(root, meshes, path, packages, field)
    if n_dropped:
        notes.append(f"dropped {n_dropped} mesh geometries (visual and collision) for the "
                     "MuJoCo conversion: the dynamics come from <inertial> alone")
    notes += _friction_notes(moving, locked, friction)
    limited = [n for n, j in moving.items() if n not in locked
               and j.get("type") != "continuous" and j.find("limit") is not None
               and j.find("limit").get("lower") is not None]
    if limited:
        notes.append("MuJoCo enforces the position limits of " + ", ".join(limited)
                     + "; the table and Pinocchio plants do not (a difference only where a "
                     "run reaches a limit: not warned)")
    robot = UrdfRobot(path=path, text=ET.tostring(root, encoding="unicode"), joint_names=(),
                      locked=dict(locked), notes=tuple(notes), collisions=bool(collisions),
                      field=field)
    try:
        model = robot.pinocchio_model()
    except Exception as err:  # Pinocchio raises plain exceptions
        raise ConfigError(f"{field}.urdf", f"a URDF Pinocchio can read ({err})",
                          str(path)) from None
    table_from_pinocchio(model, field=field, source=str(path))  # joint types the table has
    return dataclasses.replace(robot, joint_names=tuple(str(n) for n in model.names[1:]),
                               _built=[model])
