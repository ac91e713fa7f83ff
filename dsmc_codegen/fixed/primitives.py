"""Integer-only Python twins of the C fixed-point primitives in ``c_runtime/dsmc_fixed.h``.

Every function here has the name, the arguments and the contract text (docstring) of
its C twin, and returns exactly what the C returns for every valid input; the tests
(tests/test_primitives.py) prove it, exhaustively where the operand space allows. The
twins are written from the mathematical definition (Python's ``>>`` is a floor shift on
unbounded ints), not by transcribing the C, so the two are independent witnesses.

Plain Python ints only: no float, no ``round()``. Preconditions (operand ranges, shift
counts, ``lo <= hi``) are checked with ``assert``, so misuse fails in tests; they cost
nothing under ``python -O``. Arguments must be ``int`` (not numpy integers, whose
arithmetic wraps silently).

``PRIMITIVES`` maps each name to ``Primitive(py, c_signature, shift_range)``: the twin,
the C prototype exactly as the header declares it, and the inclusive range of the shift
count ``n`` (None if the function takes none). It is the one table the tests generate
their cffi declarations and C batch wrappers from.
"""

from __future__ import annotations

import re
from typing import Callable, NamedTuple

INT8_MIN, INT8_MAX = -(1 << 7), (1 << 7) - 1
INT16_MIN, INT16_MAX = -(1 << 15), (1 << 15) - 1
INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1
INT64_MIN, INT64_MAX = -(1 << 63), (1 << 63) - 1


def _is_i8(v) -> bool:
    return type(v) is int and INT8_MIN <= v <= INT8_MAX


def _is_i16(v) -> bool:
    return type(v) is int and INT16_MIN <= v <= INT16_MAX


def _is_i32(v) -> bool:
    return type(v) is int and INT32_MIN <= v <= INT32_MAX


def _is_i64(v) -> bool:
    return type(v) is int and INT64_MIN <= v <= INT64_MAX


def _is_count(n, lo: int, hi: int) -> bool:
    return type(n) is int and lo <= n <= hi


def dsmc_sat_i8(x):
    """Contract: x is any int32 value; returns x clamped into [INT8_MIN, INT8_MAX] = [-128, 127].
    Rounding: none; exact when x is in range.
    Scaling and overflow: the scaling of x is kept; a value outside the int8 range
    saturates to the nearer bound and never wraps.
    """
    assert _is_i32(x), x
    if x < INT8_MIN:
        return INT8_MIN
    if x > INT8_MAX:
        return INT8_MAX
    return x


def dsmc_sat_i16(x):
    """Contract: x is any int32 value; returns x clamped into [INT16_MIN, INT16_MAX] = [-32768, 32767].
    Rounding: none; exact when x is in range.
    Scaling and overflow: the scaling of x is kept; a value outside the int16 range
    saturates to the nearer bound and never wraps.
    """
    assert _is_i32(x), x
    if x < INT16_MIN:
        return INT16_MIN
    if x > INT16_MAX:
        return INT16_MAX
    return x


def dsmc_sat_i32(x):
    """Contract: x is any int64 value; returns x clamped into [INT32_MIN, INT32_MAX].
    Rounding: none; exact when x is in range.
    Scaling and overflow: the scaling of x is kept; a value outside the int32 range
    saturates to the nearer bound and never wraps.
    """
    assert _is_i64(x), x
    if x < INT32_MIN:
        return INT32_MIN
    if x > INT32_MAX:
        return INT32_MAX
    return x


def dsmc_clamp_i32(x, lo, hi):
    """Contract: precondition lo <= hi; returns lo if x < lo, hi if x > hi, else x.
    Rounding: none.
    Scaling and overflow: x, lo and hi share one scaling, which the result keeps;
    only comparisons, so nothing can overflow.
    """
    assert _is_i32(x) and _is_i32(lo) and _is_i32(hi) and lo <= hi, (x, lo, hi)
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


def dsmc_clamp_i64(x, lo, hi):
    """Contract: precondition lo <= hi; returns lo if x < lo, hi if x > hi, else x.
    Rounding: none.
    Scaling and overflow: x, lo and hi share one scaling, which the result keeps;
    only comparisons, so nothing can overflow.
    """
    assert _is_i64(x) and _is_i64(lo) and _is_i64(hi) and lo <= hi, (x, lo, hi)
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


def dsmc_add_sat_i16(a, b):
    """Contract: a and b are any int16 values; returns a + b clamped into [INT16_MIN, INT16_MAX].
    Rounding: none; exact when the sum is in range.
    Scaling and overflow: a and b must share one scaling, which the result keeps; the
    sum is formed exactly in int32 (both operands are cast first) and then saturated.
    """
    assert _is_i16(a) and _is_i16(b), (a, b)
    s = a + b
    return INT16_MIN if s < INT16_MIN else INT16_MAX if s > INT16_MAX else s


