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

The twins come in families (saturate to width W, shift right with a rounding mode, ...).
One parametric definition per family makes every member from its widths and rounding
mode, and one contract template per family renders every member's docstring; the tests
check each prototype and contract comment of the header against this table, both ways.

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

UINT16_MAX, UINT32_MAX = (1 << 16) - 1, (1 << 32) - 1

# a width is an int for a signed type (16: int16_t), "u<bits>" for an unsigned one ("u32": uint32_t)
_RANGE = {8: (INT8_MIN, INT8_MAX), 16: (INT16_MIN, INT16_MAX), 32: (INT32_MIN, INT32_MAX), 64: (INT64_MIN, INT64_MAX),
          "u16": (0, UINT16_MAX), "u32": (0, UINT32_MAX)}


def _c(width: int | str) -> str:
    return "uint{}_t".format(width[1:]) if isinstance(width, str) else "int{}_t".format(width)


C_INT_RANGE = {_c(w): r for w, r in _RANGE.items()}


class Primitive(NamedTuple):
    py: Callable[..., int]
    c_signature: str  # the prototype as dsmc_fixed.h declares it, without "static inline"
    shift_range: tuple[int, int] | None  # inclusive range of the shift count n, if any


PRIMITIVES: dict[str, Primitive] = {}


class LaneSpec(NamedTuple):
    """What ``fixed.lanes`` needs to run a twin over arrays: the same precondition and value,
    written once for both (``pre`` and ``value`` take ints or int64 arrays alike)."""

    widths: tuple  # the width of each data argument, in order (the shift count n is not one)
    shift: tuple[int, int] | None
    pre: Callable[..., object] | None  # the precondition beyond the operand ranges, or None
    value: Callable[..., object]


# name -> LaneSpec, for every primitive of PRIMITIVES
LANE_SPECS: dict[str, LaneSpec] = {}


def _within(width: int | str, v):
    """v in the range of int<width>_t: a bool for an int, a bool array for an array."""
    lo, hi = _RANGE[width]
    return (v >= lo) & (v <= hi)


def _select(cond, a, b):
    """a where cond holds, else b: the conditional expression for a bool, and for an array
    of them (``fixed.lanes``) the same choice element by element, b + (a - b) [cond]."""
    if isinstance(cond, bool):
        return a if cond else b
    return b + (a - b) * cond


# The reference's helpers beside the twins, with the same names in ``fixed.lanes.Lanes``:
# a step written against either namespace runs on ints or on lanes.
within, select = _within, _select


def ints(v) -> int:
    """An input word as a plain int (a numpy integer's arithmetic would wrap)."""
    return int(v)


def _clamp(v, lo, hi):
    if isinstance(v, int):
        return lo if v < lo else hi if v > hi else v
    return clamp_array(v, lo, hi)  # an array (fixed.lanes): the same, element by element


def clamp_array(v, lo, hi):
    """The clamp of an array, element by element (exact: no arithmetic). ``fixed.lanes``,
    which may name numpy (this module does not), puts its ufuncs here in place of the
    method (maximum then minimum: 2 us on 17 lanes, where clip's Python-level checks of its
    bounds take 7)."""
    return v.clip(lo, hi)


def _sat_to(width: int, v: int) -> int:
    return _clamp(v, *_RANGE[width])


class _Rounding(NamedTuple):
    shr: Callable[[int, int], int]  # the quotient v / 2^n, rounded
    value: str  # the same as the contracts write it, of {v}
    text: str  # the contracts' name of the mode


def _shr_nearest(v, n: int):
    """floor(v / 2^n + 1/2): floor(v / 2^n) plus the bit below it, never forming v + 2^(n-1),
    so that over int64 lanes a v near the top of int64 cannot wrap (``fixed.lanes``)."""
    return v if n == 0 else (v >> n) + ((v >> (n - 1)) & 1)


_ROUNDING = {
    "floor": _Rounding(lambda v, n: v >> n, "floor({v} / 2^n)", "floor (toward minus infinity)"),
    "nearest": _Rounding(_shr_nearest, "floor({v} / 2^n + 1/2)", "to nearest, ties toward plus infinity (round half up)"),
}


def _define(twin: Callable[..., int], name: str, ret: int | str, args: list[tuple[int | str, str]], doc: str,
            shift: tuple[int, int] | None = None, *, value: Callable[..., object],
            pre: Callable[..., object] | None = None) -> None:
    """Register `twin` as the primitive and module attribute `name`, with the contract `doc`;
    its prototype is rendered from the widths of the result and of each data argument.
    `value` and `pre` are what `twin` computes and checks beyond its operand ranges, for
    ints and arrays alike (``LANE_SPECS``)."""
    twin.__name__ = twin.__qualname__ = name
    twin.__doc__ = doc
    params = ["{} {}".format(_c(w), p) for w, p in args] + (["unsigned n"] if shift else [])
    PRIMITIVES[name] = Primitive(twin, "{} {}({})".format(_c(ret), name, ", ".join(params)), shift)
    LANE_SPECS[name] = LaneSpec(tuple(w for w, _ in args), shift, pre, value)
    globals()[name] = twin


