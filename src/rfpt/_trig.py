"""Sine and cosine computed the same way, bit for bit, in Python (numba) and in the firmware.

The closed-form arm (docs/robots.md §3) needs ``cos q2`` and ``sin q2``, the rigid-body
table's RNEA (``rfpt.plants._rigid_body``, ``firmware/src/rfpt_rnea.c``) the sine and cosine of
every revolute joint.  ``math.cos`` and ``math.sin`` call the platform's C library (glibc on
the host), whose last bit differs from newlib's on the Cortex-M7, so the models' torques would
differ between Python and the firmware.  These functions transcribe fdlibm's algorithm (Sun
Microsystems, 1993, as kept in FreeBSD's msun: ``e_rem_pio2.c``, ``k_sin.c``, ``k_cos.c``)
with only IEEE-754 basic operations in a fixed order, so every platform that rounds +, -, *,
/ to nearest and does not contract ``a * b + c`` into a fused multiply-add gets the same bits.
``firmware/src/rfpt.c`` (``rfpt_sincos``) is the same code in C99, operation for
operation (tests/test_robots_trig.py, tests/test_robots_firmware.py).

Accuracy: within 1 ulp of the correctly rounded value (fdlibm's kernels are accurate to below
1 ulp; tested against ``math.sin``/``math.cos`` and a 200-bit reference on ``|x| <= 1e3``).
Arguments are reduced modulo pi/2 by Cody and Waite's method with pi/2 in three 33-bit parts
(about 151 bits in all), valid for ``|x| <= REDUCTION_LIMIT``; beyond it (more than 250,000
turns of a joint) the functions fall back to ``math.sin``/``math.cos`` and are no longer
platform-independent.  ``nan`` and ``±inf`` give ``nan``.
"""

from __future__ import annotations

import math

from numba import njit

REDUCTION_LIMIT = 1.6e6
"""Largest ``|x|`` [rad] reduced here (``n = round(|x| 2/pi) < 2^20``: ``n * PIO2_1`` exact)."""

PIO4 = 0.7853981633974483  # pi/4 rounded: the kernels' range
TINY = 2.0 ** -27  # below it sin x = x and cos x = 1 exactly rounded
INVPIO2 = 6.36619772367581382433e-01  # 2/pi, 0x3FE45F30 6DC9C883
PIO2_1 = 1.57079632673412561417e+00  # first 33 bits of pi/2, 0x3FF921FB 54400000
PIO2_1T = 6.07710050650619224932e-11  # pi/2 - PIO2_1, 0x3DD0B461 1A626331
PIO2_2 = 6.07710050630396597660e-11  # second 33 bits of pi/2, 0x3DD0B461 1A600000
PIO2_2T = 2.02226624879595063154e-21  # pi/2 - (PIO2_1 + PIO2_2), 0x3BA3198A 2E037073
PIO2_3 = 2.02226624871116645580e-21  # third 33 bits of pi/2, 0x3BA3198A 2E000000
PIO2_3T = 8.47842766036889956997e-32  # pi/2 - (PIO2_1 + PIO2_2 + PIO2_3), 0x397B839A 252049C1
CANCEL_2 = 2.0 ** -16  # |r| below |x| * CANCEL_2: 2nd step of the reduction (fdlibm: > 16 bits)
CANCEL_3 = 2.0 ** -49  # |r| below |x| * CANCEL_3: 3rd step (fdlibm: > 49 bits lost)

S1 = -1.66666666666666324348e-01  # 0xBFC55555 55555549
S2 = 8.33333333332248946124e-03  # 0x3F811111 1110F8A6
S3 = -1.98412698298579493134e-04  # 0xBF2A01A0 19C161D5
S4 = 2.75573137070700676789e-06  # 0x3EC71DE3 57B1FE7D
S5 = -2.50507602534068634195e-08  # 0xBE5AE5E6 8A2B9CEB
S6 = 1.58969099521155010221e-10  # 0x3DE5D93A 5ACFD57C
C1 = 4.16666666666666019037e-02  # 0x3FA55555 5555554C
C2 = -1.38888888888741095749e-03  # 0xBF56C16C 16C15177
C3 = 2.48015872894767294178e-05  # 0x3EFA01A0 19CB1590
C4 = -2.75573143513906633035e-07  # 0xBE927E4F 809C52AD
C5 = 2.08757232129817482790e-09  # 0x3E21EE9E BDB4B1C4
C6 = -1.13596475577881948265e-11  # 0xBDA8FAE9 BE8838D4