def dsmc_sub_sat_i16(a, b):
    """Contract: a and b are any int16 values; returns a - b clamped into [INT16_MIN, INT16_MAX].
    Rounding: none; exact when the difference is in range.
    Scaling and overflow: a and b must share one scaling, which the result keeps; the
    difference is formed exactly in int32 (both operands are cast first) and then saturated.
    """
    assert _is_i16(a) and _is_i16(b), (a, b)
    s = a - b
    return INT16_MIN if s < INT16_MIN else INT16_MAX if s > INT16_MAX else s


def dsmc_add_sat_i32(a, b):
    """Contract: a and b are any int32 values; returns a + b clamped into [INT32_MIN, INT32_MAX].
    Rounding: none; exact when the sum is in range.
    Scaling and overflow: a and b must share one scaling, which the result keeps;
    overflow is predicted on the operands (b > 0 and a > INT32_MAX - b, or b < 0 and
    a < INT32_MIN - b) before adding, so no 64-bit arithmetic is used and nothing wraps.
    """
    assert _is_i32(a) and _is_i32(b), (a, b)
    s = a + b
    return INT32_MIN if s < INT32_MIN else INT32_MAX if s > INT32_MAX else s


def dsmc_sub_sat_i32(a, b):
    """Contract: a and b are any int32 values; returns a - b clamped into [INT32_MIN, INT32_MAX].
    Rounding: none; exact when the difference is in range.
    Scaling and overflow: a and b must share one scaling, which the result keeps;
    overflow is predicted on the operands (b < 0 and a > INT32_MAX + b, or b > 0 and
    a < INT32_MIN + b) before subtracting, so no 64-bit arithmetic is used and nothing wraps.
    """
    assert _is_i32(a) and _is_i32(b), (a, b)
    s = a - b
    return INT32_MIN if s < INT32_MIN else INT32_MAX if s > INT32_MAX else s


def dsmc_add_sat_i64(a, b):
    """Contract: a and b are any int64 values; returns a + b clamped into [INT64_MIN, INT64_MAX].
    Rounding: none; exact when the sum is in range.
    Scaling and overflow: a and b must share one scaling, which the result keeps;
    overflow is predicted on the operands (b > 0 and a > INT64_MAX - b, or b < 0 and
    a < INT64_MIN - b) before adding, so no wider arithmetic is used and nothing wraps.
    """
    assert _is_i64(a) and _is_i64(b), (a, b)
    s = a + b
    return INT64_MIN if s < INT64_MIN else INT64_MAX if s > INT64_MAX else s


def dsmc_sub_sat_i64(a, b):
    """Contract: a and b are any int64 values; returns a - b clamped into [INT64_MIN, INT64_MAX].
    Rounding: none; exact when the difference is in range.
    Scaling and overflow: a and b must share one scaling, which the result keeps;
    overflow is predicted on the operands (b < 0 and a > INT64_MAX + b, or b > 0 and
    a < INT64_MIN + b) before subtracting, so no wider arithmetic is used and nothing wraps.
    """
    assert _is_i64(a) and _is_i64(b), (a, b)
    s = a - b
    return INT64_MIN if s < INT64_MIN else INT64_MAX if s > INT64_MAX else s


def dsmc_mul_i8_i8(a, b):
    """Contract: a and b are any int8 values; returns the exact product a * b, in [-16256, 16384].
    Rounding: none (exact).
    Scaling and overflow: a Qm.x operand times a Qk.y operand gives x + y fraction bits;
    both operands are cast to int16_t first and the product fits in 16 bits, so it cannot
    overflow whatever the width of int (at least 16 bits).
    """
    assert _is_i8(a) and _is_i8(b), (a, b)
    return a * b


def dsmc_mul_i16_i16(a, b):
    """Contract: a and b are any int16 values; returns the exact product a * b, in [-2^30 + 2^15, 2^30].
    Rounding: none (exact).
    Scaling and overflow: a Qm.x operand times a Qk.y operand gives x + y fraction bits;
    both operands are cast to int32_t before multiplying, so the product cannot overflow,
    not even where int is 16 bits.
    """
    assert _is_i16(a) and _is_i16(b), (a, b)
    return a * b


def dsmc_mul_i32_i32(a, b):
    """Contract: a and b are any int32 values; returns the exact product a * b, in [-2^62 + 2^31, 2^62].
    Rounding: none (exact).
    Scaling and overflow: a Qm.x operand times a Qk.y operand gives x + y fraction bits;
    both operands are cast to int64_t before multiplying, so the product cannot overflow.
    """
    assert _is_i32(a) and _is_i32(b), (a, b)
    return a * b