# ------------------------------------------------ the argument shapes: checks, then value
#
# Each twin asserts that every operand is an ``int`` (exactly: a numpy integer's arithmetic
# would wrap) inside its C type, with the bounds bound once per primitive and written out
# in the assert: a proof's scalar reference calls the twins tens of millions of times in a
# test run, and a helper call per operand was a third of a twin's cost.

def _x(name: str, ret: int, wx: int, doc: str, value: Callable[[int], int]) -> None:
    lo, hi = _RANGE[wx]

    def twin(x):
        assert type(x) is int and lo <= x <= hi, x
        return value(x)
    _define(twin, name, ret, [(wx, "x")], doc, value=value)


def _x_n(name: str, ret: int, wx: int, shift: tuple[int, int], doc: str, value: Callable[[int, int], int]) -> None:
    (lo, hi), (n_lo, n_hi) = _RANGE[wx], shift

    def twin(x, n):
        assert type(x) is int and lo <= x <= hi and type(n) is int and n_lo <= n <= n_hi, (x, n)
        return value(x, n)
    _define(twin, name, ret, [(wx, "x")], doc, shift, value=value)


def _a_b(name: str, ret: int, wa: int, wb: int, doc: str, value: Callable[[int, int], int],
         pre: Callable[[int, int], bool] | None = None) -> None:
    """`pre`: the precondition beyond the operand types (a sum or a product that must fit)."""
    (a_lo, a_hi), (b_lo, b_hi) = _RANGE[wa], _RANGE[wb]

    def twin(a, b):
        assert (type(a) is int and a_lo <= a <= a_hi and type(b) is int and b_lo <= b <= b_hi
                and (pre is None or pre(a, b))), (a, b)
        return value(a, b)
    _define(twin, name, ret, [(wa, "a"), (wb, "b")], doc, value=value, pre=pre)


def _a_b_n(name: str, ret: int, wa: int, wb: int, shift: tuple[int, int], doc: str,
           value: Callable[[int, int, int], int]) -> None:
    (a_lo, a_hi), (b_lo, b_hi), (n_lo, n_hi) = _RANGE[wa], _RANGE[wb], shift

    def twin(a, b, n):
        assert (type(a) is int and a_lo <= a <= a_hi and type(b) is int and b_lo <= b <= b_hi
                and type(n) is int and n_lo <= n <= n_hi), (a, b, n)
        return value(a, b, n)
    _define(twin, name, ret, [(wa, "a"), (wb, "b")], doc, shift, value=value)


# ------------------------------------------------------------ the families, one template each

_SAT = """Contract: x is any int{wx} value; returns x clamped into [INT{w}_MIN, INT{w}_MAX]{values}.
Rounding: none; exact when x is in range.
Scaling and overflow: the scaling of x is kept; a value outside the int{w} range
saturates to the nearer bound and never wraps."""


def _sat(w: int, wx: int) -> None:
    """Saturate an int<wx> to int<w>; the contract spells out the bounds of a narrow word."""
    lo, hi = _RANGE[w]
    values = " = [{}, {}]".format(lo, hi) if w < 32 else ""
    _x("dsmc_sat_i{}".format(w), w, wx, _SAT.format(w=w, wx=wx, values=values), lambda x: _clamp(x, lo, hi))


_CLAMP = """Contract: precondition lo <= hi; returns lo if x < lo, hi if x > hi, else x.
Rounding: none.
Scaling and overflow: x, lo and hi share one scaling, which the result keeps;
only comparisons, so nothing can overflow."""


def _clamp_i(w: int | str, doc: str = _CLAMP) -> None:
    w_lo, w_hi = _RANGE[w]

    def twin(x, lo, hi):
        assert (type(x) is int and type(lo) is int and type(hi) is int and w_lo <= lo <= hi <= w_hi
                and w_lo <= x <= w_hi), (x, lo, hi)
        return _clamp(x, lo, hi)
    _define(twin, "dsmc_clamp_{}".format(w if isinstance(w, str) else "i{}".format(w)), w,
            [(w, "x"), (w, "lo"), (w, "hi")], doc, value=_clamp, pre=lambda x, lo, hi: lo <= hi)


_ADD_SUB_SAT = """Contract: a and b are any int{w} values; returns a {op} b clamped into [INT{w}_MIN, INT{w}_MAX].
Rounding: none; exact when the {result} is in range.
Scaling and overflow: a and b must share one scaling, which the result keeps; {method}"""
_ADD_SUB_IN_INT32 = "the {result} is formed exactly in int32 (both operands are cast first) and then saturated."
_ADD_SUB_PREDICTED = """overflow is predicted on the operands (b {gt} 0 and a > INT{w}_MAX {inv} b, or b {lt} 0 and
a < INT{w}_MIN {inv} b) before {verb}, so no {wider} arithmetic is used and nothing wraps."""


