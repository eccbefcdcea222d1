"""Argument checks shared by the env, the planners and the experiments.

One rule and one message style for every public argument: ``"<name> must be <what>, got
<value!r>"``. The checks return the value converted (``float``, ``int`` or ``bool``) so a caller
can store it; a frozen config that keeps the value as given may ignore the return.

A *real number* is an ``int``, ``float``, numpy integer or numpy floating scalar, but not a
``bool`` (``True`` is an ``int`` to Python, never a meaningful speed or count) and not a string,
complex number or None. Bad input raises ValueError unless a caller asks for TypeError on the
wrong type (``wrong_type=TypeError``) where its public contract already says so.

This module is the lowest layer: it imports nothing from the package.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TypeVar

import numpy as np

__all__ = ["is_real", "is_int", "check_real", "check_positive", "check_int", "check_bool",
           "optional"]

T = TypeVar("T")


def is_real(value: object) -> bool:
    """True for an int, float or numpy real scalar that is not a bool."""
    return not isinstance(value, bool | np.bool_) and isinstance(
        value, int | float | np.integer | np.floating)


def is_int(value: object) -> bool:
    """True for an int or numpy integer that is not a bool."""
    return not isinstance(value, bool | np.bool_) and isinstance(value, int | np.integer)


def _num(x: float) -> str:
    return f"{x:.15g}"


def _range_text(lo: float, hi: float, lo_open: bool, hi_open: bool, allow_inf: bool) -> str:
    lo_op, hi_op = (">" if lo_open else ">="), ("<" if hi_open else "<=")
    kind = "a number" if allow_inf else "a finite number"
    if lo == -math.inf and hi == math.inf:
        return "a number (not nan)" if allow_inf else kind
    if hi == math.inf:
        return f"{kind} {lo_op} {_num(lo)}"
    if lo == -math.inf:
        return f"{kind} {hi_op} {_num(hi)}"
    lb, rb = ("(" if lo_open else "["), (")" if hi_open else "]")
    return f"a number in {lb}{_num(lo)}, {_num(hi)}{rb}"


def check_real(name: str, value: object, lo: float = -math.inf, hi: float = math.inf, *,
               lo_open: bool = False, hi_open: bool = False, allow_inf: bool = False,
               wrong_type: type[Exception] = ValueError) -> float:
    """``value`` as a float after checking it is a real number in the interval.

    The bounds are closed unless ``lo_open`` / ``hi_open``; nan is always rejected, +-inf
    unless ``allow_inf`` (then an infinite bound is reached: ``lo=0, allow_inf=True`` accepts
    ``inf``). A value of the wrong type raises ``wrong_type`` (ValueError by default), a value
    out of range ValueError; both name ``name``.
    """
    if not is_real(value):
        raise wrong_type(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except OverflowError:  # an int too large for a float
        v = math.inf if value > 0 else -math.inf
    ok = (
        not math.isnan(v)
        and (allow_inf or math.isfinite(v))
        and (v > lo if lo_open else v >= lo)
        and (v < hi if hi_open else v <= hi)
    )
    if ok and hi == math.inf and math.isfinite(v):
        _check_cap(name, v)
    if not ok:
        raise ValueError(f"{name} must be {_range_text(lo, hi, lo_open, hi_open, allow_inf)}, "
                         f"got {value!r}")
    return v


def _check_cap(name: str, value: float) -> None:
    """ValueError if ``value`` exceeds the cap of ``name`` (:mod:`disinfect_env.limits`)."""
    from disinfect_env.limits import cap_for

    cap = cap_for(name)
    if cap is not None and value > cap:
        raise ValueError(f"{name} must be <= {cap:g} (its cap, disinfect_env.limits.CAPS: "
                         f"sizes beyond it exhaust memory or time), got {value!r}")


def check_positive(name: str, value: object, *, allow_zero: bool = False,
                   allow_inf: bool = False, wrong_type: type[Exception] = ValueError) -> float:
    """A real number > 0 (>= 0 with ``allow_zero``), finite unless ``allow_inf``, as float."""
    return check_real(name, value, 0.0, lo_open=not allow_zero, allow_inf=allow_inf,
                      wrong_type=wrong_type)


def check_int(name: str, value: object, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` as an int after checking it is an integer (not a bool) in ``[lo, hi]``.

    ``None`` leaves that side unbounded. A float is rejected even when whole (``2.0``): a count
    given as a float is usually a unit mistake.
    """
    if not is_int(value):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if hi is None:
        _check_cap(name, value)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        if hi is None:
            what = f"an integer >= {lo}"
        elif lo is None:
            what = f"an integer <= {hi}"
        else:
            what = f"an integer in [{lo}, {hi}]"
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return int(value)


def check_bool(name: str, value: object) -> bool:
    """``value`` as a bool after checking it is a bool or numpy bool (not 0/1 or a string)."""
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be a bool, got {value!r}")
    return bool(value)


def optional(check: Callable[[str, object], T]) -> Callable[[str, object], T | None]:
    """The check ``check`` that also lets None through (returned as None)."""

    def check_or_none(name: str, value: object) -> T | None:
        return None if value is None else check(name, value)

    check_or_none.__name__ = f"optional_{getattr(check, '__name__', 'check')}"
    return check_or_none
