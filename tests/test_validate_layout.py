"""The shared validator and layout helpers."""

import math

import numpy as np
import pytest

from rfpt._layout import Layout
from rfpt._validate import ConfigError, boolean, choice, finite_array, integer, number, sign


@pytest.mark.parametrize("value", [True, "1", None, math.nan, math.inf, [1.0]])
def test_number_rejects_non_numbers_and_non_finite(value):
    with pytest.raises(ConfigError) as err:
        number("controller.tau", value, gt=0)
    assert err.value.path == "controller.tau"
    assert str(err.value).startswith("controller.tau must be a finite number > 0, got ")
    assert "\n" not in str(err.value)


def test_number_bounds_and_types():
    assert number("x", 3, gt=0, le=3) == 3.0
    assert number("x", np.float32(0.5), ge=0.5) == 0.5
    assert number("x", math.inf, gt=0, finite=False) == math.inf
    with pytest.raises(ConfigError, match=r"x must be a finite number > 0 and <= 3, got 3.5"):
        number("x", 3.5, gt=0, le=3)


def test_integer_choice_boolean_sign_array():
    assert integer("order", 3, ge=1, le=5) == 3
    for bad in (2.0, True, 6, "3"):
        with pytest.raises(ConfigError, match="order must be an integer in 1..5"):
            integer("order", bad, ge=1, le=5)
    assert choice("variant", "a", {"a", "b"}) == "a"
    with pytest.raises(ConfigError, match="variant must be one of 'a', 'b', got \\['a'\\]"):
        choice("variant", ["a"], {"a", "b"})
    assert boolean("flag", False) is False
    with pytest.raises(ConfigError):
        boolean("flag", 0)
    assert sign("b_c", -1) == -1.0
    with pytest.raises(ConfigError, match="b_c must be -1 or \\+1, got 0.5"):
        sign("b_c", 0.5)
    assert finite_array("x0", [1, 2], shape=(2,)).dtype == float
    with pytest.raises(ConfigError, match="x0 must be an array of finite numbers of shape"):
        finite_array("x0", [1, 2, 3], shape=(2,))
    with pytest.raises(ConfigError):
        finite_array("x0", [1, math.nan], shape=(2,))


def test_layout_is_contiguous_and_named():
    lay = Layout(("a", 1), ("b", 3), ("c", 2), start=4)
    assert lay.offsets("a", "b", "c") == (4, 5, 8)
    assert lay.size == 6 and lay.end == 10
    assert lay.entry_names() == ["a", "b[0]", "b[1]", "b[2]", "c[0]", "c[1]"]
    assert lay.constants("P_") == {"P_A": 4, "P_B": 5, "P_C": 8}
    arr = np.arange(10.0)
    assert list(arr[lay.slice("c")]) == [8.0, 9.0]
    with pytest.raises(ValueError, match="declared twice"):
        Layout(("a", 1), ("a", 2))
    with pytest.raises(ValueError, match="width must be an integer >= 1"):
        Layout(("a", 0))
