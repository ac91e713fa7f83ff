"""Integer I/O: converter codes to the input word and the output word to converter codes.

An 8/16-bit firmware reads an ADC code and writes a DAC code; going through float volts and
micrometres links the float library (it doubled the AVR example's flash). With the converters
described (``[io]``: bits, coding, the physical value at full scale), the header gets
``P_x_from_adc(code)`` and ``P_u_to_dac(u)``, integer-only and exact:

* a code is first made signed: s = code - 2^(b-1) for offset binary (codes 0 .. 2^(b-1)), or
  the code itself for two's complement;
* ADC: x = sat_W(s * r), r = (adc_fullscale / x_fullscale) * 2^(n - b + 1): a left shift where r
  is 2^k (the converter's full scale equal to x_fullscale and b - 1 <= n), a rounded right
  shift where r = 2^-k, and otherwise floor((s * M + 2^(S-1)) / 2^S) with M = r 2^S in 16 bits;
* DAC: the same with r = (u_fullscale / dac_fullscale) * 2^(b - 1 - n), saturated to the b-bit
  code range, then made offset binary again if the DAC takes it.

Every right shift is of a non-negative value (the signed value is offset by a power of two
first and the offset's share is subtracted exactly after), so nothing is implementation-
defined; every product fits int32 (|s| <= 2^15 on 16-bit words times |M| < 2^15... checked).
The twins here are the reference the tests compare the C with over every code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from ..errors import DsmcError
from .formats import FixedFormat

MANT = 15  # |M| < 2^15: s (at most 16 bits) * M fits int32 on every target


@dataclass(frozen=True)
class Conversion:
    """v_out = sat(round(v_in * r)) as the C computes it: a shift where r is a power of two,
    else a 16-bit mantissa and a shift."""

    bits_in: int  # the signed input's width: |v_in| <= 2^(bits_in - 1)
    lo: int  # the output's range after saturation
    hi: int
    kind: str  # "shl", "shr" or "mul"
    k: int  # the shift: left (shl), right (shr), or S (mul)
    m: int = 0  # the mantissa (mul)

    def value(self, v: int) -> int:
        """The C's result for the signed input ``v`` (the integer twin)."""
        if self.kind == "shl":
            y = v * (1 << self.k)
        elif self.kind == "shr":
            y = _round_shift(v, self.k)
        else:
            y = _round_shift(v * self.m, self.k)
        return min(max(y, self.lo), self.hi)

    @property
    def ratio(self) -> Fraction:
        return (Fraction(1 << self.k) if self.kind == "shl" else Fraction(1, 1 << self.k) if self.kind == "shr"
                else Fraction(self.m, 1 << self.k))


def _round_shift(v: int, k: int) -> int:
    """floor(v / 2^k + 1/2): to nearest, ties toward +inf (the runtime's rule)."""
    return (v + (1 << (k - 1))) >> k if k > 0 else v


def conversion(ratio: Fraction, bits_in: int, lo: int, hi: int, where: str) -> Conversion:
    """The conversion by ``ratio`` (exact) of a signed ``bits_in``-bit value, saturated to [lo, hi]."""
    if ratio <= 0:
        raise DsmcError(f"{where}: the full scale must be positive; got a ratio of {float(ratio):g}")
    num, den = ratio.numerator, ratio.denominator
    if den == 1 and num & (num - 1) == 0:
        return Conversion(bits_in, lo, hi, "shl", num.bit_length() - 1)
    if num == 1 and den & (den - 1) == 0:
        return Conversion(bits_in, lo, hi, "shr", den.bit_length() - 1)
    if ratio >= 1 << (MANT - 1):
        raise DsmcError(f"{where}: the converter's full scale is {float(ratio):.6g} input words per code; got that "
                        "ratio of full scales; expected one a 16-bit multiplier can carry (below 16384). hint: "
                        "match the full scales (a plain shift)")
    s = 0
    while s < 30 and round(ratio * (1 << (s + 1))) < (1 << MANT):
        s += 1
    m = math.floor(ratio * (1 << s) + Fraction(1, 2))
    if m <= 0 or m.bit_length() < 8:
        raise DsmcError(f"{where}: the converter's full scale is {float(ratio):.3g} input words per code; got too "
                        "small a ratio for 8 significant bits; expected the converters and the full scales within "
                        "a factor of 2^20 of each other")
    return Conversion(bits_in, lo, hi, "mul", s, m)