def dsmc_mul_i32_i16(a, b):
    """Contract: a is any int32 value and b any int16 value; returns the exact product a * b,
    in [-2^46 + 2^15, 2^46] (48 bits).
    Rounding: none (exact).
    Scaling and overflow: a Qm.x operand times a Qk.y operand gives x + y fraction bits;
    both operands are cast to int64_t before multiplying, so the product cannot overflow.
    On 8-bit cores prefer dsmc_mul_i32_i16_shr_nearest or _floor, which avoid 64-bit arithmetic.
    """
    assert _is_i32(a) and _is_i16(b), (a, b)
    return a * b


def dsmc_shr_floor_i32(x, n):
    """Contract: x is any int32 value; precondition 0 <= n <= 31; returns floor(x / 2^n).
    Rounding: floor (toward minus infinity); n = 0 returns x.
    Scaling and overflow: removes n fraction bits; the magnitude only shrinks, so it
    cannot overflow. No negative value is shifted: a negative x as ~(~x >> n), which
    32-bit compilers turn into one arithmetic shift; with DSMC_SHIFT_BY_WORDS x goes to
    offset binary, (uint32_t)x ^ 2^31 = x + 2^31 in [0, 2^32), is shifted as unsigned
    (by words) and 2^(31 - n) is taken off again -- every intermediate in range.
    """
    assert _is_i32(x) and _is_count(n, 0, 31), (x, n)
    return x >> n


def dsmc_shr_nearest_i32(x, n):
    """Contract: x is any int32 value; precondition 0 <= n <= 31; returns floor(x / 2^n + 1/2).
    Rounding: to nearest, ties toward plus infinity (round half up); n = 0 returns x.
    Scaling and overflow: removes n fraction bits; cannot overflow, since for n >= 1 the
    rounding bit (bit n - 1 of x, read through the well-defined conversion to uint32_t) is
    added to floor(x / 2^n), which is at most INT32_MAX / 2. With DSMC_SHIFT_BY_WORDS the
    half is added in offset binary instead (one shift, not two); where that sum would
    pass 2^32, x >= 2^31 - 2^(n-1) and the result is 2^(31 - n), returned directly.
    """
    assert _is_i32(x) and _is_count(n, 0, 31), (x, n)
    return (x + (1 << n >> 1)) >> n


def dsmc_shr_floor_i64(x, n):
    """Contract: x is any int64 value; precondition 0 <= n <= 63; returns floor(x / 2^n).
    Rounding: floor (toward minus infinity); n = 0 returns x.
    Scaling and overflow: removes n fraction bits; the magnitude only shrinks, so it
    cannot overflow; a negative x is shifted as ~(~x >> n), never as a negative value.
    """
    assert _is_i64(x) and _is_count(n, 0, 63), (x, n)
    return x >> n


def dsmc_shr_nearest_i64(x, n):
    """Contract: x is any int64 value; precondition 0 <= n <= 63; returns floor(x / 2^n + 1/2).
    Rounding: to nearest, ties toward plus infinity (round half up); n = 0 returns x.
    Scaling and overflow: removes n fraction bits; cannot overflow, since for n >= 1 the
    rounding bit (bit n - 1 of x, read through the well-defined conversion to uint64_t) is
    added to floor(x / 2^n), which is at most INT64_MAX / 2.
    """
    assert _is_i64(x) and _is_count(n, 0, 63), (x, n)
    return (x + (1 << n >> 1)) >> n


def dsmc_shr_nearest_sat_i8(x, n):
    """Contract: x is any int32 value; precondition 0 <= n <= 31; returns
    floor(x / 2^n + 1/2) clamped into [INT8_MIN, INT8_MAX].
    Rounding: to nearest, ties toward plus infinity (round half up), then saturation.
    Scaling and overflow: removes n fraction bits and narrows to 8 bits; the rounding
    cannot overflow (see dsmc_shr_nearest_i32) and an out-of-range result saturates.
    """
    assert _is_i32(x) and _is_count(n, 0, 31), (x, n)
    s = (x + (1 << n >> 1)) >> n
    return INT8_MIN if s < INT8_MIN else INT8_MAX if s > INT8_MAX else s


def dsmc_shr_floor_sat_i8(x, n):
    """Contract: x is any int32 value; precondition 0 <= n <= 31; returns
    floor(x / 2^n) clamped into [INT8_MIN, INT8_MAX].
    Rounding: floor (toward minus infinity), then saturation.
    Scaling and overflow: removes n fraction bits and narrows to 8 bits; the shift
    cannot overflow and an out-of-range result saturates.
    """
    assert _is_i32(x) and _is_count(n, 0, 31), (x, n)
    s = x >> n
    return INT8_MIN if s < INT8_MIN else INT8_MAX if s > INT8_MAX else s


def dsmc_shr_nearest_sat_i16(x, n):
    """Contract: x is any int32 value; precondition 0 <= n <= 31; returns
    floor(x / 2^n + 1/2) clamped into [INT16_MIN, INT16_MAX].
    Rounding: to nearest, ties toward plus infinity (round half up), then saturation.
    Scaling and overflow: removes n fraction bits and narrows to 16 bits (e.g. a q30
    accumulator to a q15 output with n = 15); the rounding cannot overflow (see
    dsmc_shr_nearest_i32) and an out-of-range result saturates.
    """
    assert _is_i32(x) and _is_count(n, 0, 31), (x, n)
    s = (x + (1 << n >> 1)) >> n
    return INT16_MIN if s < INT16_MIN else INT16_MAX if s > INT16_MAX else s


