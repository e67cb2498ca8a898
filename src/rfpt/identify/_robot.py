"""Robot identification: Pinocchio's joint-torque regressor with armature, viscous and
Coulomb friction columns, base parameters, physically consistent values.

**The model.**  ``tau = Y(q, q', q'') theta`` with, per joint ``j`` (its child link):
the 10 inertial parameters of Pinocchio's ``computeJointTorqueRegressor`` (``m, m c_x,
m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz``, the rotational inertia about the joint
frame's origin), then the armature ``I_a`` (column ``q''_j``), the viscous friction ``F_v``
(``q'_j``) and the Coulomb friction ``F_c`` (``tanh(q'_j / w_c)``, ``w_c = COULOMB_SPEED``):
``tau_j += I_a q''_j + F_v q'_j + F_c tanh(q'_j / w_c)`` (MuJoCo's armature, damping and
friction loss; Pinocchio's ``rnea`` adds the armature term itself).

**Base parameters.**  The columns the kinematics make dependent are found on
``STRUCTURAL_SAMPLES`` random states (seeded) by QR with column pivoting
(``scipy.linalg.qr(pivoting=True)``): the first ``r`` pivoted columns (``|R_ii| >
STRUCTURAL_TOLERANCE |R_00|``) are the base columns; the base parameters are
``beta = theta_b + K theta_d`` with ``K = R_11^-1 R_12``.  They are fitted by least squares on
the log's filtered regressor (``rfpt.identify._lsq``: standard errors, condition number,
the one-line error naming base parameters the log does not excite).  A base parameter counts
as *excited* when its standard error is below ``EXCITED_SE`` of its value.

**Physically consistent values.**  ``scipy.optimize.least_squares`` (``trf``) over every
link's log-Cholesky parameters (``pinocchio.LogCholeskyParameters``: positive mass and
positive-definite pseudo-inertia by construction) and the friction and armature (bounded
``>= 0``), on the same filtered data (through the QR-compressed problem), with a weak pull
``PRIOR_WEIGHT`` towards the given URDF's values that fixes only what the data cannot see.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..logs._log import LogError
from ..logs._mapping import Signals
from ..logs._timing import TimingFit, fit_timing
from ._lsq import LinearFit, linear_fit, nrmse
from ._signals import FittedRun, Noise, filtered_signals, sensor_noise

COULOMB_SPEED = 0.02
"""Smoothing speed ``w_c`` [rad/s] of the Coulomb columns."""
INERTIAL = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
JOINT_EXTRA = ("armature", "viscous", "coulomb")
STRUCTURAL_SAMPLES = 300
"""Random states on which the structural base columns are found."""
STRUCTURAL_TOLERANCE = 1e-9
"""Relative size of a pivot below which a column is dependent."""
EXCITED_SE = 0.01
"""A base parameter is excited when its standard error is below this fraction of it."""
PRIOR_WEIGHT = 1e-4
"""Weight of the pull towards the URDF's values, relative to the data's (per parameter)."""
PRIOR_FLOOR = 1e-3
"""Smallest scale of a parameter in the pull towards the prior (the pull is relative to the
larger of the prior's and the data's value)."""
PHYSICAL_ITERATIONS = 1500
"""Most iterations of the bounded least squares."""
BLAS_THREADS = 1
"""BLAS threads of the identification: on a shared machine OpenBLAS's threads contend (an SVD
of 156 x 78 took 459 ms with its default threads, 5 ms with one, on 2 loaded cores)."""
DEFAULT_CUTOFF_ROBOT = 5.0
"""Default cutoff of the filter for robots [Hz]."""
ROBOT_DELAY_PERIODS = 3.0
"""Longest transport delay searched for robots, in periods."""


def _strip(text: str) -> str:
    """The URDF without visual and collision geometry (meshes), for loading anywhere."""
    root = ET.fromstring(text)
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    return ET.tostring(root, encoding="unicode")


class RobotRegressor:
    """``Y(q, q', q'')`` of the module docstring for a URDF (its kinematics; geometry
    dropped)."""

    def __init__(self, urdf: str | Path) -> None:
        import pinocchio as pin

        try:
            text = Path(urdf).read_text(encoding="utf-8")
            self.urdf_text = _strip(text)
            self.model = pin.buildModelFromXML(self.urdf_text)
        except (OSError, ET.ParseError) as exc:
            raise LogError(f"identify.urdf: cannot read {str(urdf)!r} ({exc})") from None
        except Exception as exc:  # noqa: BLE001 -- Pinocchio's plain exceptions
            raise LogError(f"identify.urdf: Pinocchio cannot read {str(urdf)!r} "
                           f"({str(exc).splitlines()[0]})") from None
        if self.model.nq != self.model.nv:
            raise LogError(f"identify.urdf: a robot of revolute/prismatic joints only, got "
                           f"{str(urdf)!r}")
        self.data = self.model.createData()
        self.n = int(self.model.nv)
        self.joint_names = [str(n) for n in self.model.names[1:]]
        links = {}
        for f in self.model.frames:
            if f.type == pin.FrameType.BODY and f.parentJoint > 0 and f.parentJoint not in links:
                links[f.parentJoint] = str(f.name)
        self.link_names = [links.get(j, self.joint_names[j - 1]) for j in range(1, self.n + 1)]
        self.names = [f"{lk}.{p}" for lk in self.link_names for p in INERTIAL] + \
            [f"{jn}.{p}" for p in JOINT_EXTRA for jn in self.joint_names]
        self.p = len(self.names)
        self._pin = pin

    def prior(self) -> np.ndarray:
        """The URDF's parameters (armature and friction: the URDF's ``damping`` and
        ``friction``, armature 0)."""
        m = self.model
        inert = np.concatenate([m.inertias[j].toDynamicParameters() for j in range(1, self.n + 1)])
        return np.concatenate([inert, np.array(m.armature), np.array(m.damping),
                               np.array(m.friction)])

    def rows(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """``Y`` at every sample: shape ``(N, n, p)``."""
        pin, m, d = self._pin, self.model, self.data
        n, N = self.n, q.shape[0]
        out = np.zeros((N, n, self.p))
        ni = 10 * n
        idx = np.arange(n)
        for k in range(N):
            out[k, :, :ni] = pin.computeJointTorqueRegressor(m, d, q[k], dq[k], ddq[k])
        out[:, idx, ni + idx] = ddq
        out[:, idx, ni + n + idx] = dq
        out[:, idx, ni + 2 * n + idx] = np.tanh(dq / COULOMB_SPEED)
        return out

    def torque(self, theta: np.ndarray, q: np.ndarray, dq: np.ndarray,
               ddq: np.ndarray) -> np.ndarray:
        """``Y theta`` at every sample, ``(N, n)``."""
        return np.einsum("knp,p->kn", self.rows(q, dq, ddq), theta)


@dataclass(frozen=True)
class BaseParameters:
    """The structural base parameters: ``beta = theta[columns] + K theta[dependent]``."""

    columns: np.ndarray
    dependent: np.ndarray
    K: np.ndarray
    names: list[str]
    """Each base parameter named by its column and the dependent ones it carries."""

    def of(self, theta: np.ndarray) -> np.ndarray:
        """``beta`` of a full parameter vector."""
        return theta[self.columns] + self.K @ theta[self.dependent]


def base_parameters(reg: RobotRegressor, seed: int = 0) -> BaseParameters:
    """The module docstring's QR with column pivoting on random states (seeded)."""
    from scipy.linalg import qr

    rng = np.random.default_rng(seed)
    n = reg.n
    lo = np.where(np.isfinite(reg.model.lowerPositionLimit), reg.model.lowerPositionLimit,
                  -math.pi)
    hi = np.where(np.isfinite(reg.model.upperPositionLimit), reg.model.upperPositionLimit,
                  math.pi)
    lo, hi = np.maximum(lo, -math.pi), np.minimum(hi, math.pi)
    q = rng.uniform(lo, hi, (STRUCTURAL_SAMPLES, n))
    dq = rng.uniform(-2.0, 2.0, (STRUCTURAL_SAMPLES, n))
    ddq = rng.uniform(-5.0, 5.0, (STRUCTURAL_SAMPLES, n))
    w = reg.rows(q, dq, ddq).reshape(-1, reg.p)
    _, r, piv = qr(w, mode="economic", pivoting=True)
    d = np.abs(np.diag(r))
    rank = int(np.sum(d > STRUCTURAL_TOLERANCE * d[0]))
    cols, dep = np.sort(piv[:rank]), piv[rank:]
    # K from least squares of the dependent columns on the base ones (exact: they are in span)
    k_mat, *_ = np.linalg.lstsq(w[:, cols], w[:, dep], rcond=None)
    k_mat[np.abs(k_mat) < 1e-10] = 0.0
    names = []
    for i, c in enumerate(cols):
        carried = [reg.names[dep[j]] for j in np.flatnonzero(k_mat[i])]
        names.append(reg.names[c] + (f" (+ {len(carried)}: {', '.join(carried)})"
                                     if carried else ""))
    return BaseParameters(cols, dep, k_mat, names)


