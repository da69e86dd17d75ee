"""The shared argument checks: TypeError for wrong types, ValueError for wrong values, one message form."""

import math

import numpy as np
import pytest

from cicrl_bench._checks import check_bool, check_choice, check_float, check_int, check_str, show


@pytest.mark.parametrize("value", [3, np.int64(3), np.uint8(3), np.int32(3)])
def test_python_and_numpy_ints_are_ints(value):
    out = check_int("n", value, minimum=1)
    assert out == 3 and type(out) is int


@pytest.mark.parametrize("value", [True, np.bool_(False), 3.0, "3", None, np.timedelta64(3), [3]])
def test_non_ints_are_type_errors_naming_the_argument(value):
    with pytest.raises(TypeError, match=r"^n must be an int >= 1, got "):
        check_int("n", value, minimum=1)


def test_out_of_range_ints_are_value_errors():
    with pytest.raises(ValueError, match=r"^n must be an int >= 1 and <= 5, got 0$"):
        check_int("n", 0, minimum=1, maximum=5)
    with pytest.raises(ValueError, match="got 6"):
        check_int("n", np.int16(6), minimum=1, maximum=5)


@pytest.mark.parametrize("value", [0.2, np.float32(0.25), np.float64(0.5), 1, np.int8(1)])
def test_floats_accept_numpy_scalars_and_ints(value):
    out = check_float("scale", value, minimum=0.0)
    assert type(out) is float and out == float(value)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 10**400])
def test_non_finite_or_unrepresentable_numbers_are_value_errors(value):
    with pytest.raises(ValueError, match=r"^scale must be a finite number"):
        check_float("scale", value)


@pytest.mark.parametrize("value", [1j, "1", True, None, np.timedelta64(1)])
def test_non_real_numbers_are_type_errors(value):
    with pytest.raises(TypeError, match=r"^scale must be a finite number"):
        check_float("scale", value)


def test_open_and_closed_float_bounds():
    assert check_float("p", 0.0, minimum=0.0) == 0.0
    with pytest.raises(ValueError, match=r"p must be a finite number > 0 and < 1, got 0\.0"):
        check_float("p", 0.0, minimum=0.0, maximum=1.0, min_open=True, max_open=True)
    with pytest.raises(ValueError, match=r"got 1\.0"):
        check_float("p", 1.0, maximum=1.0, max_open=True)


def test_bools_strings_and_choices():
    assert check_bool("flag", np.bool_(True)) is True
    with pytest.raises(TypeError, match="flag must be a bool, got 1"):
        check_bool("flag", 1)
    assert check_str("name", "x") == "x"
    with pytest.raises(TypeError, match="name must be a string, got 3"):
        check_str("name", 3)
    assert check_choice("mode", "a", ("a", "b")) == "a"
    with pytest.raises(ValueError, match=r"mode must be one of 'a', 'b', got 'c'"):
        check_choice("mode", "c", ("a", "b"))
    with pytest.raises(TypeError, match="mode must be one of"):
        check_choice("mode", 3, ("a", "b"))
    with pytest.raises(ValueError, match="mode must be one of"):
        check_choice("mode", [1], (1, 2))  # unhashable against a tuple of ints


def test_long_values_are_shown_cut():
    text = show("a" * 5000)
    assert len(text) < 120 and "5002 chars" in text
