"""Linear least squares with standard errors and the identifiability check, shared by the
one-axis models and the robots' base parameters.

``theta = argmin |Y theta - y|^2`` (``numpy.linalg.lstsq``); the residual variance
``s^2 = |r|^2 / (M - p)`` over the ``M`` (decimated, hence nearly independent) rows and ``p``
parameters; standard errors ``sqrt(diag(s^2 (Y^T Y)^-1))``.  The condition number is that of
``Y`` with unit-norm columns (collinearity, whatever the parameters' units).  A regressor is
rank-deficient when a column is zero or its normalized condition number exceeds
``1 / RANK_TOLERANCE``; the parameters named are those that carry the weakest singular
directions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..logs._log import LogError

RANK_TOLERANCE = 1e-7
"""Smallest singular value of the column-normalized regressor, relative to the largest."""
ZERO_COLUMN = 1e-12
"""A column whose largest entry is below this (relative to the regressor's) is zero."""


class RankDeficient(LogError):
    """The log does not excite every parameter (names them; exit 2)."""


@dataclass(frozen=True)
class LinearFit:
    """A least-squares fit: ``theta`` with standard errors ``se``, by ``names``."""

    names: tuple[str, ...]
    theta: np.ndarray
    se: np.ndarray
    condition: float
    residual_rms: float
    rows: int

    def as_dict(self) -> dict[str, dict[str, float]]:
        return {n: {"value": float(v), "se": float(s)}
                for n, v, s in zip(self.names, self.theta, self.se, strict=True)}


def unidentifiable(y_mat: np.ndarray, names: list[str] | tuple[str, ...]) -> list[str]:
    """The parameters the regressor cannot tell apart (empty when it has full rank)."""
    scale = np.max(np.abs(y_mat)) if y_mat.size else 0.0
    norms = np.linalg.norm(y_mat, axis=0)
    zero = [names[i] for i in range(len(names))
            if not np.max(np.abs(y_mat[:, i])) > ZERO_COLUMN * max(scale, 1e-300)]
    if zero:
        return zero
    z = y_mat / norms
    _, s, vt = np.linalg.svd(np.linalg.qr(z, mode="r"), full_matrices=False)
    weak = np.flatnonzero(s < RANK_TOLERANCE * s[0])
    out: list[str] = []
    for i in weak:
        v = np.abs(vt[i])
        for j in np.flatnonzero(v > 0.2 * v.max()):
            if names[j] not in out:
                out.append(names[j])
    return out


def check_identifiable(y_mat: np.ndarray, names: list[str] | tuple[str, ...],
                       what: str) -> None:
    """Raise ``RankDeficient`` naming the parameters the log does not excite."""
    bad = unidentifiable(y_mat, names)
    if bad:
        raise RankDeficient(f"identify: the log does not excite {what} parameter(s) "
                            f"{', '.join(bad)} (their regressor columns are zero or "
                            "collinear); record a richer motion (rfpt identify --excitation)")


def condition_number(y_mat: np.ndarray) -> float:
    """Of the column-normalized regressor."""
    norms = np.linalg.norm(y_mat, axis=0)
    r = np.linalg.qr(y_mat / np.where(norms > 0, norms, 1.0), mode="r")
    s = np.linalg.svd(r, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def linear_fit(y_mat: np.ndarray, y: np.ndarray, names: list[str] | tuple[str, ...],
               what: str = "the model's") -> LinearFit:
    """The least-squares fit of the module docstring (identifiability checked first)."""
    check_identifiable(y_mat, names, what)
    q, rr = np.linalg.qr(y_mat)
    theta = np.linalg.solve(rr, q.T @ y)
    r = y - y_mat @ theta
    m, p = y_mat.shape
    s2 = float(r @ r) / max(m - p, 1)
    rinv = np.linalg.inv(rr)
    cov = s2 * (rinv @ rinv.T)
    return LinearFit(tuple(names), theta, np.sqrt(np.maximum(np.diag(cov), 0.0)),
                     condition_number(y_mat), float(np.sqrt(np.mean(r * r))), m)


def nrmse(prediction: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """``rms(prediction - measured) / std(measured)`` per column (the held-out fit)."""
    p = prediction.reshape(prediction.shape[0], -1)
    m = measured.reshape(measured.shape[0], -1)
    return np.sqrt(np.mean((p - m) ** 2, axis=0)) / np.maximum(np.std(m, axis=0), 1e-300)