class IdentifiedRobotModel:
    """A robot model for the controller: ``tau = RNEA(q, q', q'') + I_a q'' + F_v q' +
    F_c tanh(q' / w_c)`` (module docstring) on a URDF's kinematics with the parameters
    ``theta`` (``RobotRegressor.names`` order); ``inverse_dynamics`` like
    ``rfpt.robots.PinocchioModel``."""

    def __init__(self, reg: RobotRegressor, theta: np.ndarray) -> None:
        pin = reg._pin
        self.model = reg.model.copy()
        n = reg.n
        for j in range(n):
            self.model.inertias[j + 1] = pin.Inertia.FromDynamicParameters(
                np.asarray(theta[10 * j:10 * j + 10], dtype=float))
        self.model.armature[:] = theta[10 * n:11 * n]
        self.viscous = np.array(theta[11 * n:12 * n], dtype=float)
        self.coulomb = np.array(theta[12 * n:13 * n], dtype=float)
        self.data = self.model.createData()
        self.n_joints = n
        self._pin = pin

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Torques [N m]."""
        return self._pin.rnea(self.model, self.data, q, dq, ddq) + self.viscous * dq + \
            self.coulomb * np.tanh(dq / COULOMB_SPEED)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``H(q)`` with the armature (CRBA, symmetrized)."""
        m = self._pin.crba(self.model, self.data, q)
        return np.triu(m) + np.triu(m, 1).T