def _add_sub_sat(w: int, sign: int) -> None:
    """a + b (sign 1) or a - b (sign -1), saturated; the C forms an int16 sum in int32 and
    predicts the overflow of a wider one."""
    op, result, verb, gt, lt, inv = (("+", "sum", "adding", ">", "<", "-") if sign > 0 else
                                     ("-", "difference", "subtracting", "<", ">", "+"))
    method = _ADD_SUB_IN_INT32 if w == 16 else _ADD_SUB_PREDICTED
    method = method.format(w=w, result=result, verb=verb, gt=gt, lt=lt, inv=inv,
                           wider="64-bit" if w == 32 else "wider")
    _a_b("dsmc_{}_sat_i{}".format("add" if sign > 0 else "sub", w), w, w, w,
         _ADD_SUB_SAT.format(w=w, op=op, result=result, method=method), lambda a, b: _sat_to(w, a + sign * b))


_MUL = """Contract: {operands}; returns the exact product a * b, in [{lo}, {hi}]{bits}.
Rounding: none (exact).
Scaling and overflow: a Qm.x operand times a Qk.y operand gives x + y fraction bits;
both operands are cast to int{wr}_t {cast}"""


def _mul(wa: int, wb: int, wr: int, note: str = "",
         cast: str = "before multiplying, so the product cannot overflow") -> None:
    """The exact product of an int<wa> and an int<wb> in int<wr>: in [-2^p + 2^q, 2^p] with
    p = wa + wb - 2 and q = min(wa, wb) - 1 (in decimal where the product is 16 bits)."""
    p, q = wa + wb - 2, min(wa, wb) - 1
    lo, hi = ((-(1 << p) + (1 << q), 1 << p) if wr == 16 else ("-2^{} + 2^{}".format(p, q), "2^{}".format(p)))
    bits = " ({} bits)".format(wa + wb) if wa + wb < wr else ""
    operands = ("a and b are any int{} values".format(wa) if wa == wb
                else "a is any int{} value and b any int{} value".format(wa, wb))
    doc = _MUL.format(operands=operands, lo=lo, hi=hi, bits=bits, wr=wr, cast=cast + note + ".")
    _a_b("dsmc_mul_i{}_i{}".format(wa, wb), wr, wa, wb, doc, lambda a, b: a * b)


_SHR = """Contract: x is any int{w} value; precondition 0 <= n <= {nmax}; returns {value}.
Rounding: {rounding}; n = 0 returns x.
Scaling and overflow: removes n fraction bits; {why}{note}"""
_SHR_WHY = {
    "floor": "the magnitude only shrinks, so it cannot overflow",
    "nearest": """cannot overflow, since for n >= 1 the rounding bit (bit n - 1 of x, read
through the well-defined conversion to uint{w}_t) is added to floor(x / 2^n), which is at most
INT{w}_MAX / 2.""",
}


def _shr(mode: str, w: int, note: str = "") -> None:
    """x / 2^n rounded by `mode`, in int<w>."""
    r, nmax = _ROUNDING[mode], w - 1
    doc = _SHR.format(w=w, nmax=nmax, value=r.value.format(v="x"), rounding=r.text,
                      why=_SHR_WHY[mode].format(w=w), note=note)
    _x_n("dsmc_shr_{}_i{}".format(mode, w), w, w, (0, nmax), doc, r.shr)


_SHR_SAT = """Contract: x is any int{wx} value; precondition 0 <= n <= {nmax}; returns
{value} clamped into [INT{w}_MIN, INT{w}_MAX].
Rounding: {rounding}, then saturation.
Scaling and overflow: removes n fraction bits and narrows {source}to {w} bits{example};
{why}an out-of-range result saturates."""
_SHR_SAT_WHY = {"floor": "the shift cannot overflow and ",
                "nearest": "the rounding cannot overflow (see dsmc_shr_nearest_i{wx}) and "}


def _shr_sat(mode: str, w: int, wx: int, example: str = "", why: str | None = None) -> None:
    """x / 2^n rounded by `mode`, then saturated from int<wx> to int<w>. A 64-bit source
    where 32 bits would do is named in the name (suffix _i64) and in the contract."""
    r, nmax = _ROUNDING[mode], wx - 1
    wide = wx == 64 and w < 32
    doc = _SHR_SAT.format(wx=wx, nmax=nmax, value=r.value.format(v="x"), w=w, rounding=r.text,
                          source="a {}-bit accumulator ".format(wx) if wide else "", example=example,
                          why=_SHR_SAT_WHY[mode].format(wx=wx) if why is None else why)
    name = "dsmc_shr_{}_sat_i{}{}".format(mode, w, "_i{}".format(wx) if wide else "")
    _x_n(name, w, wx, (0, nmax), doc, lambda x, n: _sat_to(w, r.shr(x, n)))


_SHL_SAT = """Contract: x is any int{w} value; precondition 0 <= n <= {nmax}; returns x * 2^n clamped
into [INT{w}_MIN, INT{w}_MAX].
Rounding: none; exact when the result is in range.
Scaling and overflow: adds n fraction bits; x is compared with the bounds
{bounds} first, so the product is formed only when it fits, by multiplication by 2^n: a
negative value is never shifted left."""


