"""Constants to integers: the one written rounding rule, the coefficient quantiser, and the
checks of --acc and --rounding. Shared by every controller kind's fixed-point plan, so a
DSMC and a PID constant are rounded, shifted and refused by the same rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from ..errors import DsmcError, RepresentationError
from .formats import FixedFormat, c_int_type

ROUNDINGS = ("nearest", "floor")
MIN_SIGNIFICANT_BITS = 8  # a coefficient keeping fewer bits than this is refused

def round_rule(value: Fraction, rounding: str) -> int:
    """The one written rule for constants: nearest = floor(v + 1/2) (ties toward +inf,
    as the C shift primitives do), floor = floor(v). Exact: ``value`` is a Fraction."""
    if rounding == "nearest":
        return math.floor(value + Fraction(1, 2))
    return math.floor(value)


@dataclass(frozen=True)
class QCoef:
    """A real coefficient K (output units per input unit) stored as M * 2^-shift."""

    name: str
    doc: str
    real: float  # K
    mantissa: int
    shift: int
    ctype: str  # C type of the mantissa
    input_bound: int  # |input| <= this, proved
    unit_real: float  # the physical value this coefficient stands for (V/um, ...)
    unit: str

    @property
    def stored(self) -> float:
        return self.mantissa / 2.0**self.shift

    @property
    def abs_error(self) -> float:
        return abs(self.stored - self.real)

    @property
    def rel_error(self) -> float:
        return self.abs_error / abs(self.real) if self.real else 0.0

    @property
    def significant_bits(self) -> int:
        return abs(self.mantissa).bit_length()

    @property
    def product_bound(self) -> int:
        return abs(self.mantissa) * self.input_bound

    def term_bound(self) -> int:
        """|shr_round(M * v, shift)| for |v| <= input_bound."""
        return (self.product_bound >> self.shift) + 1


class AccumulatorScale:
    """What a plan with ``design``, ``fmt`` and ``f_u`` (u's fraction bits of u_fullscale)
    implies for the output shift and the accumulator LSB (the DSMC's and the PID's plans)."""

    @property
    def out_shift(self) -> int:
        return self.f_u - self.fmt.frac_bits

    @property
    def acc_lsb(self) -> float:
        return self.design.scaling.u_fullscale * 2.0**-self.f_u


def quantise_coef(name: str, doc: str, K: float | Fraction, input_bound: int, mant_bits: int, acc_bits: int,
                  rounding: str, unit_real: float, unit: str, where: str,
                  hint: str = "use a wider word (--fixed q31), --acc 64, or a smaller --u-fullscale",
                  what: str = "coefficient", mant_max: int | None = None, shift_max: int | None = None) -> QCoef:
    """Largest shift such that |M| fits the mantissa type and |M| * input_bound fits the
    accumulator: the most significant bits within the accumulator's headroom. ``K`` is
    taken exactly (a float is its exact binary value; a Fraction stays exact); the DSMC
    and the PID (``what="PID coefficient"``) share this one rule. ``mant_max``: a tighter bound
    on |M| than its C type's (the ZOH law's two-word mantissas, whose high word is an int16);
    ``shift_max``: the most shift worth having (below it M's last bits could not move a term)."""
    m_max = (1 << (mant_bits - 1)) - 1 if mant_max is None else mant_max
    m_lim = min(m_max, ((1 << (acc_bits - 1)) - 1) // max(input_bound, 1))
    exact = Fraction(K)
    if exact == 0:
        return QCoef(name, doc, 0.0, 0, 0, c_int_type(mant_bits), input_bound, unit_real, unit)
    if m_lim < 1 or abs(exact) > m_lim:
        raise RepresentationError(
            f"{where}: {what} {name} = {unit_real:.6g} {unit} is too large for this format; got "
            f"{float(abs(exact)):.6g} output units per input unit, expected at most {m_lim}. hint: raise "
            "--u-fullscale, lower --x-fullscale, or use --acc 64")
    shift = 0
    top = acc_bits - 2 if shift_max is None else min(acc_bits - 2, shift_max)
    while shift < top and abs(round_rule(exact * 2 ** (shift + 1), rounding)) <= m_lim:
        shift += 1
    mantissa = round_rule(exact * 2**shift, rounding)
    q = QCoef(name, doc, float(exact), mantissa, shift, c_int_type(mant_bits), input_bound, unit_real, unit)
    if q.significant_bits < MIN_SIGNIFICANT_BITS:
        raise RepresentationError(
            f"{where}: {what} {name} = {unit_real:.6g} {unit} keeps {q.significant_bits} significant "
            f"bits; got mantissa {mantissa} >> {shift} (its input needs {input_bound.bit_length()} bits); expected at "
            f"least {MIN_SIGNIFICANT_BITS}. hint: {hint}")
    return q


def fixed_options(fmt: FixedFormat, acc_bits: int | None, rounding: str) -> int:
    """Check --acc and --rounding for a fixed-point format (DSMC and PID alike); returns
    the accumulator width, defaulting to 32 bits for 8/16-bit words, 64 for 32-bit ones."""
    if rounding not in ROUNDINGS:
        raise DsmcError(f"--rounding: unknown mode; got {rounding!r}; expected nearest or floor")
    if acc_bits is None:
        acc_bits = 64 if fmt.word == 32 else 32
    if acc_bits not in (32, 64):
        raise DsmcError(f"--acc: unsupported accumulator width; got {acc_bits}; expected 32 or 64")
    if fmt.word == 32 and acc_bits == 32:
        raise DsmcError(f"--acc: a 32-bit accumulator cannot hold the 33-bit differences of {fmt.name} "
                        "inputs; got --acc 32; expected --acc 64 for 32-bit words")
    return acc_bits


def check_limits_carried(fmt: FixedFormat, u_min: float, u_max: float, u_fullscale: float) -> None:
    """The one-line refusal of output limits the output word cannot carry at this full scale
    (every kind's fixed-point plan asks it first)."""
    u_top = (1 << (fmt.word - 1)) * u_fullscale * 2.0**-fmt.frac_bits  # what the output word can carry, V
    for where, v in (("limits.u_min", u_min), ("limits.u_max", u_max)):
        if abs(v) > u_top:
            raise RepresentationError(f"{where}: {v:g} V is outside what {fmt.name} can carry with u_fullscale = "
                                      f"{u_fullscale:g} V; got |{v:g}| V; expected at most {u_top:g} V. hint: "
                                      "raise --u-fullscale")


def output_limits(u_min: float, u_max: float, u_fullscale: float, fmt: FixedFormat, f_u: int,
                  where: str) -> tuple[int, int]:
    """The clamp bounds of u in the accumulator (Q.f_u of u_fullscale): the limits rounded
    inward onto the output word's grid, so that the output, rounded either way and read
    back as volts, never lies outside [u_min, u_max] (a limit is a promise to the
    amplifier). Refuses limits that leave fewer than two output words between them."""
    n = fmt.frac_bits
    lo = math.ceil(Fraction(u_min) / Fraction(u_fullscale) * 2**n)
    hi = math.floor(Fraction(u_max) / Fraction(u_fullscale) * 2**n)
    if hi <= lo:
        lsb = u_fullscale * 2.0**-n
        raise RepresentationError(
            f"{where}: limits.u_min .. limits.u_max = {u_min:g} .. {u_max:g} V hold {max(hi - lo + 1, 0)} output "
            f"word(s) of {lsb:.6g} V; got at most one; expected at least two. hint: a smaller --u-fullscale or a "
            "wider word")
    return lo << (f_u - n), hi << (f_u - n)
