"""IEEE binary32/binary64 arithmetic as a C compiler and its float library do it, for the
bit-exact emulation of generated float code.

``number(value, bits)`` is the constant a C literal of ``value`` becomes: the nearest
binary32 or binary64, rounded once from the exact decimal (a compiler rounds the decimal
literal directly; rounding it to binary64 first and then to binary32 can differ at a
midpoint, which matters where ``double`` has 32 bits, as on AVR and STM8).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

TYPES = {32: np.float32, 64: np.float64}


def number(value: float | str | Fraction, bits: int):
    """The binary``bits`` nearest to ``value`` (a decimal string is taken exactly), as a
    numpy scalar of that width; ties to even."""
    exact = Fraction(value)
    if bits == 64:
        return np.float64(float(exact))  # float(Fraction) rounds once, correctly
    f = np.float32(float(exact))
    best = f
    for c in (np.nextafter(f, np.float32(-np.inf)), np.nextafter(f, np.float32(np.inf))):
        if not np.isfinite(c):
            continue
        d_c, d_b = abs(Fraction(float(c)) - exact), abs(Fraction(float(best)) - exact)
        if d_c < d_b or (d_c == d_b and int(np.float32(c).view(np.uint32)) % 2 == 0):
            best = c
    return np.float32(best)


def limits(u_min: float, u_max: float, bits: int):
    """(u_min, u_max) as the float C's literals hold them, as binary``bits``: each rounded
    inward to a binary32 (:func:`limit`), whatever the format. A binary32 is exact in every
    C float type, so the literal means the same where ``double`` has 32 bits (AVR, STM8) as
    on the host; the binary64 inward value, written as a double literal, would be rounded to
    the nearest binary32 there, which can lie outside the limit. For f64 this holds the
    output at most one binary32 unit inside a limit that binary32 cannot hold exactly."""
    return TYPES[bits](limit(u_min, 32, False)), TYPES[bits](limit(u_max, 32, True))


def limit_offset(u_min: float, u_max: float) -> float:
    """How far (V) the float C's limits lie inside the given ones, at most: for the
    per-step bounds of the law checks, where the C and the law clamp."""
    lo, hi = limits(u_min, u_max, 64)
    return max(float(lo) - u_min, u_max - float(hi))


def limit(value: float, bits: int, upper: bool):
    """An output limit as the C's literal holds it: the binary``bits`` nearest to ``value``
    on the inside (at most an upper limit, at least a lower one), so that the clamped
    output never lies outside the limit the user gave."""
    v = number(value, bits)
    t = TYPES[bits]
    exact = Fraction(value)
    if upper and Fraction(float(v)) > exact:
        v = np.nextafter(v, t(-np.inf))
    elif not upper and Fraction(float(v)) < exact:
        v = np.nextafter(v, t(np.inf))
    return t(v)


def bound_at_least(value: float, bits: int):
    """A non-negative bound as the float C's literal holds it: the smallest binary32 not below
    ``value``, as a binary``bits``. Rounded up, so that the bound never shrinks (the float
    twin of the fixed plan's ceil); a binary32 value, so that it is exact in every C float
    type and the literal means the same where ``double`` has 32 bits (AVR, STM8) as on the
    host. For the float step's anti-windup bound eps_max."""
    return TYPES[bits](limit(value, 32, False))


def c_finite(v) -> bool:
    """The float C's test ``(v - v) == 0``: false exactly for NaN and +-inf (the emulations'
    rule for the non-finite inputs the templates hold on). ``math.isfinite`` answers the same
    for every float (a binary32 converts to a double exactly, inf and NaN as themselves) without
    the errstate context ``v - v`` of an inf needs, which cost 2 us a call in the emulations."""
    return math.isfinite(v)


def init_inputs(t, x0, u0, u_min, u_max):
    """``init``'s inputs as the float templates take them, in the C type ``t``: a non-finite
    x0 or u0 is 0, and u0 is clamped into [u_min, u_max] (the literals)."""
    x0, u0 = t(x0), t(u0)
    if not c_finite(x0):
        x0 = t(0.0)
    if not c_finite(u0):
        u0 = t(0.0)
    if u0 > u_max:
        u0 = u_max
    elif u0 < u_min:
        u0 = u_min
    return x0, u0