def _shl_sat(w: int, bounds: str) -> None:
    doc = _SHL_SAT.format(w=w, nmax=w - 1, bounds=bounds)
    _x_n("dsmc_shl_sat_i{}".format(w), w, w, (0, w - 1), doc, lambda x, n: _sat_to(w, x << n))


_MULSR = """Contract: a and b are any int{w} values; precondition 0 <= n <= {nmax}; returns
{value}, i.e. dsmc_shr_{mode}_i{wr}(dsmc_mul_i{w}_i{w}(a, b), n).
Rounding: {rounding}.
Scaling and overflow: the result has x + y - n fraction bits; no saturation is needed,
since the exact product has magnitude at most 2^{p}{bound}. To narrow to int{w} use
dsmc_shr_{mode}_sat_i{w} on the product."""
_MULSR_BOUND = {"floor": " and a floor shift only shrinks it",
                "nearest": " (n = 0 returns it) and rounding it right by n >= 1 gives magnitude at most 2^{p1} + 1"}


def _mul_shr(name: str, ret: int, wa: int, wb: int, shift: tuple[int, int], mode: str, doc: str) -> None:
    """a * b / 2^n rounded by `mode`: the exact product, shifted."""
    shr = _ROUNDING[mode].shr
    _a_b_n(name, ret, wa, wb, shift, doc, lambda a, b, n: shr(a * b, n))


def _mulsr(mode: str, w: int) -> None:
    r, wr, p = _ROUNDING[mode], 2 * w, 2 * w - 2
    doc = _MULSR.format(w=w, nmax=wr - 1, value=r.value.format(v="a * b"), mode=mode, wr=wr, rounding=r.text,
                        p=p, bound=_MULSR_BOUND[mode].format(p1=p - 1))
    _mul_shr("dsmc_mulsr_{}_i{}".format(mode, w), wr, w, w, (0, wr - 1), mode, doc)


_MUL_I32_I16_SHR = """Contract: a is any int32 value and b any int16 value; precondition 16 <= n <= 47;
returns {value}, the exact 48-bit product shifted right by n. The result always fits in int32
(its magnitude is at most 2^30), so there is no saturation.
Rounding: {rounding}.
Scaling and overflow: the result has x + y - n fraction bits; it is computed without 64-bit
arithmetic by splitting a = ah * 2^16 + al with ah = floor(a / 2^16) in int16 and al in [0, 65535]:
ah * b and al * b are exact 16x16 to 32-bit products (each of magnitude below 2^31), and
floor(a * b / 2^16) = ah * b + floor(al * b / 2^16) has magnitude at most 2^30, so no
intermediate can overflow."""


def _mul_i32_i16_shr(mode: str) -> None:
    r = _ROUNDING[mode]
    doc = _MUL_I32_I16_SHR.format(value=r.value.format(v="a * b"), rounding=r.text)
    _mul_shr("dsmc_mul_i32_i16_shr_{}".format(mode), 32, 32, 16, (16, 47), mode, doc)


_WSUB = """Contract: a and b are any int{w} values; returns a - b exactly, as int{wr}.
Rounding: none.
Scaling and overflow: the difference of two values of one format keeps the format;
its magnitude is {magnitude}, so widening before subtracting makes it exact."""


def _wsub(w: int, wr: int) -> None:
    magnitude = "at most {}".format((1 << w) - 1) if w < 32 else "below 2^{}".format(w)
    _a_b("dsmc_wsub_i{}".format(w), wr, w, w, _WSUB.format(w=w, wr=wr, magnitude=magnitude), lambda a, b: a - b)


_ADD = """Contract: a and b are int{w} values whose sum fits in int{w} (precondition); returns a + b.
Rounding: none.
Scaling and overflow: both operands must share one format; the generator proves the
precondition, so this add needs no saturation logic (dsmc_add_sat_i{w} where it cannot)."""


def _add(w: int) -> None:
    _a_b("dsmc_add_i{}".format(w), w, w, w, _ADD.format(w=w), lambda a, b: a + b, lambda a, b: _within(w, a + b))


_MUL_FIT = """Contract: a is an int{wa} value and b an int{wb} value whose product fits in int{wa}
(precondition); returns a * b exactly.
Rounding: none.
Scaling and overflow: a Qm.x operand times a Qk.y operand gives x + y fraction bits;
b is widened to int{wa} before multiplying{note} and the generator proves
|a| * |b| <= INT{wa}_MAX{why}."""


def _mul_fit(wa: int, wb: int, note: str, why: str) -> None:
    """a * b in int<wa>, with |a| * |b| <= INT<wa>_MAX as the precondition."""
    hi = _RANGE[wa][1]
    _a_b("dsmc_mul_fit_i{}_i{}".format(wa, wb), wa, wa, wb, _MUL_FIT.format(wa=wa, wb=wb, note=note, why=why),
         lambda a, b: a * b, lambda a, b: abs(a) * abs(b) <= hi)