CONSISTENCY_FLOOR = 1e-9
"""Smallest eigenvalue [kg m^2] of a pseudo-inertia that counts as positive definite."""


def physically_consistent(pin: Any, theta: np.ndarray, n: int) -> bool:
    """Every link's pseudo-inertia positive definite (positive mass, inertia satisfying the
    triangle inequalities) and armature and friction ``>= 0``."""
    for j in range(n):
        m = pin.PseudoInertia.FromDynamicParameters(theta[10 * j:10 * j + 10]).toMatrix()
        if not np.linalg.eigvalsh(m)[0] > CONSISTENCY_FLOOR:
            return False
    return bool(np.all(theta[10 * n:] >= 0.0))


def _nearest_consistent(pin: Any, pi: np.ndarray) -> np.ndarray:
    """The dynamic parameters of the pseudo-inertia with its eigenvalues raised to at least
    ``CONSISTENCY_FLOOR`` (the start of the bounded fit)."""
    m = pin.PseudoInertia.FromDynamicParameters(pi).toMatrix()
    w, v = np.linalg.eigh(0.5 * (m + m.T))
    m = (v * np.maximum(w, 10 * CONSISTENCY_FLOOR)) @ v.T
    return pin.PseudoInertia.FromMatrix(m).toDynamicParameters()


MIN_EXTENT = 1e-3
"""Smallest extent [m] of a link's mass distribution (the square root of the smallest
eigenvalue of its second moment about the centre of mass, per unit mass) in the identified
model: a distribution flat to rounding error fails MuJoCo's inertia check (``A + B >= C``)."""