@njit(cache=True, error_model="numpy", inline="always")
def kernel_sin(x: float, y: float) -> float:
    """``sin(x + y)`` for ``|x + y| <= pi/4``, ``y`` the tail of ``x`` (fdlibm ``k_sin.c``: a
    degree-13 odd minimax polynomial, error below 2^-58.5 relative)."""
    z = x * x
    w = z * z
    r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6)
    v = z * x
    return x - ((z * (0.5 * y - v * r) - y) - v * S1)


@njit(cache=True, error_model="numpy", inline="always")
def kernel_cos(x: float, y: float) -> float:
    """``cos(x + y)`` for ``|x + y| <= pi/4``, ``y`` the tail of ``x`` (fdlibm ``k_cos.c``: a
    degree-14 even minimax polynomial, ``1 - x^2/2`` added last in two parts)."""
    z = x * x
    w = z * z
    r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@njit(cache=True, error_model="numpy", inline="always")
def _next_part(r: float, fn: float, part: float, tail: float) -> tuple[float, float, float]:
    """``reduce_pio2``'s step after a cancellation: ``fn`` times the next 33-bit ``part`` of
    pi/2 (and its ``tail``) subtracted from ``r``; the new ``(r, w, y0)``."""
    u = r
    w = fn * part
    r = u - w
    w = fn * tail - ((u - r) - w)
    return r, w, r - w


@njit(cache=True, error_model="numpy", inline="always")
def reduce_pio2(x: float) -> tuple[int, float, float]:
    """``(n, y0, y1)`` with ``x = n pi/2 + y0 + y1``, ``|y0 + y1| <~ pi/4`` (fdlibm
    ``e_rem_pio2.c``, medium range, for ``pi/4 < |x| <= REDUCTION_LIMIT``): Cody–Waite
    subtraction of ``n pi/2`` in 33-bit parts, a part more whenever the previous step cancelled
    many bits."""
    t = abs(x)
    n = int(t * INVPIO2 + 0.5)
    fn = float(n)
    r = t - fn * PIO2_1  # exact: fn < 2^20, PIO2_1 has 33 bits
    w = fn * PIO2_1T
    y0 = r - w
    if abs(y0) < t * CANCEL_2:
        r, w, y0 = _next_part(r, fn, PIO2_2, PIO2_2T)
        if abs(y0) < t * CANCEL_3:
            r, w, y0 = _next_part(r, fn, PIO2_3, PIO2_3T)
    y1 = (r - y0) - w
    if x < 0.0:
        return -n, -y0, -y1
    return n, y0, y1


@njit(cache=True, error_model="numpy", inline="always")
def sincos(x: float) -> tuple[float, float]:
    """``(sin x, cos x)`` [-], ``x`` [rad]: fdlibm's ``s_sin.c``/``s_cos.c`` with one shared
    argument reduction (module docstring)."""
    t = abs(x)
    if t <= PIO4:
        if t < TINY:
            return x, 1.0
        return kernel_sin(x, 0.0), kernel_cos(x, 0.0)
    if not t <= REDUCTION_LIMIT:  # nan, inf (nan results), or beyond the reduction's range
        return math.sin(x), math.cos(x)
    n, y0, y1 = reduce_pio2(x)
    s = kernel_sin(y0, y1)
    c = kernel_cos(y0, y1)
    k = n & 3
    if k == 0:
        return s, c
    if k == 1:
        return c, -s
    if k == 2:
        return -s, -c
    return -c, s


@njit(cache=True, error_model="numpy", inline="always")
def sin(x: float) -> float:
    """``sin x`` [-], ``x`` [rad] (``sincos``)."""
    return sincos(x)[0]


@njit(cache=True, error_model="numpy", inline="always")
def cos(x: float) -> float:
    """``cos x`` [-], ``x`` [rad] (``sincos``)."""
    return sincos(x)[1]