def dsmc_shr_floor_sat_i16(x, n):
    """Contract: x is any int32 value; precondition 0 <= n <= 31; returns
    floor(x / 2^n) clamped into [INT16_MIN, INT16_MAX].
    Rounding: floor (toward minus infinity), then saturation.
    Scaling and overflow: removes n fraction bits and narrows to 16 bits; the shift
    cannot overflow and an out-of-range result saturates.
    """
    assert _is_i32(x) and _is_count(n, 0, 31), (x, n)
    s = x >> n
    return INT16_MIN if s < INT16_MIN else INT16_MAX if s > INT16_MAX else s


def dsmc_shr_nearest_sat_i32(x, n):
    """Contract: x is any int64 value; precondition 0 <= n <= 63; returns
    floor(x / 2^n + 1/2) clamped into [INT32_MIN, INT32_MAX].
    Rounding: to nearest, ties toward plus infinity (round half up), then saturation.
    Scaling and overflow: removes n fraction bits and narrows to 32 bits; the rounding
    cannot overflow (see dsmc_shr_nearest_i64) and an out-of-range result saturates.
    """
    assert _is_i64(x) and _is_count(n, 0, 63), (x, n)
    s = (x + (1 << n >> 1)) >> n
    return INT32_MIN if s < INT32_MIN else INT32_MAX if s > INT32_MAX else s


def dsmc_shr_floor_sat_i32(x, n):
    """Contract: x is any int64 value; precondition 0 <= n <= 63; returns
    floor(x / 2^n) clamped into [INT32_MIN, INT32_MAX].
    Rounding: floor (toward minus infinity), then saturation.
    Scaling and overflow: removes n fraction bits and narrows to 32 bits; the shift
    cannot overflow and an out-of-range result saturates.
    """
    assert _is_i64(x) and _is_count(n, 0, 63), (x, n)
    s = x >> n
    return INT32_MIN if s < INT32_MIN else INT32_MAX if s > INT32_MAX else s


def dsmc_shl_sat_i32(x, n):
    """Contract: x is any int32 value; precondition 0 <= n <= 31; returns x * 2^n clamped
    into [INT32_MIN, INT32_MAX].
    Rounding: none; exact when the result is in range.
    Scaling and overflow: adds n fraction bits; x is compared with the bounds
    INT32_MAX >> n = 2^(31-n) - 1 and -2^(31-n) first, so the product is formed only when
    it fits, by multiplication by 2^n: a negative value is never shifted left.
    """
    assert _is_i32(x) and _is_count(n, 0, 31), (x, n)
    s = x << n
    return INT32_MIN if s < INT32_MIN else INT32_MAX if s > INT32_MAX else s


def dsmc_mulsr_nearest_i16(a, b, n):
    """Contract: a and b are any int16 values; precondition 0 <= n <= 31; returns
    floor(a * b / 2^n + 1/2), i.e. dsmc_shr_nearest_i32(dsmc_mul_i16_i16(a, b), n).
    Rounding: to nearest, ties toward plus infinity (round half up).
    Scaling and overflow: the result has x + y - n fraction bits; no saturation is needed,
    since the exact product has magnitude at most 2^30 (n = 0 returns it) and rounding it
    right by n >= 1 gives magnitude at most 2^29 + 1. To narrow to int16 use
    dsmc_shr_nearest_sat_i16 on the product.
    """
    assert _is_i16(a) and _is_i16(b) and _is_count(n, 0, 31), (a, b, n)
    return (a * b + (1 << n >> 1)) >> n


def dsmc_mulsr_floor_i16(a, b, n):
    """Contract: a and b are any int16 values; precondition 0 <= n <= 31; returns
    floor(a * b / 2^n), i.e. dsmc_shr_floor_i32(dsmc_mul_i16_i16(a, b), n).
    Rounding: floor (toward minus infinity).
    Scaling and overflow: the result has x + y - n fraction bits; no saturation is needed,
    since the exact product has magnitude at most 2^30 and a floor shift only shrinks it.
    To narrow to int16 use dsmc_shr_floor_sat_i16 on the product.
    """
    assert _is_i16(a) and _is_i16(b) and _is_count(n, 0, 31), (a, b, n)
    return (a * b) >> n