# ------------------------------------------------------------ the members, in header order

for _w, _wx in ((8, 32), (16, 32), (32, 64)):
    _sat(_w, _wx)
_clamp_i(32)
_clamp_i(64)
for _w in (16, 32, 64):
    _add_sub_sat(_w, 1)
    _add_sub_sat(_w, -1)
_mul(8, 8, 16, cast="first and the product fits in 16 bits, so it cannot overflow whatever the width of int "
                    "(at least 16 bits)")
_mul(16, 16, 32, note=", not even where int is 16 bits")
_mul(32, 32, 64)
_mul(32, 16, 64, note=". On 8-bit cores prefer dsmc_mul_i32_i16_shr_nearest or _floor, which avoid 64-bit "
                      "arithmetic")
_shr("floor", 32, note=""". No negative value is shifted: a negative x as ~(~x >> n), which 32-bit
compilers turn into one arithmetic shift; with DSMC_SHIFT_BY_WORDS x goes to offset binary,
(uint32_t)x ^ 2^31 = x + 2^31 in [0, 2^32), is shifted as unsigned (by words) and 2^(31 - n) is
taken off again -- every intermediate in range.""")
_shr("nearest", 32, note=""" With DSMC_SHIFT_BY_WORDS the half is added in offset binary instead
(one shift, not two); where that sum would pass 2^32, x >= 2^31 - 2^(n-1) and the result is
2^(31 - n), returned directly.""")
_shr("floor", 64, note="; a negative x is shifted as ~(~x >> n), never as a negative value.")
_shr("nearest", 64)
for _w, _wx in ((8, 32), (16, 32), (32, 64)):
    for _mode in ("nearest", "floor"):
        _shr_sat(_mode, _w, _wx, example=" (e.g. a q30 accumulator to a q15 output with n = 15)"
                 if (_mode, _w) == ("nearest", 16) else "")
_shl_sat(32, "INT32_MAX >> n = 2^(31-n) - 1 and -2^(31-n)")
for _w in (16, 32):
    _mulsr("nearest", _w)
    _mulsr("floor", _w)
_mul_i32_i16_shr("floor")
_mul_i32_i16_shr("nearest")
_wsub(8, 32)
_wsub(16, 32)
_wsub(32, 64)
_add(32)
_add(64)
_mul_fit(32, 16, " (int may be 16 bits)",
         ", which lets a 17-bit difference meet a 16-bit mantissa in 32 bits on any target")
_mul_fit(64, 32, "", " (33-bit differences of 32-bit words times 31-bit mantissas)")
for _w in (16, 8):
    for _mode in ("nearest", "floor"):  # the header says nothing of the floor shift's overflow here
        _shr_sat(_mode, _w, 64, why="" if _mode == "floor" else None)
_shl_sat(64, "INT64_MAX >> n and -(INT64_MAX >> n) - 1")
del _w, _wx, _mode


# ------------------------------------------------ offset binary (the 8-bit shape)
_LOWBITS = """Contract: x is any uint32 value; precondition 1 <= n <= 16; returns x mod 2^n.
Rounding: none.
Scaling and overflow: the low n bits of x, which a shift right by n drops; a signed word
converted to uint32_t first (defined, modulo 2^32) gives the same bits. The mask is
formed in unsigned int (at least 16 bits) by a shift short of its width."""
_x_n("dsmc_lowbits_u16", "u16", "u32", (1, 16), _LOWBITS, lambda x, n: x & ((1 << n) - 1))


_FRAC_WITHIN = """Contract: precondition lo <= hi; returns f if lo <= x < hi, else 0.
Rounding: none.
Scaling and overflow: f is the fraction below x's LSB (u_frac) and [lo, hi] the clamp x
goes through next: a value clamped onto a limit (x >= hi or x < lo) has fraction 0. Only
comparisons, so nothing can overflow. As dsmc_clamp_u32 does, an x whose top byte (half)
lies strictly between those of lo and hi is inside, one 8-bit (16-bit) compare on 8-bit
cores; lo and hi are constants in generated code, so the choice vanishes."""


def _frac_within_value(f, x, lo, hi):
    return _select((lo <= x) & (x < hi), f, 0)


def _frac_within(f, x, lo, hi):
    assert (type(f) is type(x) is type(lo) is type(hi) is int and 0 <= f <= UINT16_MAX and 0 <= x <= UINT32_MAX
            and 0 <= lo <= hi <= UINT32_MAX), (f, x, lo, hi)
    return _frac_within_value(f, x, lo, hi)


_define(_frac_within, "dsmc_frac_within_u16", "u16", [("u16", "f"), ("u32", "x"), ("u32", "lo"), ("u32", "hi")],
        _FRAC_WITHIN, value=_frac_within_value, pre=lambda f, x, lo, hi: lo <= hi)


# The C computes these in uint32_t, where sums wrap modulo 2^32 by definition; the twins
# say so with `& UINT32_MAX` (Python ints never wrap).

