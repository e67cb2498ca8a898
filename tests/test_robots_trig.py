"""The arm model's sin/cos (rfpt._trig, firmware rfpt_sincos): accuracy against
the C library and a 200-bit reference, and bit-equality of the numba and C transcriptions."""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess

import numpy as np
import pytest
from numba import njit

from rfpt._trig import REDUCTION_LIMIT, sincos
from rfpt.export._host import HOST_CFLAGS

FW = __import__("pathlib").Path(__file__).resolve().parents[1] / "firmware"


@njit(cache=True)
def _many(x):
    s = np.empty_like(x)
    c = np.empty_like(x)
    for i in range(x.size):
        s[i], c[i] = sincos(x[i])
    return s, c


def _arguments(n: int = 100_000, seed: int = 3) -> np.ndarray:
    """Random angles on |x| <= 1e3 and on |x| <= 4, multiples of pi/4 and pi/2 (the reduction's
    cancellations) with their neighbours, and the edge cases of the branches."""
    rng = np.random.default_rng(seed)
    k = np.arange(-640, 641, dtype=float)
    x = np.concatenate([rng.uniform(-1e3, 1e3, n), rng.uniform(-4.0, 4.0, n // 2),
                        k * (math.pi / 2), k * (math.pi / 4),
                        [0.0, 2.0 ** -27, 2.0 ** -30, 1e-300, 5e-324, math.pi / 4, 355.0,
                         710.0, 103993.0, REDUCTION_LIMIT]])
    x = np.concatenate([x, -x])
    return np.concatenate([x, np.nextafter(x, np.inf), np.nextafter(x, -np.inf)])


def _ulps(a: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.abs(a - ref) / np.spacing(np.abs(ref))


def test_within_one_ulp_of_the_c_library():
    x = _arguments()
    s, c = _many(x)
    assert np.max(_ulps(s, np.sin(x))) <= 1.0
    assert np.max(_ulps(c, np.cos(x))) <= 1.0
    # not a copy of the C library: fdlibm's rounding differs from glibc's in a few per cent
    assert 0.0 < np.mean(s != np.sin(x)) < 0.1


def test_below_one_ulp_of_the_exact_value():
    mpmath = pytest.importorskip("mpmath")
    mpmath.mp.prec = 200
    x = _arguments(300, seed=5)[::7]
    s, c = _many(x)
    for xi, si, ci in zip(x, s, c, strict=True):
        for f, got in ((mpmath.sin, si), (mpmath.cos, ci)):
            exact = f(mpmath.mpf(float(xi)))
            if exact != 0:
                ulp = float(np.spacing(abs(float(exact))))
                assert abs(float(mpmath.mpf(float(got)) - exact)) / ulp < 1.0, (xi, f)


def test_special_values():
    for x in (math.nan, math.inf, -math.inf):
        s, c = sincos(x)
        assert math.isnan(s) and math.isnan(c)
    s, c = sincos(-0.0)
    assert s == 0.0 and math.copysign(1.0, s) == -1.0 and c == 1.0
    assert sincos(1e-9) == (1e-9, 1.0)
    # beyond the reduction's range: the C library's values
    assert sincos(1e7) == (math.sin(1e7), math.cos(1e7))


@pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")
def test_c_transcription_bit_equal(tmp_path):
    out = tmp_path / "librfpt_trig.so"
    subprocess.run(["gcc", *HOST_CFLAGS, "-DRFPT_WITH_ARM=1", f"-I{FW / 'include'}",
                    str(FW / "src" / "rfpt.c"),
                    "-o", str(out), "-lm"], check=True)
    lib = ctypes.CDLL(str(out))
    dp = ctypes.POINTER(ctypes.c_double)
    lib.rfpt_sincos.argtypes = [ctypes.c_double, dp, dp]
    lib.rfpt_sincos.restype = None
    x = _arguments(20_000, seed=7)
    s, c = _many(x)
    cs, cc = ctypes.c_double(), ctypes.c_double()
    got = np.empty((x.size, 2))
    for i, xi in enumerate(x):
        lib.rfpt_sincos(float(xi), ctypes.byref(cs), ctypes.byref(cc))
        got[i] = cs.value, cc.value
    assert np.array_equal(got[:, 0].view(np.uint64), s.view(np.uint64))
    assert np.array_equal(got[:, 1].view(np.uint64), c.view(np.uint64))