def dsmc_mulsr_nearest_i32(a, b, n):
    """Contract: a and b are any int32 values; precondition 0 <= n <= 63; returns
    floor(a * b / 2^n + 1/2), i.e. dsmc_shr_nearest_i64(dsmc_mul_i32_i32(a, b), n).
    Rounding: to nearest, ties toward plus infinity (round half up).
    Scaling and overflow: the result has x + y - n fraction bits; no saturation is needed,
    since the exact product has magnitude at most 2^62 (n = 0 returns it) and rounding it
    right by n >= 1 gives magnitude at most 2^61 + 1. To narrow to int32 use
    dsmc_shr_nearest_sat_i32 on the product.
    """
    assert _is_i32(a) and _is_i32(b) and _is_count(n, 0, 63), (a, b, n)
    return (a * b + (1 << n >> 1)) >> n


def dsmc_mulsr_floor_i32(a, b, n):
    """Contract: a and b are any int32 values; precondition 0 <= n <= 63; returns
    floor(a * b / 2^n), i.e. dsmc_shr_floor_i64(dsmc_mul_i32_i32(a, b), n).
    Rounding: floor (toward minus infinity).
    Scaling and overflow: the result has x + y - n fraction bits; no saturation is needed,
    since the exact product has magnitude at most 2^62 and a floor shift only shrinks it.
    To narrow to int32 use dsmc_shr_floor_sat_i32 on the product.
    """
    assert _is_i32(a) and _is_i32(b) and _is_count(n, 0, 63), (a, b, n)
    return (a * b) >> n


def dsmc_mul_i32_i16_shr_floor(a, b, n):
    """Contract: a is any int32 value and b any int16 value; precondition 16 <= n <= 47;
    returns floor(a * b / 2^n), the exact 48-bit product shifted right by n. The result
    always fits in int32 (its magnitude is at most 2^30), so there is no saturation.
    Rounding: floor (toward minus infinity).
    Scaling and overflow: the result has x + y - n fraction bits; it is computed without
    64-bit arithmetic by splitting a = ah * 2^16 + al with ah = floor(a / 2^16) in int16 and
    al in [0, 65535]: ah * b and al * b are exact 16x16 to 32-bit products (each of
    magnitude below 2^31), and floor(a * b / 2^16) = ah * b + floor(al * b / 2^16) has
    magnitude at most 2^30, so no intermediate can overflow.
    """
    assert _is_i32(a) and _is_i16(b) and _is_count(n, 16, 47), (a, b, n)
    return (a * b) >> n


def dsmc_mul_i32_i16_shr_nearest(a, b, n):
    """Contract: a is any int32 value and b any int16 value; precondition 16 <= n <= 47;
    returns floor(a * b / 2^n + 1/2), the exact 48-bit product shifted right by n. The
    result always fits in int32 (its magnitude is at most 2^30), so there is no saturation.
    Rounding: to nearest, ties toward plus infinity (round half up).
    Scaling and overflow: the result has x + y - n fraction bits; it is computed without
    64-bit arithmetic by splitting a = ah * 2^16 + al with ah = floor(a / 2^16) in int16 and
    al in [0, 65535]: ah * b and al * b are exact 16x16 to 32-bit products (each of
    magnitude below 2^31), and floor(a * b / 2^16) = ah * b + floor(al * b / 2^16) has
    magnitude at most 2^30, so no intermediate can overflow.
    """
    assert _is_i32(a) and _is_i16(b) and _is_count(n, 16, 47), (a, b, n)
    return (a * b + (1 << n >> 1)) >> n



# ------------------------------------------------- step operations (proved ranges)


def dsmc_wsub_i8(a, b):
    """Contract: a and b are any int8 values; returns a - b exactly, as int32.
    Rounding: none.
    Scaling and overflow: the difference of two values of one format keeps the format;
    its magnitude is at most 255, so widening before subtracting makes it exact."""
    assert _is_i8(a) and _is_i8(b)
    return a - b


def dsmc_wsub_i16(a, b):
    """Contract: a and b are any int16 values; returns a - b exactly, as int32.
    Rounding: none.
    Scaling and overflow: the difference of two values of one format keeps the format;
    its magnitude is at most 65535, so widening before subtracting makes it exact."""
    assert _is_i16(a) and _is_i16(b)
    return a - b


def dsmc_wsub_i32(a, b):
    """Contract: a and b are any int32 values; returns a - b exactly, as int64.
    Rounding: none.
    Scaling and overflow: the difference of two values of one format keeps the format;
    its magnitude is below 2^32, so widening before subtracting makes it exact."""
    assert _is_i32(a) and _is_i32(b)
    return a - b


def dsmc_add_i32(a, b):
    """Contract: a and b are int32 values whose sum fits in int32 (precondition); returns a + b.
    Rounding: none.
    Scaling and overflow: both operands must share one format; the generator proves the
    precondition, so this add needs no saturation logic (dsmc_add_sat_i32 where it cannot)."""
    assert _is_i32(a) and _is_i32(b) and _is_i32(a + b)
    return a + b


