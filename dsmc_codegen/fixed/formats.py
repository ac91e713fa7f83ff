"""Number formats of the generated step: float (f32, f64) and fixed point (Qm.n).

A fixed-point format follows the ARM convention: Qm.n has one sign bit, m integer bits
and n fraction bits in a word of 1 + m + n bits (q15 = Q0.15 in 16 bits, q31 = Q0.31).
A stored integer q means the real value q * 2^-n of the signal's full scale.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..errors import DsmcError

WORD_LENGTHS = (8, 16, 32)
_C_INT = {8: "int8_t", 16: "int16_t", 32: "int32_t", 64: "int64_t"}


@dataclass(frozen=True)
class FloatFormat:
    name: str  # "f32" or "f64"

    @property
    def ctype(self) -> str:
        return "float" if self.name == "f32" else "double"

    @property
    def is_fixed(self) -> bool:
        return False

    @property
    def literal_suffix(self) -> str:
        return "f" if self.name == "f32" else ""

    @property
    def bits(self) -> int:
        return 32 if self.name == "f32" else 64

    @property
    def unit_roundoff(self) -> float:
        return 2.0**-24 if self.name == "f32" else 2.0**-53


@dataclass(frozen=True)
class FixedFormat:
    int_bits: int  # m
    frac_bits: int  # n

    @property
    def word(self) -> int:
        return 1 + self.int_bits + self.frac_bits

    @property
    def name(self) -> str:
        if self.int_bits == 0 and self.word in (16, 32):
            return f"q{self.frac_bits}"
        return f"Q{self.int_bits}.{self.frac_bits}"

    @property
    def ctype(self) -> str:
        return _C_INT[self.word]

    @property
    def is_fixed(self) -> bool:
        return True

    @property
    def min_int(self) -> int:
        return -(1 << (self.word - 1))

    @property
    def max_int(self) -> int:
        return (1 << (self.word - 1)) - 1


def c_int_type(bits: int) -> str:
    return _C_INT[bits]


_Q_RE = re.compile(r"^[qQ](\d+)\.(\d+)$")
_SHORT_RE = re.compile(r"^[qQ](\d+)$")


def parse_float(text: str) -> FloatFormat:
    name = str(text).strip().lower()
    if name not in ("f32", "f64"):
        raise DsmcError(f"--float: unknown float format; got {text!r}; expected f32 or f64")
    return FloatFormat(name)


def parse_fixed(text: str) -> FixedFormat:
    """``q15``, ``q31``, ``q7`` or ``Qm.n`` with a word of 8, 16 or 32 bits."""
    t = str(text).strip()
    m = _SHORT_RE.match(t)
    if m:
        n = int(m.group(1))
        if n + 1 not in WORD_LENGTHS:
            raise DsmcError(f"--fixed: q{n} is not a word length this tool supports; got {text!r}; "
                            "expected q7, q15, q31 or Qm.n with 1+m+n in {8, 16, 32}")
        return FixedFormat(0, n)
    m = _Q_RE.match(t)
    if m:
        fmt = FixedFormat(int(m.group(1)), int(m.group(2)))
        if fmt.word not in WORD_LENGTHS:
            raise DsmcError(f"--fixed: {t} has a word of {fmt.word} bits; got {text!r}; "
                            "expected 1+m+n in {8, 16, 32}, e.g. Q0.15, Q3.12, Q0.7")
        return fmt
    raise DsmcError(f"--fixed: not a fixed-point format; got {text!r}; expected q15, q31, q7 or Qm.n "
                    "(e.g. Q1.14)")


def parse_format(text: str) -> FloatFormat | FixedFormat:
    t = str(text).strip().lower()
    if t in ("f32", "f64"):
        return FloatFormat(t)
    return parse_fixed(text)
