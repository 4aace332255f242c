"""The shared validation helpers: what they accept, what they reject and how they say it."""
from fractions import Fraction

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from symbolic.errors import (ConfigError, ModelError, check_finite, check_int, check_nonnegative, check_positive,
                             check_scalar, check_vector)


@pytest.mark.parametrize("value, expected", [
    (1, 1.0),
    (2.5, 2.5),
    (np.int64(3), 3.0),
    (np.float32(0.5), 0.5),
    ([1, 2], [1.0, 2.0]),
    ((1.0, np.float64(2)), [1.0, 2.0]),
    ([[1, 2], [3, 4]], [[1.0, 2.0], [3.0, 4.0]]),
    (np.array([1, 2], dtype=object), [1.0, 2.0]),          # object arrays of numbers convert cleanly
    (np.array([1, 2], dtype=np.uint8), [1.0, 2.0]),
    ([Fraction(1, 2)], [0.5]),
])
def test_check_finite_accepts_real_numbers(value, expected):
    out = check_finite("x", value)
    assert out.dtype == np.float64
    # exact: integer and dyadic values convert to float without rounding
    assert_array_equal(out, expected)


@pytest.mark.parametrize("value", [
    "2", "0.001", b"1", True, False, np.bool_(True), (True, True), [1.0, True], [[1.0], [True]],
    np.array([True, False]), [1, "2"], None, [1, None], np.array([1, None], dtype=object),
    1j, [1 + 2j], [[1, 2], [3]], {"a": 1}, object(),
], ids=repr)
def test_check_finite_rejects_non_numbers(value):
    with pytest.raises(ModelError, match=r"^x: expected a real number or array of real numbers \(not bool, str or None\), got "):
        check_finite("x", value)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), [1.0, -np.inf], np.array([[0.0, np.nan]])])
def test_check_finite_rejects_nan_and_inf(value):
    with pytest.raises(ConfigError, match="^Ts: expected finite values"):
        check_finite("Ts", value, ConfigError)


@pytest.mark.parametrize("helper, value, match", [
    (check_positive, 0.0, "expected values > 0"),
    (check_positive, [1.0, -1.0], "expected values > 0"),
    (check_nonnegative, -1e-300, "expected values >= 0"),
    (check_positive, "1", "expected a real number"),
    (check_nonnegative, True, "expected a real number"),
    (check_vector, 1.0, r"expected a 1-D vector, got shape \(\)"),
])
def test_bounded_helpers(helper, value, match):
    with pytest.raises(ModelError, match=f"^v: {match}"):
        helper("v", value)


@pytest.mark.parametrize("value, bound, match", [
    ([1.0], None, r"expected a scalar \(a single real number\), got shape \(1,\)"),
    (np.zeros((1, 1)), "positive", r"expected a scalar .*shape \(1, 1\)"),
    (0.0, "positive", "expected values > 0"),
    (-1.0, "nonnegative", "expected values >= 0"),
    ("1e-3", "positive", "expected a real number"),
    (True, "positive", "expected a real number"),
    (float("nan"), None, "expected finite"),
])
def test_check_scalar_rejects(value, bound, match):
    with pytest.raises(ConfigError, match=f"^Ts: {match}"):
        check_scalar("Ts", value, ConfigError, bound)


@pytest.mark.parametrize("value, bound", [(1e-3, "positive"), (0, "nonnegative"), (-2.5, None), (np.float32(2), None)])
def test_check_scalar_accepts(value, bound):
    out = check_scalar("Ts", value, ConfigError, bound)
    assert isinstance(out, float) and out == float(value)


def test_check_scalar_unknown_bound_is_a_programming_error():
    with pytest.raises(ValueError, match="bound: expected None"):
        check_scalar("x", 1.0, ConfigError, "negative")


@pytest.mark.parametrize("value", [True, 1.5, "2", None, float("nan")])
def test_check_int_rejects(value):
    with pytest.raises(ConfigError, match="^m: expected an integer >= 1"):
        check_int("m", value)