def dsmc_add_i64(a, b):
    """Contract: a and b are int64 values whose sum fits in int64 (precondition); returns a + b.
    Rounding: none.
    Scaling and overflow: both operands must share one format; the generator proves the
    precondition, so this add needs no saturation logic (dsmc_add_sat_i64 where it cannot)."""
    assert _is_i64(a) and _is_i64(b) and _is_i64(a + b)
    return a + b


def dsmc_mul_fit_i32_i16(a, b):
    """Contract: a is an int32 value and b an int16 value whose product fits in int32
    (precondition); returns a * b exactly.
    Rounding: none.
    Scaling and overflow: a Qm.x operand times a Qk.y operand gives x + y fraction bits;
    b is widened to int32 before multiplying (int may be 16 bits) and the generator proves
    |a| * |b| <= INT32_MAX, which lets a 17-bit difference meet a 16-bit mantissa in
    32 bits on any target."""
    assert _is_i32(a) and _is_i16(b) and abs(a) * abs(b) <= INT32_MAX
    return a * b


def dsmc_mul_fit_i64_i32(a, b):
    """Contract: a is an int64 value and b an int32 value whose product fits in int64
    (precondition); returns a * b exactly.
    Rounding: none.
    Scaling and overflow: a Qm.x operand times a Qk.y operand gives x + y fraction bits;
    b is widened to int64 before multiplying and the generator proves
    |a| * |b| <= INT64_MAX (33-bit differences of 32-bit words times 31-bit mantissas)."""
    assert _is_i64(a) and _is_i32(b) and abs(a) * abs(b) <= INT64_MAX
    return a * b


def _clamp(v, lo, hi):
    return lo if v < lo else hi if v > hi else v


def dsmc_shr_nearest_sat_i16_i64(x, n):
    """Contract: x is any int64 value; precondition 0 <= n <= 63; returns
    floor(x / 2^n + 1/2) clamped into [INT16_MIN, INT16_MAX].
    Rounding: to nearest, ties toward plus infinity (round half up), then saturation.
    Scaling and overflow: removes n fraction bits and narrows a 64-bit accumulator to 16
    bits; the rounding cannot overflow (see dsmc_shr_nearest_i64) and an out-of-range
    result saturates."""
    assert _is_i64(x) and _is_count(n, 0, 63)
    return _clamp((x + (1 << n >> 1)) >> n, INT16_MIN, INT16_MAX)


def dsmc_shr_floor_sat_i16_i64(x, n):
    """Contract: x is any int64 value; precondition 0 <= n <= 63; returns
    floor(x / 2^n) clamped into [INT16_MIN, INT16_MAX].
    Rounding: floor (toward minus infinity), then saturation.
    Scaling and overflow: removes n fraction bits and narrows a 64-bit accumulator to 16
    bits; an out-of-range result saturates."""
    assert _is_i64(x) and _is_count(n, 0, 63)
    return _clamp(x >> n, INT16_MIN, INT16_MAX)


def dsmc_shr_nearest_sat_i8_i64(x, n):
    """Contract: x is any int64 value; precondition 0 <= n <= 63; returns
    floor(x / 2^n + 1/2) clamped into [INT8_MIN, INT8_MAX].
    Rounding: to nearest, ties toward plus infinity (round half up), then saturation.
    Scaling and overflow: removes n fraction bits and narrows a 64-bit accumulator to 8
    bits; the rounding cannot overflow (see dsmc_shr_nearest_i64) and an out-of-range
    result saturates."""
    assert _is_i64(x) and _is_count(n, 0, 63)
    return _clamp((x + (1 << n >> 1)) >> n, INT8_MIN, INT8_MAX)


def dsmc_shr_floor_sat_i8_i64(x, n):
    """Contract: x is any int64 value; precondition 0 <= n <= 63; returns
    floor(x / 2^n) clamped into [INT8_MIN, INT8_MAX].
    Rounding: floor (toward minus infinity), then saturation.
    Scaling and overflow: removes n fraction bits and narrows a 64-bit accumulator to 8
    bits; an out-of-range result saturates."""
    assert _is_i64(x) and _is_count(n, 0, 63)
    return _clamp(x >> n, INT8_MIN, INT8_MAX)


def dsmc_shl_sat_i64(x, n):
    """Contract: x is any int64 value; precondition 0 <= n <= 63; returns x * 2^n clamped
    into [INT64_MIN, INT64_MAX].
    Rounding: none; exact when the result is in range.
    Scaling and overflow: adds n fraction bits; x is compared with the bounds
    INT64_MAX >> n and -(INT64_MAX >> n) - 1 first, so the product is formed only when it
    fits, by multiplication by 2^n: a negative value is never shifted left."""
    assert _is_i64(x) and _is_count(n, 0, 63)
    return _clamp(x * (1 << n), INT64_MIN, INT64_MAX)


class Primitive(NamedTuple):
    py: Callable[..., int]
    c_signature: str  # the prototype as dsmc_fixed.h declares it, without "static inline"
    shift_range: tuple[int, int] | None  # inclusive range of the shift count n, if any