_OB_FROM = """Contract: x is any int32 value; returns x + 2^31, in [0, 2^32 - 1] (offset binary).
Rounding: none.
Scaling and overflow: the scaling of x is kept; the conversion to uint32_t is defined
(modulo 2^32), and adding 2^31 flips the top bit, so nothing can overflow."""
_OB_TO = """Contract: x is any uint32 value; returns x - 2^31, in [INT32_MIN, INT32_MAX].
Rounding: none.
Scaling and overflow: the inverse of dsmc_ob_from_i32; no value above INT32_MAX is
converted to int32_t (that is implementation-defined): x >= 2^31 converts x - 2^31,
a smaller x converts x and subtracts 2^31 in int32_t, which cannot overflow."""
_OBN_FROM = """Contract: x is any int32 value; precondition 0 <= n <= 31; returns (x + 2^(31 - n)) mod 2^32.
Rounding: none.
Scaling and overflow: x in the offset binary of a word shifted right by n (what
dsmc_ushr_nearest_u32 makes of dsmc_ob_from_i32), for constants such as clamp bounds;
unsigned arithmetic only."""
_OB_MAC = """Contract: acc is any uint32 value and a, b, k any int16 values; returns (acc + k (a - b)) mod 2^32.
Rounding: none (exact modulo 2^32).
Scaling and overflow: a and b share one format and k is a mantissa; in an offset-binary
accumulator whose true sum the generator proves in range the result is exact. One
unsigned 16 x 16 -> 32 product, |k| ((a - b) mod 2^16), and a correction that is a whole
multiple of 2^16, since a - b = ((a - b) mod 2^16) - 2^16 [a < b]: the 17-bit difference
needs no 32-bit multiply. The corrections are statements, not conditional expressions
(avr-gcc spills the state pointer on those), and k is a constant in generated code, so
its sign tests vanish. Unsigned arithmetic only."""
_OB_MAC_U8 = """Contract: acc is any uint32 value and a, b any int16 values; precondition -255 <= k <= 255;
returns (acc + k (a - b)) mod 2^32.
Rounding: none (exact modulo 2^32).
Scaling and overflow: dsmc_ob_mac_i16 for a mantissa of at most 8 bits: |k| times each
byte of (a - b) mod 2^16, two 8 x 8 -> 16 products (in unsigned int, at least 16 bits,
where 255 x 255 fits) that avr-gcc makes two MUL instructions in place of a call, and the
same correction, a whole multiple of 2^16. Unsigned arithmetic only."""
_USHR_NEAREST = """Contract: x is any uint32 value; precondition 0 <= n <= 31; returns floor(x / 2^n + 1/2).
Rounding: to nearest, ties toward plus infinity (round half up); n = 0 returns x.
Scaling and overflow: removes n fraction bits; floor(x / 2^n) plus bit n - 1 of x, so
nothing can wrap (the result is at most 2^(32 - n)); for x = y + 2^31 it is
floor(y / 2^n + 1/2) + 2^(31 - n). The rounding bit is tested in its byte (byte moves
are free on 8-bit cores; avr-gcc shifts a 32-bit word bit by bit to test it)."""
_OB_ADD_OBN = """Contract: a and b are any uint32 values; precondition 0 <= n <= 31; returns
(a + b - 2^(31 - n)) mod 2^32.
Rounding: none (exact modulo 2^32).
Scaling and overflow: adds x to the offset-binary accumulator a = y + 2^31 where
b = x + 2^(31 - n) (an offset-binary word shifted right by n): (x + y) + 2^31. The
generator proves x + y in range; unsigned arithmetic only."""
_CLAMP_U32 = """Contract: precondition lo <= hi; returns lo if x < lo, hi if x > hi, else x.
Rounding: none.
Scaling and overflow: x, lo and hi share one scaling, which the result keeps; only
comparisons, so nothing can overflow. Where the top bytes of lo and hi differ by two or
more (else the top halves), x whose top byte (half) lies strictly between theirs is
inside: one 8-bit (16-bit) compare on 8-bit cores decides most values; lo and hi are
constants in generated code, so the choice vanishes."""
_OB_ADD_SHL = """Contract: a and b are any uint32 values; precondition 0 <= n <= 31; returns (a + b 2^n) mod 2^32.
Rounding: none (exact modulo 2^32).
Scaling and overflow: b = x + 2^(31 - m) (an offset-binary word shifted right by m)
joins a sum with n more fraction bits; the constant a turns the offset 2^(31 - m + n)
into 2^31 and may carry the rounding constant of a later shift by n. The generator
proves the true sum in range; unsigned arithmetic only."""
_OB_ADD_SHR = """Contract: a and b are any uint32 values; precondition 0 <= n <= 31; returns
(a + floor(b / 2^n) - 2^(31 - n)) mod 2^32.
Rounding: floor (b / 2^n); a b that carries half of 2^n rounds to nearest, ties up.
Scaling and overflow: adds x to the offset-binary accumulator a = y + 2^31 where
b = x 2^n + 2^31 (plus the rounding constant), as dsmc_ob_add_obn_u32 does with b
shifted right by n first; the generator proves x + y in range; unsigned arithmetic only."""
_CLAMP_USHR_SCALE_ADD = """Contract: precondition lo <= hi, 0 <= n <= 31 and lo <= 2^(32 - n); returns
(a + s clamp(floor(x / 2^n + 1/2), lo, hi)) mod 2^32.
Rounding: to nearest, ties toward plus infinity (round half up), then the clamp.
Scaling and overflow: the clamp of the rounded shift, scaled by s and added to a (in
generated code s = 2^LIN_SHIFT and a the sum's offset: the switching term opening the
linear sum), done on each path, so that a clamped x costs two constants. The clamp is
decided on x before its shift: xl = lo 2^n - 2^(n - 1) is the least x that rounds to lo
or above (0 for lo = 0) and xh = (hi + 1) 2^n - 2^(n - 1) - 1 the greatest that rounds
to hi or below (2^32 - 1 where hi > 2^(32 - n) - 1, which no x exceeds), formed as
(lo - 1) 2^n + 2^n - 2^(n - 1) and hi 2^n + 2^(n - 1) - 1 so that nothing wraps or is
shifted out. Where the top bytes of xl and xh differ by two or more (else the top
halves), u = (x's top byte (half) - xl's - 1), wrapped, places x with one subtraction and
one 8-bit (16-bit) compare on 8-bit cores: below w = xh's - xl's - 1 it lies strictly
between, from 2^8 - 1 - xl's (2^16 - 1 - xl's) on at or below xl's, else at or above
xh's; only an x whose top byte (half) is xl's or xh's is compared whole. An x in [xl, xh]
is shifted, and where x + 2^(n - 1) cannot wrap (n <= 24 and xh's top byte below 0xFF,
so x < 2^32 - 2^24) the rounding constant is added first and the shift is a floor (byte
moves on 8-bit cores); where s is a power of two (or 0) the product's low bits are clear
and a's join them by OR, the rest of a by an add whose low bits are zero. Unsigned
arithmetic only; lo, hi, s, a and n are constants in generated code, so the choices
vanish."""
_OB_SHR_SAT_IN = """Contract: precondition in_lo <= x <= in_hi and 0 <= n <= 31; returns
floor((x - 2^31) / 2^n + 1/2) clamped into [INT16_MIN, INT16_MAX].
Rounding: to nearest, ties toward plus infinity (round half up), then saturation.
Scaling and overflow: x is offset binary (dsmc_ob_from_i32); unsigned arithmetic, and
only a value in [0, 65535] is converted, as an int32 less 32768. For n <= 15
(DSMC_OB_SAT_FIRST) x is saturated first, against the offset-binary values lo and hi of
the least and greatest values that round into the int16 range, where [in_lo, in_hi]
reaches past them (in_lo and in_hi are constants in generated code, e.g. the bounds of
a clamp x just went through, so a side that cannot saturate costs nothing), the top
byte deciding most values; bits n .. n + 15 of x - lo are then the result + 32768.
Otherwise w = floor(x / 2^n + 1/2) is compared with 2^(31 - n) - 32768 and
2^(31 - n) + 32767 (for n >= 17 the result always fits)."""
_OB_SHR_SAT = """Contract: x is any uint32 value; precondition 0 <= n <= 31; returns
floor((x - 2^31) / 2^n + 1/2) clamped into [INT16_MIN, INT16_MAX].
Rounding: to nearest, ties toward plus infinity (round half up), then saturation.
Scaling and overflow: dsmc_ob_shr_nearest_sat_in_i16 over the whole uint32 range."""