def with_extent(pin: Any, pi: np.ndarray) -> np.ndarray:
    """The dynamic parameters with the second moment about the centre of mass raised to at
    least ``MIN_EXTENT`` (module docstring); unchanged when it already is."""
    inertia = pin.Inertia.FromDynamicParameters(np.asarray(pi, dtype=float))
    m = inertia.mass
    ic = np.array(inertia.inertia)
    sigma = 0.5 * np.trace(ic) * np.eye(3) - ic
    w, v = np.linalg.eigh(0.5 * (sigma + sigma.T))
    floor = m * MIN_EXTENT * MIN_EXTENT
    if np.all(w >= floor):
        return np.asarray(pi, dtype=float)
    sigma = (v * np.maximum(w, floor)) @ v.T
    ic = np.trace(sigma) * np.eye(3) - sigma
    return pin.Inertia(m, np.array(inertia.lever), ic).toDynamicParameters()


def _log_cholesky(pin: Any, pi: np.ndarray) -> np.ndarray:
    """Log-Cholesky parameters of the dynamic parameters ``pi`` (solved numerically: Pinocchio
    converts only the other way)."""
    from scipy.optimize import least_squares

    target = pin.PseudoInertia.FromDynamicParameters(pi).toMatrix()
    scale = np.max(np.abs(target))

    def res(x):
        return ((pin.LogCholeskyParameters(x).toPseudoInertia().toMatrix() - target)
                / scale).ravel()

    return least_squares(res, np.zeros(10), method="lm", xtol=1e-14, ftol=1e-14).x


