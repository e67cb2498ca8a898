"""A MuJoCo plant: an MJCF (or URDF) robot stepped by MuJoCo's own integrator with the torque
held over each control period (zero-order hold).

The plant applies the torque through the model's motor actuators when it has one per joint
(MJCF with ``<motor>``; ``ctrlrange`` limits honoured by MuJoCo), otherwise as generalized
forces (``qfrc_applied``; a URDF).  Joint damping, friction loss and armature come from the
file or are set here; ``torque_limit`` saturates the applied torque (the actuator's physical
limit, reported per cycle in ``MujocoPlant.saturated``).

MuJoCo's warnings (an unstable simulation, a bad value) would go to a ``MUJOCO_LOG.TXT`` in the
current folder and to the console; every MuJoCo call of the plant routes them to Python's
``warnings`` instead, as a ``MujocoWarning`` (the user's own MuJoCo warning callback is
put back after each call).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import ConfigError, finite_array, integer, number


class MujocoWarning(RuntimeWarning):
    """A warning of MuJoCo's, e.g. ``Nan, Inf or huge value in QACC at DOF 0. The simulation
    is unstable.``"""


_pending: list[str] = []
"""Messages MuJoCo sent during the current call (raised as warnings once it returns: a Python
exception must not unwind through MuJoCo's C code)."""


def _mujoco_call(mujoco: Any, fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)`` with MuJoCo's warnings collected, then raised as ``MujocoWarning``."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(_pending.append)
    try:
        return fn(*args)
    finally:
        mujoco.set_mju_user_warning(previous)
        while _pending:
            warnings.warn(f"MuJoCo: {_pending.pop(0).strip()}", MujocoWarning, stacklevel=3)


def _per_joint(path: str, value: object, n: int, *, ge: float = 0.0) -> np.ndarray:
    if isinstance(value, list | tuple | np.ndarray):
        if len(value) != n:
            raise ConfigError(path, f"a number or a list of {n} numbers (one per joint)", value)
        return np.array([number(f"{path}[{i}]", v, ge=ge, finite=False)
                         for i, v in enumerate(value)])
    return np.full(n, number(path, value, ge=ge, finite=False))


class MujocoPlant:
    """A robot simulated by MuJoCo.

    Parameters
    ----------
    path : str or Path
        MJCF (``.xml``) or URDF (``.urdf``) file.
    dt : float
        Control period [s]; the torque is held over it.
    n_sub : int
        MuJoCo steps per control period (``timestep = dt / n_sub``).
    integrator : {"RK4", "Euler", "implicit", "implicitfast", None}
        MuJoCo's integrator; ``None`` keeps the file's.
    damping, frictionloss, armature : float or list, optional
        Joint viscous damping [N m s], dry friction loss [N m], rotor armature [kg m^2]; ``None``
        keeps the file's values.
    torque_limit : float or list
        ``|tau_j|`` limit [N m] (``inf``: none).
    gravity : sequence of 3 floats, optional
        World gravity [m/s^2]; ``None`` keeps the file's (MuJoCo default ``[0, 0, -9.81]``).
    lock : list of str or mapping
        A URDF's joints to lock (at 0 or the given position), as for the Pinocchio model.
    packages : mapping, optional
        ``{package: folder}`` for a URDF's ``package://`` meshes (``example-robot-data`` and
        ``ROS_PACKAGE_PATH`` are searched too).
    field : str
        Dotted name in error messages.

    Notes
    -----
    A URDF goes through ``rfpt.plants._urdf.load_urdf`` (meshes resolved, joints locked,
    contacts off, differences to the table and Pinocchio models stated as a ``UrdfNote``).
    """

    def __init__(self, path: str | Path, dt: float = 1e-3, n_sub: int = 4,
                 integrator: str | None = "RK4", damping: object = None,
                 frictionloss: object = None, armature: object = None,
                 torque_limit: object = float("inf"), gravity: Sequence[float] | None = None,
                 lock: Sequence[str] | dict[str, float] = (),
                 packages: dict[str, str | Path] | None = None, field: str = "plant") -> None:
        import mujoco

        self._mj = mujoco
        self.dt = number(f"{field}.dt", dt, gt=0.0)
        self.n_sub = integer(f"{field}.n_sub", n_sub, ge=1)
        self.notes: tuple[str, ...] = ()
        """What loading a URDF changed or what differs from the table/Pinocchio models."""
        try:
            if str(path).lower().endswith(".urdf"):
                from ..plants._urdf import load_urdf

                robot = load_urdf(path, lock=lock, packages=packages, field=field)
                self.model = _mujoco_call(mujoco, robot.mujoco_model)
                self.notes = robot.notes
            else:
                self.model = _mujoco_call(mujoco, mujoco.MjModel.from_xml_path, str(path))
        except ConfigError:
            raise
        except Exception as err:  # MuJoCo raises ValueError with a long message
            raise ConfigError(f"{field}.path", "an MJCF or URDF file MuJoCo can load ("
                              + str(err).splitlines()[0][:120] + ")", str(path)) from None
        m = self.model
        if m.nq != m.nv or not np.all(np.isin(m.jnt_type, (2, 3))):
            raise ConfigError(f"{field}.path", "a robot of hinge/slide joints only", str(path))
        self.n_joints = int(m.nv)
        n = self.n_joints
        m.opt.timestep = self.dt / self.n_sub
        if integrator is not None:
            names = {"Euler": mujoco.mjtIntegrator.mjINT_EULER,
                     "RK4": mujoco.mjtIntegrator.mjINT_RK4,
                     "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                     "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
            if integrator not in names:
                raise ConfigError(f"{field}.integrator", "one of " + ", ".join(names),
                                  integrator)
            m.opt.integrator = names[integrator]
        if damping is not None:
            m.dof_damping[:] = _per_joint(f"{field}.damping", damping, n)
        if frictionloss is not None:
            m.dof_frictionloss[:] = _per_joint(f"{field}.frictionloss", frictionloss, n)
        if armature is not None:
            m.dof_armature[:] = _per_joint(f"{field}.armature", armature, n)
        if gravity is not None:
            m.opt.gravity[:] = finite_array(f"{field}.gravity", gravity, shape=(3,))
        self.torque_limit = _per_joint(f"{field}.torque_limit", torque_limit, n, ge=0.0)
        self._limited = bool(np.any(np.isfinite(self.torque_limit)))
        # one motor per joint, gear 1, in joint order: drive through ctrl; else qfrc_applied
        self._use_ctrl = bool(m.nu == n and np.all(m.actuator_trntype == 0)
                              and np.array_equal(m.jnt_dofadr[m.actuator_trnid[:, 0]],
                                                 np.arange(n))
                              and np.all(m.actuator_gear[:, 0] == 1.0))
        if m.nu and not self._use_ctrl:
            raise ConfigError(f"{field}.path", "a model with one gear-1 motor per joint in "
                              "joint order, or no actuators", str(path))
        self.data = mujoco.MjData(m)
        self._bad = [self.data.warning[int(w)] for w in (
            mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
            mujoco.mjtWarning.mjWARN_BADQACC)]
        self.unstable = False
        """MuJoCo found a non-finite or huge position, velocity or acceleration and reset its
        state (the run is lost from there; the loops stop and report it as diverged)."""
        self.saturated = np.zeros(n, dtype=bool)
        self._tau = np.zeros(n)

    @property
    def q(self) -> np.ndarray:
        """Joint positions [rad] (a view; copy to keep)."""
        return self.data.qpos

    @property
    def dq(self) -> np.ndarray:
        """Joint velocities [rad/s] (a view)."""
        return self.data.qvel

    def reset(self, q0: np.ndarray | None = None, dq0: np.ndarray | None = None) -> None:
        """Back to the initial state ``(q0, dq0)`` (zeros by default)."""
        self._mj.mj_resetData(self.model, self.data)
        self.unstable = False
        if q0 is not None:
            self.data.qpos[:] = q0
        if dq0 is not None:
            self.data.qvel[:] = dq0
        _mujoco_call(self._mj, self._mj.mj_forward, self.model, self.data)

    def step(self, tau: np.ndarray) -> None:
        """Hold the torques ``tau`` [N m] (saturated at ``torque_limit``) over one control
        period: ``n_sub`` MuJoCo steps."""
        target = self.data.ctrl if self._use_ctrl else self.data.qfrc_applied
        if self._limited:
            np.clip(tau, -self.torque_limit, self.torque_limit, out=self._tau)
            np.not_equal(self._tau, tau, out=self.saturated)
            target[:] = self._tau
        else:
            target[:] = tau
        _mujoco_call(self._mj, self._mj.mj_step, self.model, self.data, self.n_sub)
        if any(w.number for w in self._bad):
            self.unstable = True

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix ``H(q)`` [kg m^2] (with armature), ``mj_fullM``."""
        d = self._mj.MjData(self.model)
        d.qpos[:] = q
        _mujoco_call(self._mj, self._mj.mj_forward, self.model, d)
        m = np.zeros((self.n_joints, self.n_joints))
        if hasattr(d, "qM"):  # MuJoCo 3
            self._mj.mj_fullM(self.model, m, d.qM)
        else:  # MuJoCo 4: mj_fullM(m, d, dst)
            self._mj.mj_fullM(self.model, d, m)
        return m

    def acceleration(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """MuJoCo's forward dynamics ``qacc`` [rad/s^2] at ``(q, dq)`` under ``tau`` (no
        stepping; friction loss, if any, acts through MuJoCo's constraint solver)."""
        d = self._mj.MjData(self.model)
        d.qpos[:] = q
        d.qvel[:] = dq
        if self._use_ctrl:
            d.ctrl[:] = tau
        else:
            d.qfrc_applied[:] = tau
        _mujoco_call(self._mj, self._mj.mj_forward, self.model, d)
        return d.qacc.copy()