def _ob_mac_value(acc, a, b, k):
    return (acc + k * (a - b)) & UINT32_MAX


def _ob_mac(acc, a, b, k):
    assert (type(acc) is type(a) is type(b) is type(k) is int and 0 <= acc <= UINT32_MAX
            and INT16_MIN <= a <= INT16_MAX and INT16_MIN <= b <= INT16_MAX and INT16_MIN <= k <= INT16_MAX), \
        (acc, a, b, k)
    return _ob_mac_value(acc, a, b, k)


def _ob_mac_u8(acc, a, b, k):
    assert (type(acc) is type(a) is type(b) is type(k) is int and 0 <= acc <= UINT32_MAX
            and INT16_MIN <= a <= INT16_MAX and INT16_MIN <= b <= INT16_MAX and -255 <= k <= 255), (acc, a, b, k)
    return _ob_mac_value(acc, a, b, k)


def _half(n: int) -> int:
    return 1 << n >> 1


_x("dsmc_ob_from_i32", "u32", 32, _OB_FROM, lambda x: x + (1 << 31))
_x("dsmc_ob_to_i32", 32, "u32", _OB_TO, lambda v: v - (1 << 31))
_x_n("dsmc_obn_from_i32", "u32", 32, (0, 31), _OBN_FROM, lambda x, n: (x + (1 << (31 - n))) & UINT32_MAX)
_define(_ob_mac, "dsmc_ob_mac_i16", "u32", [("u32", "acc"), (16, "a"), (16, "b"), (16, "k")], _OB_MAC,
        value=_ob_mac_value)
