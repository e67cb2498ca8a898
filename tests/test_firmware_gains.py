"""rfpt_prescription_gains (eq. 7) in C: what a firmware (or the controller FMU) uses to retune
Lambda at run time, bit-equal to Python's prescription_gains."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from rfpt import RFPTConfig
from rfpt.blocks import prescription_gains
from rfpt.export import HEADER_NAME, HostController, build_host_library, export_c_header

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")


def test_c_prescription_gains_are_python_bit_for_bit(tmp_path):
    lib = HostController(build_host_library(
        export_c_header(RFPTConfig(), tmp_path / HEADER_NAME), "double", tmp_path))
    rng = np.random.default_rng(7)
    for lam in [1.0, 16.0, 15.0, 0.1, *10.0 ** rng.uniform(-2, 3, 40)]:
        for order in range(1, 6):
            assert np.array_equal(lib.prescription_gains(lam, order),
                                  prescription_gains(lam, order))
    for lam, order in [(0.0, 3), (-1.0, 3), (float("nan"), 3), (1e300, 3), (16.0, 0),
                       (16.0, 6)]:
        with pytest.raises(ValueError, match="lambda_"):
            lib.prescription_gains(lam, order)
