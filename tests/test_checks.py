"""The shared argument checks: what they accept, what they reject and how they say so."""

import math

import numpy as np
import pytest

from disinfect_env.checks import (
    check_bool,
    check_int,
    check_positive,
    check_real,
    is_int,
    is_real,
    optional,
)


# ----------------------------------------------------------------------------- what is a number
@pytest.mark.parametrize("v", [0, -3, 2.5, np.int64(4), np.int8(-1), np.float32(1.5),
                               np.float64(-0.0), 10**30])
def test_real_numbers_are_real(v):
    assert is_real(v)


@pytest.mark.parametrize("v", [True, False, np.bool_(True), "1", b"1", 1j, None, [1.0],
                               np.array([1.0])])
def test_bools_strings_complex_and_containers_are_not_real(v):
    assert not is_real(v)


def test_only_integers_are_ints():
    assert is_int(3) and is_int(np.int32(3)) and is_int(np.uint8(3))
    for v in (True, np.bool_(False), 3.0, np.float64(3.0), "3", None):
        assert not is_int(v), v


# ----------------------------------------------------------------------------- check_real
def test_check_real_returns_a_float_of_the_same_value():
    for v in (3, np.int64(3), np.float32(0.1), 0.1):
        out = check_real("x", v)
        assert type(out) is float and out == float(v)


@pytest.mark.parametrize("v", [True, np.bool_(False), "1", 1j, None])
def test_check_real_rejects_non_numbers_with_value_error_naming_the_argument(v):
    with pytest.raises(ValueError, match=r"^speed must be a number, got "):
        check_real("speed", v)


def test_check_real_can_raise_type_error_on_the_wrong_type_only():
    with pytest.raises(TypeError, match="^speed must be a number"):
        check_real("speed", "fast", wrong_type=TypeError)
    with pytest.raises(ValueError, match="^speed must be"):  # right type, out of range
        check_real("speed", -1.0, 0.0, wrong_type=TypeError)


@pytest.mark.parametrize("v", [math.nan, np.float64("nan"), math.inf, -math.inf])
def test_check_real_rejects_nan_and_inf_by_default(v):
    with pytest.raises(ValueError, match="^x must be a finite number, got "):
        check_real("x", v)


def test_allow_inf_admits_inf_up_to_the_bounds_but_never_nan():
    assert check_real("x", math.inf, 0.0, allow_inf=True) == math.inf
    assert check_real("x", -math.inf, allow_inf=True) == -math.inf
    with pytest.raises(ValueError, match="x must be"):
        check_real("x", -math.inf, 0.0, allow_inf=True)
    with pytest.raises(ValueError, match="x must be"):
        check_real("x", math.nan, allow_inf=True)
    with pytest.raises(ValueError, match="x must be"):
        check_real("x", math.inf, 0.0, 1.0, allow_inf=True)


def test_closed_and_open_bounds():
    assert check_real("w", 0.0, 0.0, 1.0) == 0.0
    assert check_real("w", 1.0, 0.0, 1.0) == 1.0
    with pytest.raises(ValueError, match=r"^w must be a number in \(0, 1\], got 0\.0$"):
        check_real("w", 0.0, 0.0, 1.0, lo_open=True)
    with pytest.raises(ValueError, match=r"^w must be a number in \[0, 1\), got 1$"):
        check_real("w", 1, 0.0, 1.0, hi_open=True)
    assert check_real("w", np.nextafter(1.0, 0.0), 0.0, 1.0, hi_open=True) < 1.0
    with pytest.raises(ValueError, match=r"^w must be a finite number >= 1, got 0\.5$"):
        check_real("w", 0.5, 1.0)
    with pytest.raises(ValueError, match=r"^w must be a finite number < 2, got 2$"):
        check_real("w", 2, hi=2.0, hi_open=True)


def test_huge_int_is_out_of_a_finite_range_not_an_overflow():
    with pytest.raises(ValueError, match="n must be a finite number"):
        check_real("n", 10**400)
    assert check_real("n", 10**400, allow_inf=True) == math.inf