PRIMITIVES: dict[str, Primitive] = {
    "dsmc_sat_i8": Primitive(dsmc_sat_i8, "int8_t dsmc_sat_i8(int32_t x)", None),
    "dsmc_sat_i16": Primitive(dsmc_sat_i16, "int16_t dsmc_sat_i16(int32_t x)", None),
    "dsmc_sat_i32": Primitive(dsmc_sat_i32, "int32_t dsmc_sat_i32(int64_t x)", None),
    "dsmc_clamp_i32": Primitive(dsmc_clamp_i32, "int32_t dsmc_clamp_i32(int32_t x, int32_t lo, int32_t hi)", None),
    "dsmc_clamp_i64": Primitive(dsmc_clamp_i64, "int64_t dsmc_clamp_i64(int64_t x, int64_t lo, int64_t hi)", None),
    "dsmc_add_sat_i16": Primitive(dsmc_add_sat_i16, "int16_t dsmc_add_sat_i16(int16_t a, int16_t b)", None),
    "dsmc_sub_sat_i16": Primitive(dsmc_sub_sat_i16, "int16_t dsmc_sub_sat_i16(int16_t a, int16_t b)", None),
    "dsmc_add_sat_i32": Primitive(dsmc_add_sat_i32, "int32_t dsmc_add_sat_i32(int32_t a, int32_t b)", None),
    "dsmc_sub_sat_i32": Primitive(dsmc_sub_sat_i32, "int32_t dsmc_sub_sat_i32(int32_t a, int32_t b)", None),
    "dsmc_add_sat_i64": Primitive(dsmc_add_sat_i64, "int64_t dsmc_add_sat_i64(int64_t a, int64_t b)", None),
    "dsmc_sub_sat_i64": Primitive(dsmc_sub_sat_i64, "int64_t dsmc_sub_sat_i64(int64_t a, int64_t b)", None),
    "dsmc_mul_i8_i8": Primitive(dsmc_mul_i8_i8, "int16_t dsmc_mul_i8_i8(int8_t a, int8_t b)", None),
    "dsmc_mul_i16_i16": Primitive(dsmc_mul_i16_i16, "int32_t dsmc_mul_i16_i16(int16_t a, int16_t b)", None),
    "dsmc_mul_i32_i32": Primitive(dsmc_mul_i32_i32, "int64_t dsmc_mul_i32_i32(int32_t a, int32_t b)", None),
    "dsmc_mul_i32_i16": Primitive(dsmc_mul_i32_i16, "int64_t dsmc_mul_i32_i16(int32_t a, int16_t b)", None),
    "dsmc_shr_floor_i32": Primitive(dsmc_shr_floor_i32, "int32_t dsmc_shr_floor_i32(int32_t x, unsigned n)", (0, 31)),
    "dsmc_shr_nearest_i32": Primitive(dsmc_shr_nearest_i32, "int32_t dsmc_shr_nearest_i32(int32_t x, unsigned n)", (0, 31)),
    "dsmc_shr_floor_i64": Primitive(dsmc_shr_floor_i64, "int64_t dsmc_shr_floor_i64(int64_t x, unsigned n)", (0, 63)),
    "dsmc_shr_nearest_i64": Primitive(dsmc_shr_nearest_i64, "int64_t dsmc_shr_nearest_i64(int64_t x, unsigned n)", (0, 63)),
    "dsmc_shr_nearest_sat_i8": Primitive(dsmc_shr_nearest_sat_i8, "int8_t dsmc_shr_nearest_sat_i8(int32_t x, unsigned n)", (0, 31)),
    "dsmc_shr_floor_sat_i8": Primitive(dsmc_shr_floor_sat_i8, "int8_t dsmc_shr_floor_sat_i8(int32_t x, unsigned n)", (0, 31)),
    "dsmc_shr_nearest_sat_i16": Primitive(dsmc_shr_nearest_sat_i16, "int16_t dsmc_shr_nearest_sat_i16(int32_t x, unsigned n)", (0, 31)),
    "dsmc_shr_floor_sat_i16": Primitive(dsmc_shr_floor_sat_i16, "int16_t dsmc_shr_floor_sat_i16(int32_t x, unsigned n)", (0, 31)),
    "dsmc_shr_nearest_sat_i32": Primitive(dsmc_shr_nearest_sat_i32, "int32_t dsmc_shr_nearest_sat_i32(int64_t x, unsigned n)", (0, 63)),
    "dsmc_shr_floor_sat_i32": Primitive(dsmc_shr_floor_sat_i32, "int32_t dsmc_shr_floor_sat_i32(int64_t x, unsigned n)", (0, 63)),
    "dsmc_shl_sat_i32": Primitive(dsmc_shl_sat_i32, "int32_t dsmc_shl_sat_i32(int32_t x, unsigned n)", (0, 31)),
    "dsmc_mulsr_nearest_i16": Primitive(dsmc_mulsr_nearest_i16, "int32_t dsmc_mulsr_nearest_i16(int16_t a, int16_t b, unsigned n)", (0, 31)),
    "dsmc_mulsr_floor_i16": Primitive(dsmc_mulsr_floor_i16, "int32_t dsmc_mulsr_floor_i16(int16_t a, int16_t b, unsigned n)", (0, 31)),
    "dsmc_mulsr_nearest_i32": Primitive(dsmc_mulsr_nearest_i32, "int64_t dsmc_mulsr_nearest_i32(int32_t a, int32_t b, unsigned n)", (0, 63)),
    "dsmc_mulsr_floor_i32": Primitive(dsmc_mulsr_floor_i32, "int64_t dsmc_mulsr_floor_i32(int32_t a, int32_t b, unsigned n)", (0, 63)),
    "dsmc_mul_i32_i16_shr_floor": Primitive(dsmc_mul_i32_i16_shr_floor, "int32_t dsmc_mul_i32_i16_shr_floor(int32_t a, int16_t b, unsigned n)", (16, 47)),
    "dsmc_mul_i32_i16_shr_nearest": Primitive(dsmc_mul_i32_i16_shr_nearest, "int32_t dsmc_mul_i32_i16_shr_nearest(int32_t a, int16_t b, unsigned n)", (16, 47)),
    "dsmc_wsub_i8": Primitive(dsmc_wsub_i8, "int32_t dsmc_wsub_i8(int8_t a, int8_t b)", None),
    "dsmc_wsub_i16": Primitive(dsmc_wsub_i16, "int32_t dsmc_wsub_i16(int16_t a, int16_t b)", None),
    "dsmc_wsub_i32": Primitive(dsmc_wsub_i32, "int64_t dsmc_wsub_i32(int32_t a, int32_t b)", None),
    "dsmc_add_i32": Primitive(dsmc_add_i32, "int32_t dsmc_add_i32(int32_t a, int32_t b)", None),
    "dsmc_add_i64": Primitive(dsmc_add_i64, "int64_t dsmc_add_i64(int64_t a, int64_t b)", None),
    "dsmc_mul_fit_i32_i16": Primitive(dsmc_mul_fit_i32_i16, "int32_t dsmc_mul_fit_i32_i16(int32_t a, int16_t b)", None),
    "dsmc_mul_fit_i64_i32": Primitive(dsmc_mul_fit_i64_i32, "int64_t dsmc_mul_fit_i64_i32(int64_t a, int32_t b)", None),
    "dsmc_shr_nearest_sat_i16_i64": Primitive(dsmc_shr_nearest_sat_i16_i64, "int16_t dsmc_shr_nearest_sat_i16_i64(int64_t x, unsigned n)", (0, 63)),
    "dsmc_shr_floor_sat_i16_i64": Primitive(dsmc_shr_floor_sat_i16_i64, "int16_t dsmc_shr_floor_sat_i16_i64(int64_t x, unsigned n)", (0, 63)),
    "dsmc_shr_nearest_sat_i8_i64": Primitive(dsmc_shr_nearest_sat_i8_i64, "int8_t dsmc_shr_nearest_sat_i8_i64(int64_t x, unsigned n)", (0, 63)),
    "dsmc_shr_floor_sat_i8_i64": Primitive(dsmc_shr_floor_sat_i8_i64, "int8_t dsmc_shr_floor_sat_i8_i64(int64_t x, unsigned n)", (0, 63)),
    "dsmc_shl_sat_i64": Primitive(dsmc_shl_sat_i64, "int64_t dsmc_shl_sat_i64(int64_t x, unsigned n)", (0, 63)),
}

C_INT_RANGE = {"int8_t": (INT8_MIN, INT8_MAX), "int16_t": (INT16_MIN, INT16_MAX),
               "int32_t": (INT32_MIN, INT32_MAX), "int64_t": (INT64_MIN, INT64_MAX)}

_SIG_RE = re.compile(r"^(\w+) (\w+)\((.*)\)$")


def parse_signature(c_signature: str) -> tuple[str, str, list[tuple[str, str]]]:
    """``"int32_t f(int32_t x, unsigned n)"`` -> ``("int32_t", "f", [("int32_t", "x"), ("unsigned", "n")])``."""
    m = _SIG_RE.match(c_signature)
    if m is None:
        raise ValueError(f"not a primitive signature: {c_signature!r}")
    params = [tuple(p.strip().rsplit(" ", 1)) for p in m.group(3).split(",")]
    return m.group(1), m.group(2), params  # type: ignore[return-value]


__all__ = ["INT8_MIN", "INT8_MAX", "INT16_MIN", "INT16_MAX", "INT32_MIN", "INT32_MAX", "INT64_MIN",
           "INT64_MAX", "PRIMITIVES", "Primitive", "C_INT_RANGE", "parse_signature", *PRIMITIVES]