@dataclass(frozen=True)
class Converters:
    """The ADC-to-input and output-to-DAC conversions of a fixed-point format."""

    adc_bits: int
    adc_offset: bool  # offset binary (codes 0 .. 2^b - 1) or two's complement
    dac_bits: int
    dac_offset: bool
    adc: Conversion
    dac: Conversion

    def x_from_adc(self, code: int) -> int:
        b = self.adc_bits
        if self.adc_offset:
            s = min(max(code, 0), (1 << b) - 1) - (1 << (b - 1))
        else:
            s = min(max(code, -(1 << (b - 1))), (1 << (b - 1)) - 1)
        return self.adc.value(s)

    def u_to_dac(self, u: int) -> int:
        c = self.dac.value(u)
        return c + (1 << (self.dac_bits - 1)) if self.dac_offset else c

    def shift_only(self) -> bool:
        return self.adc.kind != "mul" and self.dac.kind != "mul"


def plan_converters(fmt: FixedFormat, x_fullscale: float, u_fullscale: float, io) -> Converters:
    """The conversions for ``io`` (``design.model.IoConverters``) in ``fmt``: converters of up to
    16 bits and words of up to 16 bits (the 8/16-bit targets, where float costs; int32 arithmetic)."""
    n, W = fmt.frac_bits, fmt.word
    if io.adc_bits > 16 or io.dac_bits > 16 or W > 16:
        raise DsmcError(f"io: integer I/O is built for converters and words of up to 16 bits; got adc_bits "
                        f"{io.adc_bits}, dac_bits {io.dac_bits} with {fmt.name}; expected at most 16 bits each "
                        "(a 32-bit core converts through float or double at no cost worth saving)")
    adc = conversion(Fraction(io.adc_fullscale or x_fullscale) / Fraction(x_fullscale) * Fraction(2) ** (n - io.adc_bits + 1),
                     io.adc_bits, fmt.min_int, fmt.max_int, "io.adc_fullscale")
    dac = conversion(Fraction(u_fullscale) / Fraction(io.dac_fullscale or u_fullscale) * Fraction(2) ** (io.dac_bits - 1 - n),
                     W, -(1 << (io.dac_bits - 1)), (1 << (io.dac_bits - 1)) - 1, "io.dac_fullscale")
    for c, where in ((adc, "io.adc"), (dac, "io.dac")):
        if c.kind == "mul" and (1 << (c.bits_in - 1)) * c.m > (1 << 31) - 1 - (1 << max(c.k - 1, 0)):
            raise DsmcError(f"{where}: the conversion's product does not fit 32 bits; got {c.bits_in}-bit values "
                            f"times {c.m}; expected at most 2^31. hint: match the full scales (a plain shift)")
        if c.kind == "shl" and (1 << (c.bits_in - 1)) * (1 << c.k) > (1 << 31):
            raise DsmcError(f"{where}: the shift by {c.k} of {c.bits_in}-bit values passes 32 bits; expected a "
                            "narrower converter or a matching full scale")
    return Converters(io.adc_bits, io.adc_coding == "offset", io.dac_bits, io.dac_coding == "offset", adc, dac)


def _c_conversion(c: Conversion, v: str) -> list[str]:
    """C lines computing ``int32_t y``, the conversion of the int32_t ``v`` before saturation, with
    no shift of a negative value: the sum is offset by a power of two O >= |t| first, exactly, in
    uint32 (t + O + 2^(k-1) < 2^32), and O's share taken off after."""
    if c.kind == "shl":
        return [f"const int32_t y = {v} * (int32_t){1 << c.k}L;  /* exact: |{v}| * 2^{c.k} <= 2^31 */"]
    k = c.k
    bound = (1 << (c.bits_in - 1)) * (1 if c.kind == "shr" else abs(c.m))
    o = 1 << max((bound - 1).bit_length(), k)
    t = v if c.kind == "shr" else f"{v} * (int32_t){c.m}L"
    return [f"const int32_t t = {t};",
            f"/* floor((t + 2^{k - 1}) / 2^{k}), t + 2^{o.bit_length() - 1} >= 0 shifted as unsigned */",
            f"const uint32_t w = ((uint32_t)t + (uint32_t){o + (1 << (k - 1))}UL) >> {k};",
            f"const int32_t y = (int32_t)w - (int32_t){o >> k}L;"]


