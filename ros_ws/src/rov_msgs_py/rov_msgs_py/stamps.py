"""Exact time stamps: float seconds <-> integer nanoseconds <-> (sec, nanosec) pairs.

builtin_interfaces/Time is (int32 sec, uint32 nanosec); a float of seconds cannot hold 250 s to the
nanosecond without rounding surprises, so everything that compares stamps (lockstep matching of
`/rov/wrench` to the sensor sample, docs/decisions.md, time) goes through integer nanoseconds. No
ROS
imports here.
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import lru_cache
from numbers import Integral

import numpy as np

NS_PER_S: int = 1_000_000_000
INT32_MAX: int = 2**31 - 1


def seconds_to_ns(t_s: float) -> int:
    """Nearest integer nanosecond of a float (exact: rounds the float's true binary value)."""
    if not np.isfinite(t_s):
        raise ValueError(f"t_s = {t_s!r}: must be finite")
    return round(Fraction(float(t_s)) * NS_PER_S)


def ns_to_seconds(t_ns: int) -> float:
    """Float seconds of integer nanoseconds (correctly rounded division)."""
    return int(t_ns) / NS_PER_S


def ns_to_sec_nanosec(t_ns: int) -> tuple[int, int]:
    """Split into builtin_interfaces/Time fields; nanosec in [0, 1e9) also for negative stamps."""
    if not isinstance(t_ns, Integral):
        raise TypeError(f"t_ns = {t_ns!r}: must be an integer number of nanoseconds")
    sec, nanosec = divmod(int(t_ns), NS_PER_S)
    if not -(2**31) <= sec <= INT32_MAX:
        raise ValueError(f"t_ns = {t_ns}: seconds part {sec} does not fit builtin_interfaces int32")
    return sec, nanosec


def sec_nanosec_to_ns(sec: int, nanosec: int) -> int:
    """Integer nanoseconds of builtin_interfaces/Time fields."""
    if not 0 <= nanosec < NS_PER_S:
        raise ValueError(f"nanosec = {nanosec}: must be in [0, 1e9)")
    return int(sec) * NS_PER_S + int(nanosec)


def sample_time_ns(k: int, rate_hz: float) -> int:
    """Stamp of sample k of a fixed-rate clock, t_k = k / rate, rounded once to the nanosecond.

    Computing t_k from k (not by accumulating a float period) keeps the stamp of sample k the same
    in every node, so equality of stamps identifies the sample.
    """
    p, q = _rate_ratio(float(rate_hz))
    # t_k = k * 1e9 * q / p exactly, rounded half to even (what round() of the Fraction gives),
    # in integers: Fraction arithmetic cost 28 us a call, and every node calls this per message.
    whole, rest = divmod(int(k) * NS_PER_S * q, p)
    twice = 2 * rest
    return whole + 1 if twice > p or (twice == p and whole & 1) else whole


@lru_cache(maxsize=64)
def _rate_ratio(rate_hz: float) -> tuple[int, int]:
    """The float rate as the exact ratio p / q of two integers (p, q > 0)."""
    if rate_hz <= 0 or not np.isfinite(rate_hz):
        raise ValueError(f"rate_hz = {rate_hz!r}: must be finite and > 0")
    return float(rate_hz).as_integer_ratio()


def sample_count(duration_s: float, rate_hz: float) -> int:
    """Number of samples k = 0..K-1 with t_k < duration (the last interval ends at duration)."""
    return math.floor(duration_s * rate_hz + 1e-9)


def check_stamp_order(prev_ns: int | None, t_ns: int, *, strict: bool = True) -> bool:
    """True when t_ns follows prev_ns (strictly, unless strict=False); None means no previous."""
    if prev_ns is None:
        return True
    return t_ns > prev_ns if strict else t_ns >= prev_ns


def is_monotonic(stamps_ns: np.ndarray | list[int], *, strict: bool = True) -> bool:
    """True when a sequence of integer stamps is (strictly) increasing."""
    a = np.asarray(stamps_ns, dtype=np.int64)
    if a.size < 2:
        return True
    d = np.diff(a)
    return bool(np.all(d > 0) if strict else np.all(d >= 0))