# ----------------------------------------------------------------------------- check_positive
def test_check_positive():
    assert check_positive("dt", 0.1) == 0.1
    with pytest.raises(ValueError, match=r"^dt must be a finite number > 0, got 0$"):
        check_positive("dt", 0)
    assert check_positive("margin", 0, allow_zero=True) == 0.0
    with pytest.raises(ValueError, match=r"^margin must be a finite number >= 0, got -1e-09$"):
        check_positive("margin", -1e-9, allow_zero=True)
    with pytest.raises(ValueError, match="dt must be"):
        check_positive("dt", math.inf)
    assert check_positive("a_max", math.inf, allow_inf=True) == math.inf
    with pytest.raises(ValueError, match="dt must be a number"):
        check_positive("dt", True)


# ----------------------------------------------------------------------------- check_int
def test_check_int_returns_a_python_int():
    out = check_int("n", np.int64(5), 1)
    assert type(out) is int and out == 5


@pytest.mark.parametrize("v", [True, False, np.bool_(True), 2.0, "2", None])
def test_check_int_rejects_bools_floats_and_strings(v):
    with pytest.raises(ValueError, match=r"^n must be an integer, got "):
        check_int("n", v)


def test_check_int_bounds_are_closed():
    assert check_int("n", 1, 1) == 1
    assert check_int("n", 200, 1, 200) == 200
    assert check_int("n", -7) == -7
    with pytest.raises(ValueError, match=r"^n must be an integer >= 1, got 0$"):
        check_int("n", 0, 1)
    with pytest.raises(ValueError, match=r"^n must be an integer in \[1, 200\], got 201$"):
        check_int("n", 201, 1, 200)
    with pytest.raises(ValueError, match=r"^n must be an integer <= 3, got 4$"):
        check_int("n", 4, hi=3)


# ----------------------------------------------------------------------------- check_bool
def test_check_bool():
    assert check_bool("flag", True) is True
    assert check_bool("flag", np.bool_(False)) is False
    for v in (0, 1, "true", None, 1.0):
        with pytest.raises(ValueError, match=r"^flag must be a bool, got "):
            check_bool("flag", v)


# ----------------------------------------------------------------------------- optional
def test_optional_lets_none_through_and_checks_the_rest():
    opt = optional(check_positive)
    assert opt("t", None) is None
    assert opt("t", 2) == 2.0
    with pytest.raises(ValueError, match="^t must be"):
        opt("t", -1)
    with pytest.raises(ValueError, match="^t must be"):
        optional(lambda n, v: check_int(n, v, 1))("t", 0)


# ----------------------------------------------------------------------------- call sites
def test_call_sites_name_the_argument_and_keep_their_exception_types():
    from agents.planners.pso import SwarmPlanner
    from agents.planners.qlearning import QLearningPlanner
    from agents.planners.rrt_star import RRTStarPlanner
    from disinfect_env.maps import GridMap
    from disinfect_env.world import RobotConfig

    with pytest.raises(ValueError, match="n_particles must be an integer >= 2, got 1"):
        SwarmPlanner(n_particles=1)
    with pytest.raises(ValueError, match=r"alpha must be a number in \(0, 1\], got 0"):
        QLearningPlanner(alpha=0)
    with pytest.raises(ValueError, match=r"goal_bias must be a number in \[0, 1\), got 1"):
        RRTStarPlanner(goal_bias=1)
    with pytest.raises(ValueError, match="RobotConfig.a_max must be"):
        RobotConfig(a_max=math.nan)
    assert RobotConfig(a_max=math.inf).a_max == math.inf
    # the planners' clearance and the map's cell size are TypeErrors on the wrong type
    with pytest.raises(TypeError, match="clearance must be a number"):
        SwarmPlanner(clearance="1")
    with pytest.raises(ValueError, match="clearance must be a finite number >= 0"):
        SwarmPlanner(clearance=-1)
    with pytest.raises(TypeError, match="cell_size must be a number"):
        GridMap(np.zeros((2, 2)), cell_size="1")
    with pytest.raises(ValueError, match="cell_size must be a finite number > 0"):
        GridMap(np.zeros((2, 2)), cell_size=0)