_define(_ob_mac_u8, "dsmc_ob_mac_u8_i16", "u32", [("u32", "acc"), (16, "a"), (16, "b"), (16, "k")], _OB_MAC_U8,
        value=_ob_mac_value, pre=lambda acc, a, b, k: (k >= -255) & (k <= 255))
_x_n("dsmc_ushr_nearest_u32", "u32", "u32", (0, 31), _USHR_NEAREST, lambda v, n: (v + _half(n)) >> n)
_a_b_n("dsmc_ob_add_obn_u32", "u32", "u32", "u32", (0, 31), _OB_ADD_OBN,
       lambda acc, v, n: (acc + v - (1 << (31 - n))) & UINT32_MAX)
_clamp_i("u32", _CLAMP_U32)
_a_b_n("dsmc_ob_add_shl_u32", "u32", "u32", "u32", (0, 31), _OB_ADD_SHL, lambda a, b, n: (a + (b << n)) & UINT32_MAX)
_a_b_n("dsmc_ob_add_shr_u32", "u32", "u32", "u32", (0, 31), _OB_ADD_SHR,
       lambda a, b, n: (a + (b >> n) - (1 << (31 - n))) & UINT32_MAX)


def _clamp_ushr_scale_add_value(x, lo, hi, s, a, n):
    return (a + s * _clamp((x + _half(n)) >> n, lo, hi)) & UINT32_MAX


def _clamp_ushr_scale_add_pre(x, lo, hi, s, a, n):
    return (lo <= hi) & (lo <= (1 << (32 - n)))


def _clamp_ushr_scale_add(x, lo, hi, s, a, n):
    assert (type(x) is type(lo) is type(hi) is type(s) is type(a) is type(n) is int and 0 <= x <= UINT32_MAX
            and 0 <= lo <= UINT32_MAX and 0 <= hi <= UINT32_MAX and 0 <= s <= UINT32_MAX and 0 <= a <= UINT32_MAX
            and 0 <= n <= 31 and _clamp_ushr_scale_add_pre(x, lo, hi, s, a, n)), (x, lo, hi, s, a, n)
    return _clamp_ushr_scale_add_value(x, lo, hi, s, a, n)


_define(_clamp_ushr_scale_add, "dsmc_clamp_ushr_nearest_scale_add_u32", "u32",
        [("u32", "x"), ("u32", "lo"), ("u32", "hi"), ("u32", "s"), ("u32", "a")], _CLAMP_USHR_SCALE_ADD, (0, 31),
        value=_clamp_ushr_scale_add_value, pre=_clamp_ushr_scale_add_pre)


def _ob_shr_sat_in_value(x, in_lo, in_hi, n):
    return _sat_to(16, (x - (1 << 31) + _half(n)) >> n)


def _ob_shr_sat_in(x, in_lo, in_hi, n):
    assert (type(x) is type(in_lo) is type(in_hi) is type(n) is int and 0 <= in_lo <= x <= in_hi <= UINT32_MAX
            and 0 <= n <= 31), (x, in_lo, in_hi, n)
    return _ob_shr_sat_in_value(x, in_lo, in_hi, n)


_define(_ob_shr_sat_in, "dsmc_ob_shr_nearest_sat_in_i16", 16, [("u32", "x"), ("u32", "in_lo"), ("u32", "in_hi")],
        _OB_SHR_SAT_IN, (0, 31), value=_ob_shr_sat_in_value,
        pre=lambda x, in_lo, in_hi, n: (in_lo <= x) & (x <= in_hi))
_x_n("dsmc_ob_shr_nearest_sat_i16", 16, "u32", (0, 31), _OB_SHR_SAT,
     lambda v, n: _sat_to(16, (v - (1 << 31) + _half(n)) >> n))

_SIG_RE = re.compile(r"^(\w+) (\w+)\((.*)\)$")


def parse_signature(c_signature: str) -> tuple[str, str, list[tuple[str, str]]]:
    """``"int32_t f(int32_t x, unsigned n)"`` -> ``("int32_t", "f", [("int32_t", "x"), ("unsigned", "n")])``."""
    m = _SIG_RE.match(c_signature)
    if m is None:
        raise ValueError(f"not a primitive signature: {c_signature!r}")
    params = [tuple(p.strip().rsplit(" ", 1)) for p in m.group(3).split(",")]
    return m.group(1), m.group(2), params  # type: ignore[return-value]


__all__ = ["LANE_SPECS", "LaneSpec", "INT8_MIN", "INT8_MAX", "INT16_MIN", "INT16_MAX", "INT32_MIN", "INT32_MAX", "INT64_MIN",
           "INT64_MAX", "UINT16_MAX", "UINT32_MAX", "PRIMITIVES", "Primitive", "C_INT_RANGE", "parse_signature", *PRIMITIVES]