def physical_fit(reg: RobotRegressor, r_mat: np.ndarray, qty: np.ndarray,
                 prior: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
    """The bounded least squares of the module docstring on the compressed problem
    ``|R theta - Q^T tau|`` (``R``, ``Q^T tau`` of the full regressor); returns ``theta``."""
    from scipy.optimize import least_squares

    pin = reg._pin
    n = reg.n
    ni = 10 * n
    free, *_ = np.linalg.lstsq(r_mat, qty, rcond=None)  # the data alone (minimum norm)
    scale = np.maximum(np.maximum(np.abs(prior), np.abs(free)), PRIOR_FLOOR)

    def theta_of(x):
        th = np.empty(reg.p)
        for j in range(n):
            th[10 * j:10 * j + 10] = pin.LogCholeskyParameters(
                x[10 * j:10 * j + 10]).toDynamicParameters()
        th[ni:] = x[ni:]
        return th

    x0 = np.empty(reg.p)
    for j in range(n):
        pi = prior[10 * j:10 * j + 10].copy()
        if not pi[0] > 0:
            pi = np.array([1e-2, 0, 0, 0, 1e-5, 0, 1e-5, 0, 0, 1e-5])
        x0[10 * j:10 * j + 10] = _log_cholesky(pin, pi)
    x0[ni:] = np.maximum(prior[ni:], 0.0)
    w = PRIOR_WEIGHT * np.linalg.norm(r_mat) / math.sqrt(reg.p)
    # the same objective without the constraints is linear: its optimum, if consistent, is it
    a = np.vstack([r_mat, np.diag(w / scale)])
    rhs = np.concatenate([qty, w * prior / scale])
    linear, *_ = np.linalg.lstsq(a, rhs, rcond=None)
    if physically_consistent(pin, linear, n):
        return _extent_all(pin, linear, n), {"stage": "linear (already consistent)",
                                             "nfev": 0, "status": 1}
    for j in range(n):
        x0[10 * j:10 * j + 10] = _log_cholesky(pin, _nearest_consistent(
            pin, linear[10 * j:10 * j + 10]))
    x0[ni:] = np.maximum(linear[ni:], 0.0)

    def residual(x):
        th = theta_of(x)
        return np.concatenate([r_mat @ th - qty, w * (th - prior) / scale])

    def jacobian(x):
        d = np.eye(reg.p)
        for j in range(n):
            d[10 * j:10 * j + 10, 10 * j:10 * j + 10] = pin.LogCholeskyParameters(
                x[10 * j:10 * j + 10]).calculateJacobian()
        return np.vstack([r_mat @ d, (w / scale)[:, None] * d])

    lo = np.full(reg.p, -np.inf)
    lo[ni:] = 0.0
    sol = least_squares(residual, x0, jac=jacobian, bounds=(lo, np.full(reg.p, np.inf)),
                        method="trf", max_nfev=PHYSICAL_ITERATIONS)
    start = float(0.5 * np.sum(residual(x0) ** 2))
    if not (np.isfinite(sol.cost) and sol.cost <= start):  # never worse than its start
        return _extent_all(pin, theta_of(x0), n), {
            "stage": "nearest consistent (the bounded fit did not improve it)", "cost": start,
            "nfev": int(sol.nfev), "status": -1}
    return _extent_all(pin, theta_of(sol.x), n), {
        "stage": "bounded least squares", "cost": float(sol.cost), "nfev": int(sol.nfev),
        "status": int(sol.status)}


def _extent_all(pin: Any, theta: np.ndarray, n: int) -> np.ndarray:
    out = theta.copy()
    for j in range(n):
        out[10 * j:10 * j + 10] = with_extent(pin, theta[10 * j:10 * j + 10])
    return out


@dataclass
class RobotIdentification(FittedRun):
    """The result of ``identify_robot``."""

    regressor: RobotRegressor
    base: BaseParameters
    fit: LinearFit
    excited: np.ndarray
    theta: np.ndarray
    physical_info: dict[str, Any]
    delay: float
    noise: list[Noise]
    timing: TimingFit
    holdout_nrmse: np.ndarray
    holdout_nrmse_physical: np.ndarray
    urdf: str
    extra: dict[str, Any] = field(default_factory=dict)

    def model(self) -> IdentifiedRobotModel:
        """The identified, physically consistent model."""
        return IdentifiedRobotModel(self.regressor, self.theta)

    def to_dict(self) -> dict[str, Any]:
        """For ``identification.json``."""
        reg = self.regressor
        n = reg.n
        base = {name: {"value": float(v), "se": float(s), "excited": bool(e)}
                for name, v, s, e in zip(self.base.names, self.fit.theta, self.fit.se,
                                         self.excited, strict=True)}
        phys = {name: float(v) for name, v in zip(reg.names, self.theta, strict=True)}
        return {"model": "robot", "urdf": self.urdf, "joints": reg.joint_names,
                "base_parameters": base, "n_base": len(self.base.names),
                "n_standard": reg.p, "excited": int(np.sum(self.excited)),
                "condition_number": self.fit.condition, "rows": self.fit.rows,
                "residual_rms": self.fit.residual_rms,
                "physical_parameters": phys, "physical_fit": self.physical_info,
                "armature": phys_slice(self.theta, n, 10), "viscous": phys_slice(
                    self.theta, n, 11), "coulomb": phys_slice(self.theta, n, 12),
                "transport_delay": self.delay,
                "noise": [{"joint": j, "sigma": z.sigma, "quantum": z.quantum,
                           "sigma_beyond_quantization": z.sigma_beyond_quantization}
                          for j, z in zip(reg.joint_names, self.noise, strict=True)],
                "timing": self.timing.to_dict(),
                "holdout": {"fraction": self.holdout,
                            "nrmse": [float(x) for x in self.holdout_nrmse],
                            "nrmse_physical": [float(x) for x in self.holdout_nrmse_physical]},
                "filter": {"kind": "zero-phase Butterworth (sosfiltfilt)", "order": 4,
                           "cutoff_hz": self.cutoff, "on": "regressor columns and torque"},
                "samples": {"rows": self.signals.rows, "dropped_nan_rows":
                            self.signals.dropped}, **self.extra}


def phys_slice(theta: np.ndarray, n: int, block: int) -> list[float]:
    """``theta``'s block of one value per joint (10: armature, 11: viscous, 12: Coulomb)."""
    return [float(x) for x in theta[block * n:(block + 1) * n]]


def identify_robot(sig: Signals, urdf: str | Path, *, cutoff: float | None = None,
                   holdout: float = 0.3, dt: float | None = None,
                   seed: int = 0) -> RobotIdentification:
    """Identify a robot (module docstring) from mapped ``rfpt.logs.Signals`` whose joints
    are the URDF's, in its order (by name when the log names them).  Linear algebra runs on
    one BLAS thread (``BLAS_THREADS``).

    Raises
    ------
    rfpt.logs.LogError
        No torque mapped, joints that do not match the URDF, too short a log, a log that
        does not excite some base parameter (named).
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=BLAS_THREADS, user_api="blas"):
        return _identify_robot(sig, urdf, cutoff=cutoff, holdout=holdout, dt=dt, seed=seed)


def _identify_robot(sig: Signals, urdf: str | Path, *, cutoff: float | None,
                    holdout: float, dt: float | None, seed: int) -> RobotIdentification:
    from .._validate import number
    from ._axis import best_delay

    if sig.u is None:
        raise LogError("log.u: missing: identification needs the logged torque (--u FIELD)")
    reg = RobotRegressor(urdf)
    if sig.n_joints != reg.n:
        raise LogError(f"log.q: {sig.n_joints} joints mapped ({', '.join(sig.joints)}), the "
                       f"URDF has {reg.n} ({', '.join(reg.joint_names)})")
    order = list(range(reg.n))
    if set(sig.joints) == set(reg.joint_names):
        order = [sig.joints.index(jn) for jn in reg.joint_names]
    q_log, u_log = sig.q[:, order], sig.u[:, order]
    holdout = number("identify.holdout", holdout, ge=0.0, lt=0.9)
    timing = fit_timing(sig.t, dt)
    cutoff = DEFAULT_CUTOFF_ROBOT if cutoff is None else cutoff
    f = filtered_signals(sig.t, q_log, u_log, timing.dt, cutoff)
    base = base_parameters(reg, seed)
    full = reg.rows(f.q, f.dq, f.ddq)  # (N, n, p) at the full grid
    n_keep = f.keep.size
    y = np.empty((n_keep, reg.n, reg.p))
    for j in range(reg.n):
        y[:, j, :] = f.main(full[:, j, :])
    del full
    wb = y[:, :, base.columns]
    split = int(round((1.0 - holdout) * n_keep))
    if split * reg.n < 3 * base.columns.size:
        raise LogError(f"log: too few samples to fit ({split} after filtering and the held-out "
                       "part)")
    fit_rows = wb[:split].reshape(-1, base.columns.size)

    q_fit = np.linalg.qr(fit_rows)[0]

    def cost(shift):  # |u|^2 - |Q^T u|^2: the residual of the fit, without refitting
        u = f.command(shift)[:split].reshape(-1)
        c = q_fit.T @ u
        return float(u @ u - c @ c)

    from ._lsq import check_identifiable

    check_identifiable(fit_rows, base.names, "the robot's base")
    shift = best_delay(cost, timing.dt, ROBOT_DELAY_PERIODS)
    tau = f.command(shift)
    fit = linear_fit(fit_rows, tau[:split].reshape(-1), base.names, "the robot's base")
    excited = fit.se < EXCITED_SE * np.abs(fit.theta)
    pred = np.einsum("knb,b->kn", wb, fit.theta)
    test = slice(split, None)
    # physically consistent values on the same rows (compressed: R, Q^T tau of the full Y)
    y_fit = y[:split].reshape(-1, reg.p)
    q_mat, r_mat = np.linalg.qr(y_fit)
    theta, info = physical_fit(reg, r_mat, q_mat.T @ tau[:split].reshape(-1), reg.prior())
    pred_phys = np.einsum("knp,p->kn", y, theta)
    return RobotIdentification(
        regressor=reg, base=base, fit=fit, excited=excited, theta=theta, physical_info=info,
        delay=max(shift - 0.5 * timing.dt, 0.0), noise=sensor_noise(q_log), timing=timing,
        holdout_nrmse=nrmse(pred[test], tau[test]),
        holdout_nrmse_physical=nrmse(pred_phys[test], tau[test]), cutoff=cutoff,
        holdout=holdout, filtered=f, split=split, prediction=pred, measured=tau, signals=sig,
        urdf=str(urdf))
