"""Text of generated C: exact literals of float64 values and the fingerprint that names a
packed parameter block (shared by the configuration header, the rigid-body table's header and
the FMU)."""

from __future__ import annotations

import hashlib
import math

import numpy as np

__all__ = ["c_literal", "fingerprint"]


def c_literal(x: float) -> str:
    """Exact C99 literal of a float64 (hexadecimal floating constant; ``NAN``/``INFINITY``)."""
    x = float(x)
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "(-INFINITY)"
    return x.hex()


def fingerprint(p: np.ndarray) -> str:
    """Short SHA-256 of the packed parameters (little-endian float64): names a configuration."""
    return hashlib.sha256(np.asarray(p, dtype="<f8").tobytes()).hexdigest()[:16]
