"""The deterministic sine and cosine, now in ``rfpt._trig`` (shared with the rigid-body table
of ``rfpt.plants._rigid_body``); re-exported here for the robot code that imports them."""

from .._trig import REDUCTION_LIMIT, cos, kernel_cos, kernel_sin, reduce_pio2, sin, sincos

__all__ = ["REDUCTION_LIMIT", "cos", "kernel_cos", "kernel_sin", "reduce_pio2", "sin", "sincos"]