def _c_asserts(c: Conversion, name: str) -> list[str]:
    """The conversion's proof as static assertions (constant expressions in long, which has at
    least 32 bits): the product fits int32 and the offset sum fits uint32."""
    b = 1 << (c.bits_in - 1)
    if c.kind == "shl":
        # b 2^k <= 2^31, written as b 2^(k-1) <= 2^30: no literal beyond a 32-bit long (C++98 has no long long)
        return [f"DSMC_STATIC_ASSERT({b}L * {1 << c.k}L / 2L <= 1073741824L, {name}_shift_fits);"]
    bound = b * (1 if c.kind == "shr" else abs(c.m))
    o = 1 << max((bound - 1).bit_length(), c.k)
    out = [f"DSMC_STATIC_ASSERT({b}L * {abs(c.m)}L <= 2147483647L, {name}_product_fits);"] if c.kind == "mul" else []
    return out + [f"DSMC_STATIC_ASSERT({bound}UL <= {o}UL && {o}UL + {o + (1 << (c.k - 1))}UL <= 4294967295UL, "
                  f"{name}_offset_sum_fits);"]


def _coding_doc(bits: int, offset: bool) -> str:
    return (f"offset binary, 0 .. {(1 << bits) - 1}" if offset else
            f"two's complement, {-(1 << (bits - 1))} .. {(1 << (bits - 1)) - 1}")


def _shift_hint(c: Conversion, what: str, fullscale: float, unit: str) -> str:
    return "" if c.kind != "mul" else (f" A multiply: {what} = {fullscale:g} {unit} times a power of two would make it "
                                       "a plain shift.")


def c_functions(conv: Converters, prefix: str, x_fullscale: float = 0.0, u_fullscale: float = 0.0) -> str:
    """The header's ``P_x_from_adc`` and ``P_u_to_dac``: static inline, integer only (int32)."""
    P = prefix
    ab, db = conv.adc_bits, conv.dac_bits
    at = f"{'u' if conv.adc_offset else ''}int16_t"
    dt = f"{'u' if conv.dac_offset else ''}int16_t"
    a, d = conv.adc, conv.dac
    lines = ["/* The conversions' range proof, checked again by the compiler. */",
             *_c_asserts(a, f"{P}_adc"), *_c_asserts(d, f"{P}_dac"), "",
             f"/** ADC code ({ab} bits, {_coding_doc(ab, conv.adc_offset)}) to the input word, integer only:",
             f" *  x = sat(round(s * {float(a.ratio):.9g})), s the signed code (a code past the range is taken at "
             f"its end).{_shift_hint(a, 'adc_fullscale', x_fullscale, 'um')} */",
             f"static inline {P}_x_t {P}_x_from_adc({at} code)", "{"]
    if conv.adc_offset:
        top = (1 << ab) - 1
        pick = f"(code > {top}u ? (int32_t){top} : (int32_t)code)" if ab < 16 else "(int32_t)code"
        lines.append(f"    const int32_t s = {pick} - {1 << (ab - 1)};")
    else:
        lo_c, hi_c = -(1 << (ab - 1)), (1 << (ab - 1)) - 1
        lines.append(f"    const int32_t s = code > {hi_c} ? {hi_c} : code < {lo_c} ? {lo_c} : (int32_t)code;"
                     if ab < 16 else "    const int32_t s = (int32_t)code;")
    lines += [f"    {x}" for x in _c_conversion(a, "s")]
    lines += [f"    return ({P}_x_t)(y > {a.hi} ? {a.hi} : y < {a.lo} ? {a.lo} : y);", "}", "",
              f"/** The output word to a DAC code ({db} bits, {_coding_doc(db, conv.dac_offset)}), integer only:",
              f" *  c = sat(round(u * {float(d.ratio):.9g})).{_shift_hint(d, 'dac_fullscale', u_fullscale, 'V')} */",
              f"static inline {dt} {P}_u_to_dac({P}_u_t u)", "{", "    const int32_t v = (int32_t)u;"]
    lines += [f"    {x}" for x in _c_conversion(d, "v")]
    sat = f"(y > {d.hi} ? {d.hi} : y < {d.lo} ? {d.lo} : y)"
    lines.append(f"    return ({dt})(uint32_t)({sat} + {1 << (db - 1)});" if conv.dac_offset else
                 f"    return ({dt}){sat};")
    return "\n".join(lines + ["}"])
