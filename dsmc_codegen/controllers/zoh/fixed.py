"""Fixed-point ZOH law (``--law zoh --fixed FMT``): scaling, quantised constants, range proof
and the bit-exact integer reference.

The float law is the regrouped form of :class:`~dsmc_codegen.controllers.zoh.law.ZohCoefficients`.
The integer step (names are the C variables of the generated ``P_step``; every ``T_K(v)`` is
``shr(M_K * v, SH_K)``, an exact product and one rounded shift; ``fine`` units are x LSB *
2^-FX, ``acc`` units u_fullscale * 2^-F_u). On 32-bit words the accumulator has 64 bits and M
32; on 8/16-bit words it has 32 and no 64-bit type is used: regime A forms each term from 32-bit
partial products of two-word mantissas and inputs (:class:`TermProgram`), the same integer, with
FX and F_u chosen so that every sum fits int32:

    e     = x_meas - xd_prev,  jump = x_ref - xd_prev             x LSB, |.| <= DB = 2^W - 1
    dd    = clamp((jump << FX) - dc_prev, +-KAPPA);  dc = dc_prev + dd   fine: the fed-forward step
  regime A (the velocity in the sliding variable):
    d1 = x_meas - x2, d2 = x2 - x3, du = u_prev - u_prev2          x LSB, x LSB, output LSB
    psi   = clamp(psi + T_G((u_prev << OUT) - psi) + T_A1(d1) + T_A2(d2) + T_A3(du), +-P_MAX)  acc
    iota1 = iota + T_LI(e)                                         fine (iota = lambda_i eps)
    s     = T_S1(d1) + T_S2(d2) + T_S3(du) + T_SV(dc_prev) + T_SP(e) + iota1                fine
    un    = psi + T_B1(d1) + T_B2(d2) + T_B3(du) + T_CI(e) + T_DV(dd) + T_F(dc)
            + T_S(clamp(s, +-PHI))                                                          acc
    u     = clamp(un, U_MIN, U_MAX);  iota = clamp(iota1 + T_LA((jump << FX) - dc) + T_GI(un - u), +-I_MAX)
  regime B (the DC-gain model):
    s     = (e << FX) - ((jump << FX) - dc);  u = clamp(u_acc + T_F(dc) + T_S(clamp(s, +-PHI)), U_MIN, U_MAX)
    return sat_W(shr(u, OUT))

Exactly zero increment at rest: every position and output enters as a difference (d1, d2, du,
e, jump) and the perturbation filter as T_G(u_prev - psi), so at rest (all differences 0, iota 0)
psi only moves toward u_prev and the output word stays u_prev, whatever the constants round to.

The range proof: every product |M| * bound fits int64 (each at most 2^59, so that a sum of up
to eight terms and a state fits too; the two-word program: every partial product and sum fits
int32, term by term), psi and iota are held by their clamps (bounds far beyond
what a physical signal reaches: they only make the invariant true for every input word), dc by
induction (|dc| <= max(|dc_prev|, |jump << FX|) <= DB << FX). Checked here, in the C's static
asserts, and on every recorded trace by the lanes' precondition check.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from ...design.model import Design
from ...errors import DsmcError, RepresentationError
from ...fixed import primitives as fp
from ...fixed.formats import FixedFormat
from ...fixed.lanes import Lanes
from ...fixed.quantise import AccumulatorScale, QCoef, check_limits_carried, fixed_options, output_limits, quantise_coef
from .law import ZohCoefficients, coefficients

# The accumulator: 32 bits on 8/16-bit words, where 64-bit arithmetic is a library call (the
# 64-bit program of regime A took 12 000 AVR cycles), 64 on 32-bit words. Regime A's velocity
# terms need 20+ significant bits per coefficient: on 32 bits each term is two 32-bit partial
# products (a two-word mantissa M = H 2^15 + L, a two-word input v = vh 2^15 + vl, or both) that
# give (M v) >> SH exactly (``term_program``); regime B's two terms need no more than 16 bits.
ACC_BITS = 64
GUARD_BITS = 20
PHI_UNITS = 1 << 15  # the boundary layer's width in units of the clamped s, at least (where phi allows)
# Every product and term at most 2^(TERM_BITS - 1) in magnitude, so that a sum of eight of them and a
# state fits the accumulator; mantissas of half the accumulator (the multiply is acc x half -> acc).
TERM_BITS = {64: 60, 32: 30}
MANT_BITS = {64: 32, 32: 16}
# The two-word program (regime A, 32 bits): mantissas below 2^30, so that H and L are int16 words
# of 15 bits, and |M v| <= 2^45 so that (M v) >> 15 fits int32; every sum and partial product
# within int32 (checked term by term); its fine bits FX as many as the sums leave room for.
TWO_WORD_MANT_MAX = (1 << 30) - 1
TWO_WORD_PRODUCT_BITS = 46
FX_MAX = 16
WORD = 15  # the split of two-word mantissas and inputs: 2^15, so that both words carry M's sign
SMALL_INPUT = (1 << 16) - 1  # |v| <= this: v times a 15-bit word fits int32, v needs no split


def accumulator(fmt: FixedFormat, regime: str, acc_bits: int | None, hdl: bool = False) -> int:
    """The accumulator width: ``acc_bits`` if given and possible, else 32 on 8/16-bit words
    (two-word terms in regime A), 64 on 32-bit words and for the Verilog backend's regime A
    (an FPGA's multiplier takes the 32-bit mantissa whole). A 32-bit one on 32-bit words is
    refused by ``fixed_options``, as for every kind."""
    if acc_bits is None:
        return 64 if fmt.word == 32 or (hdl and regime == "A") else 32
    if acc_bits == 32 and hdl and regime == "A":
        raise DsmcError("--acc: the Verilog backend builds regime A of the ZOH law with a 64-bit accumulator (its "
                        "multipliers take 32-bit mantissas whole); got --acc 32; expected --acc 64 or no --acc")
    return acc_bits


_U_TERMS = ("K_B1", "K_B2", "K_B3", "K_CI", "K_DV", "K_F", "K_S")  # the terms of un beside psi
_HINT = {"what": "ZOH-law coefficient", "hint": "a wider word (--fixed q31) or a larger --x-fullscale"}


def fine_bits(fmt: FixedFormat, acc_bits: int = 64) -> int:
    """FX: fraction bits below the input LSB for the reference step, the integral and the
    sliding variable (a 16-bit input LSB of 2 nm is coarser than lambda_i e or kappa at fast T;
    a 32-bit one is not, and regime B's 32-bit accumulator has no room for them). The two-word
    program searches its own (``_plan_zoh_fixed``)."""
    return 16 if fmt.word <= 16 and acc_bits == 64 else 0


@dataclass(frozen=True)
class ZohFixedPlan(AccumulatorScale):
    design: Design
    fmt: FixedFormat
    rounding: str
    regime: str
    law: ZohCoefficients
    x_lsb: float
    u_lsb: float
    fx: int  # fine bits
    f_u: int  # fraction bits of u_fullscale in the accumulator
    dbound: int  # DB: |difference of two words| <= DB
    kappa: int  # fine units
    phi: int  # the boundary layer in coarse units (fine * 2^phi_shift), in [2^15, 2^16) where phi allows
    phi_shift: int  # s is rounded by this many bits before sat: one unit of phi is then 1/4 output LSB of c_s
    sat_clamps: bool  # whether |s| can pass phi at all (regime B at slow T: no, and the clamp is not emitted)
    p_max: int  # |psi| <= p_max (acc): the law's psi_max, rounded up
    i_max: int  # |iota| <= i_max (fine)
    u_min_acc: int
    u_max_acc: int
    coefs: dict[str, QCoef]  # by name (without the prefix), in the order of the step
    un_bound: int  # |un| <= this (acc)
    s_bound: int  # |s| <= this (fine)
    iota_sum_bound: int  # |iota1 + T_LA + T_GI| <= this, before the clamp (fine)
    psi_sum_bound: int  # |psi + T_G + T_A*| <= this, before the clamp (acc)
    notes: tuple[str, ...] = field(default=())
    acc_bits: int = ACC_BITS
    programs: dict[str, "TermProgram"] = field(default_factory=dict)  # the two-word program's terms, by name

    @property
    def two_word(self) -> bool:
        """Regime A on a 32-bit accumulator: every term from 32-bit partial products."""
        return self.acc_bits == 32 and self.regime == "A"

    @property
    def fine_lsb(self) -> float:
        return self.x_lsb * 2.0**-self.fx

    @property
    def dc_bound(self) -> int:
        return self.dbound << self.fx

    def coefficients(self) -> list[QCoef]:
        return list(self.coefs.values())


@dataclass(frozen=True)
class TermProgram:
    """How the two-word program forms T_K(v) = (M v) >> SH, rounded, in int32 arithmetic.

    With M = H 2^15 + L (H and L of M's sign, |L| < 2^15: int16 words, and |H| 2^15 + |L| = |M|,
    so that an interval analysis bounds the sum of their products as tightly as M's) and
    v = vh 2^15 + vl (vh = floor(v / 2^15), vl in [0, 2^15)), M v = X 2^15 + Y for ``form``
        one:  M v itself (M one word, the product fits int32)  m2:  X = v H,  Y = v L
        v2:   X = vh M,  Y = vl M  (M one word)                mv2: X = v H + vh L,  Y = vl L
    and, ``comb`` by SH, exactly (a floor of a floor is the floor of the quotient; the half of a
    nearest rounding at SH >= 16 is a multiple of 2^15 and joins X):
        hi:  shr(X + floor(Y / 2^15), SH - 15)   (SH >= 16, or SH >= 15 rounding floor)
        mid: X + shr_nearest(Y, 15)              (SH = 15, rounding nearest)
        lo:  (X << (15 - SH)) + shr(Y, SH)       (SH < 15: X 2^(15 - SH) is an integer)
    Each partial product and sum is bounded within int32 (``bounds``): the range proof's."""

    name: str
    form: str
    comb: str
    mantissa: int
    shift: int
    hi: int  # H (m2, mv2) or M (v2); M for one
    lo: int  # L (m2, mv2) or M (v2); 0 for one
    bounds: dict[str, int]  # |partial| <= bound, by the C expression it stands for
    term_bound: int  # |T_K(v)| <= this as an interval analysis sees it: X and Y bounded apart

    @property
    def words(self) -> tuple[int, int]:
        return self.hi, self.lo


def split_mantissa(m: int) -> tuple[int, int]:
    """(H, L) with M = H 2^15 + L, both of M's sign and |L| < 2^15."""
    sign, a = (-1 if m < 0 else 1), abs(m)
    return sign * (a >> WORD), sign * (a & ((1 << WORD) - 1))


def term_program(q: QCoef, rounding: str) -> TermProgram:
    """The two-word program of one coefficient (its input bound is the proof's)."""
    m, sh, vb = q.mantissa, q.shift, q.input_bound
    one_word = -(1 << 15) <= m < (1 << 15)
    vhb, vlb = (vb >> WORD) + 1, (1 << WORD) - 1  # |vh|, vl
    if one_word and abs(m) * vb <= fp.INT32_MAX:
        return TermProgram(q.name, "one", "one", m, sh, m, 0, {"v M": abs(m) * vb}, q.term_bound())
    if one_word:
        form, h, lo = "v2", m, m
        b = {"vh M": vhb * abs(m), "vl M": vlb * abs(m)}
        x, y = b["vh M"], b["vl M"]
    else:
        h, lo = split_mantissa(m)
        if vb <= SMALL_INPUT:
            form = "m2"
            b = {"v H": vb * abs(h), "v L": vb * abs(lo)}
            x, y = b["v H"], b["v L"]
        else:
            form = "mv2"
            b = {"v H": vb * abs(h), "vh L": vhb * abs(lo), "vl L": vlb * abs(lo)}
            b["v H + vh L"] = x = b["v H"] + b["vh L"]
            y = b["vl L"]
    # the term's bound as the interval analysis sees it: X and Y at their extremes apart (they
    # are not, M v is smaller: the sums of the step and the state invariant must allow this one)
    if sh >= WORD + 1 or (sh >= WORD and rounding == "floor"):
        comb = "hi"
        b["X + floor(Y / 2^15)"] = x + (y >> WORD) + 1
        tb = (b["X + floor(Y / 2^15)"] >> (sh - WORD)) + 1
    elif sh == WORD:
        comb = "mid"
        b["X + shr(Y, 15)"] = tb = x + (y >> WORD) + 1
    else:
        comb = "lo"
        b["X << (15 - SH)"] = x << (WORD - sh)
        b["(X << (15 - SH)) + shr(Y, SH)"] = tb = (x << (WORD - sh)) + (y >> sh) + 1
    return TermProgram(q.name, form, comb, m, sh, h, lo, b, max(tb, q.term_bound()))


def _coef_specs(c: ZohCoefficients, x_lsb: Fraction, u_lsb: Fraction, acc_lsb: Fraction, fx: int, phi: int,
                DB: int, psi_in: int, un_in: int, dd: int) -> list[tuple[str, str, Fraction, int, float, str]]:
    """(name, doc, K exactly in its units, input bound, physical value, unit) of every
    coefficient of the step, in the step's order; ``dd`` bounds K_DV's input dc - dc_prev."""
    F = Fraction
    fine = x_lsb / (1 << fx)
    dcb = DB << fx
    cs = F(c.c_s) / acc_lsb / phi  # acc per coarse unit of the clamped s: c_s at s = +-PHI
    if c.regime == "B":
        return [("K_F", "c_f: the fed-forward step to u", F(c.c_f) * fine / acc_lsb, dcb, c.c_f, "V/um"),
                ("K_S", "-c_s / phi: the clamped s to u", -cs, phi, -c.c_s / c.phi, "V/um")]
    g = F(c.gamma_f)
    return [
        ("K_G", "gamma_f: u_prev - psi to psi", g, psi_in, c.gamma_f, ""),
        ("K_A1", "(1 - gamma_f)/G0 - gamma_f r_m1: d1 to psi", ((1 - g) * F(c.inv_g0) - g * F(c.r_m[0])) * x_lsb / acc_lsb,
         DB, (1 - c.gamma_f) * c.inv_g0 - c.gamma_f * c.r_m[0], "V/um"),
        ("K_A2", "-gamma_f r_m2: d2 to psi", -g * F(c.r_m[1]) * x_lsb / acc_lsb, DB, -c.gamma_f * c.r_m[1], "V/um"),
        ("K_A3", "-gamma_f r_m3: du to psi", -g * F(c.r_m[2]) * u_lsb / acc_lsb, DB, -c.gamma_f * c.r_m[2], "V/V"),
        ("K_LI", "lambda_i: e to iota", F(c.lambda_i) * x_lsb / fine, DB, c.lambda_i, ""),
        ("K_S1", "lambda_v r_v1: d1 to s", F(c.lambda_v) * F(c.r_v[0]) * x_lsb / fine, DB, c.lambda_v * c.r_v[0], ""),
        ("K_S2", "lambda_v r_v2: d2 to s", F(c.lambda_v) * F(c.r_v[1]) * x_lsb / fine, DB, c.lambda_v * c.r_v[1], ""),
        ("K_S3", "lambda_v r_v3: du to s", F(c.lambda_v) * F(c.r_v[2]) * u_lsb / fine, DB, c.lambda_v * c.r_v[2],
         "um/V"),
        ("K_SV", "-lambda_v/T: dc_prev to s", -F(c.lambda_v_t), dcb, -c.lambda_v_t, "1"),
        ("K_SP", "lambda_p: e to s", F(c.lambda_p) * x_lsb / fine, DB, c.lambda_p, ""),
        ("K_B1", "c_v r_v1: d1 to u", F(c.c_v) * F(c.r_v[0]) * x_lsb / acc_lsb, DB, c.c_v * c.r_v[0], "V/um"),
        ("K_B2", "c_v r_v2: d2 to u", F(c.c_v) * F(c.r_v[1]) * x_lsb / acc_lsb, DB, c.c_v * c.r_v[1], "V/um"),
        ("K_B3", "c_v r_v3: du to u", F(c.c_v) * F(c.r_v[2]) * u_lsb / acc_lsb, DB, c.c_v * c.r_v[2], "V/V"),
        ("K_CI", "-c_i: e to u", -F(c.c_i) * x_lsb / acc_lsb, DB, -c.c_i, "V/um"),
        ("K_DV", "c_dv: dc - dc_prev to u", F(c.c_dv) * fine / acc_lsb, dd, c.c_dv, "V/um"),
        ("K_F", "c_f: dc to u", F(c.c_f) * fine / acc_lsb, dcb, c.c_f, "V/um"),
        ("K_S", "-c_s / phi: the clamped s to u", -cs, phi, -c.c_s / c.phi, "V/um"),
        ("K_LA", "lambda_A: the unfed jump to iota", F(c.lambda_a), 2 * dcb, c.lambda_a, ""),
        ("K_GI", "g: what the clamp removed to iota", F(c.g) * acc_lsb / fine, un_in, c.g, "um/V"),
    ]


def _lowest_terms(q: QCoef) -> QCoef:
    k = 0
    while q.mantissa and k < q.shift and not (q.mantissa >> k) & 1:
        k += 1
    return dataclasses.replace(q, mantissa=q.mantissa >> k, shift=q.shift - k) if k else q


def _term_bound(q: QCoef) -> int:
    return q.term_bound() if q.mantissa else 0


def plan_zoh_fixed(design: Design, fmt: FixedFormat, *, rounding: str = "nearest",
                   acc_bits: int | None = None, hdl: bool = False) -> ZohFixedPlan:
    """Scale, quantise and prove the fixed-point ZOH-law step for ``design`` in ``fmt``.

    The plan is frozen, so one serves every call with the same inputs: the search takes ~0.1 s
    (21 scales in exact fractions) and verify plans twice. Keyed by ``repr`` too, since designs
    that compare equal may still print differently (0.0 and -0.0, 1 and 1.0), and the plan
    carries its design into the files' header comment."""
    return _plan_zoh_fixed(repr(design), design, fmt, rounding, acc_bits, hdl)


@functools.lru_cache(maxsize=64)
def _plan_zoh_fixed(_shown: str, design: Design, fmt: FixedFormat, rounding: str,
                    acc_bits: int | None, hdl: bool = False) -> ZohFixedPlan:
    c = coefficients(design)
    acc_bits = accumulator(fmt, c.regime, acc_bits, hdl)
    fixed_options(fmt, acc_bits, rounding)
    n = fmt.frac_bits
    sc, lim = design.scaling, design.limits
    where = f"law zoh {fmt.name}"
    check_limits_carried(fmt, lim.u_min, lim.u_max, sc.u_fullscale)

    def at(f_u: int, fx: int) -> ZohFixedPlan | None:
        return _plan_at(design, fmt, rounding, c, f_u, fx, *_grid(c, sc, n, fx), where, acc_bits)

    fx = fine_bits(fmt, acc_bits)
    if acc_bits == 32 and c.regime == "A":
        # the two-word program: as many fine bits as the sums of s, iota and dc leave room for at
        # some scale of u (those sums hardly depend on it), then u's scale as below
        fx = next((f for f in range(FX_MAX, -1, -1)
                   if any(at(f_u, f) is not None for f_u in range(n, n + GUARD_BITS + 1))), 0)
    # The accumulator's scale: of F_u = n .. n + GUARD_BITS (bits below the output LSB), the
    # one whose proved per-step bound is smallest: a finer scale rounds less, but leaves the
    # coefficients of the widest inputs fewer mantissa bits within the terms.
    best = None
    for f_u in range(n, n + GUARD_BITS + 1):
        plan = at(f_u, fx)
        if plan is not None and (best is None or step_error_bound(plan) < step_error_bound(best)):
            best = plan
    if best is None:
        raise RepresentationError(
            f"{where}: no accumulator scale keeps every term of the step within {acc_bits} bits with at least the "
            f"output's {n} fraction bits; got the coefficients of regime {c.regime} at T = {design.T:g} s; expected "
            f"terms below 2^{TERM_BITS[acc_bits] - 1}. hint: a wider word (--fixed q31), a larger --x-fullscale or "
            "a lower --bandwidth")
    return best


def _grid(c: ZohCoefficients, sc, n: int, fx: int) -> tuple[int, int, int, int]:
    """(kappa, phi, phi_shift, i_max) on the fine grid of FX bits below the input LSB."""
    fine = Fraction(sc.x_fullscale) / (1 << n) / (1 << fx)
    kappa = math.floor(Fraction(c.kappa) / fine + Fraction(1, 2))
    # sat(s/phi) on a coarse grid of PHI_UNITS across phi: finer than the output needs (a unit is
    # 1/4 output LSB of c_s at the default scales), coarse enough that every unit of PHI shows
    phi_fine = Fraction(c.phi) / fine
    phi_shift = max(0, math.floor(math.log2(phi_fine / PHI_UNITS))) if phi_fine >= PHI_UNITS else 0
    phi = max(1, math.floor(phi_fine / (1 << phi_shift) + Fraction(1, 2)))
    i_max = math.ceil(Fraction(c.iota_max) / fine) if c.regime == "A" else 0
    return kappa, phi, phi_shift, i_max


def _plan_at(design: Design, fmt: FixedFormat, rounding: str, c: ZohCoefficients, f_u: int, fx: int, kappa: int,
             phi: int, phi_shift: int, i_max: int, where: str, acc_bits: int) -> ZohFixedPlan | None:
    """The plan with u in Q.f_u, or None where a term does not fit."""
    W, n = fmt.word, fmt.frac_bits
    sc, lim = design.scaling, design.limits
    x_lsb, u_lsb = Fraction(sc.x_fullscale) / (1 << n), Fraction(sc.u_fullscale) / (1 << n)
    DB = (1 << W) - 1
    A_MAX = (1 << (acc_bits - 1)) - 1
    two_word = acc_bits == 32 and c.regime == "A"
    # the two-word program checks each partial product and sum against int32 itself
    T_MAX = A_MAX if two_word else (1 << (TERM_BITS[acc_bits] - 1)) - 1
    mant, prod = (32, TWO_WORD_PRODUCT_BITS) if two_word else (MANT_BITS[acc_bits], TERM_BITS[acc_bits])
    acc_lsb = Fraction(sc.u_fullscale) / (1 << f_u)
    # K_DV's input dc - dc_prev is the step's clamp of jf - dc_prev to +-KAPPA (the hold within
    # +-DC_MAX never acts): the two-word program's bound, many bits tighter than |dc| + |dc_prev|;
    # the 64-bit program keeps the looser one, its mantissa's 32 bits all shown by the vectors
    dd = min(kappa, 2 * (DB << fx)) if two_word else 2 * (DB << fx)
    try:
        u_min_acc, u_max_acc = output_limits(lim.u_min, lim.u_max, sc.u_fullscale, fmt, f_u, where)
        u_acc = max(abs(u_min_acc), abs(u_max_acc))
        p_max = math.ceil(Fraction(c.psi_max) / acc_lsb) if c.regime == "A" else 0  # psi's clamp
        psi_in = p_max + u_acc
        specs = _coef_specs(c, x_lsb, u_lsb, acc_lsb, fx, phi, DB, psi_in, 0, dd)
        # |un| before K_GI is sized for it: the real terms, with room for their rounding (the
        # two-word program's terms as an interval analysis bounds them: 2^-14 more at most)
        slack = 2**-13 if two_word else 2**-20
        un_guess = math.ceil((p_max + sum(math.ceil(abs(K) * b) + 2 for name, _, K, b, _, _ in specs
                                          if name in _U_TERMS) + u_acc) * (1 + slack) + 64)
        specs = _coef_specs(c, x_lsb, u_lsb, acc_lsb, fx, phi, DB, psi_in, un_guess + u_acc, dd)
        # the two-word program: no mantissa bit below what moves its term by a unit at the largest
        # input (2^SH <= the input bound), so that every bit stored is one the output can show
        coefs = {name: quantise_coef(name, doc, K, bound, mant, prod, rounding, real, unit, where, **_HINT,
                                     mant_max=TWO_WORD_MANT_MAX if two_word else None,
                                     shift_max=max(bound, 1).bit_length() - 1 if two_word else None)
                 for name, doc, K, bound, real, unit in specs}
    except RepresentationError:
        return None
    if two_word:  # M 2^-SH with M's trailing zeros dropped is the same number and the same T(v), in fewer words
        coefs = {k: _lowest_terms(q) for k, q in coefs.items()}
    programs = {k: term_program(q, rounding) for k, q in coefs.items() if q.mantissa} if two_word else {}
    if any(b > A_MAX for p in programs.values() for b in p.bounds.values()):
        return None
    tb = {k: programs[k].term_bound if k in programs else _term_bound(q) for k, q in coefs.items()}
    dcb = DB << fx
    if c.regime == "B":
        un_bound = u_acc + tb["K_F"] + tb["K_S"]
        psi_sum = s_bound = iota_sum = 0
        s_reach = 2 * dcb  # s = (x_meas - x_ref) << FX + dc
        inner = [s_reach]
    else:
        psi_sum = p_max + tb["K_G"] + tb["K_A1"] + tb["K_A2"] + tb["K_A3"]
        un_bound = p_max + sum(tb[k] for k in _U_TERMS)
        if un_bound > un_guess:  # the rounding of the terms above the guess: a bug, never input
            raise AssertionError("zoh range analysis: |un| exceeds the bound its coefficient K_GI was sized for")
        s_bound = sum(tb[k] for k in ("K_S1", "K_S2", "K_S3", "K_SV", "K_SP")) + i_max + tb["K_LI"]
        iota_sum = i_max + tb["K_LI"] + tb["K_LA"] + tb["K_GI"]
        s_reach = s_bound
        inner = [psi_in, un_bound + u_acc, 2 * dcb]  # the inputs of K_G, K_GI and K_LA, formed in the accumulator
    products = [] if two_word else [q.product_bound for q in coefs.values()]
    if max(un_bound, psi_sum, s_bound, iota_sum, 2 * dcb + kappa, *inner, *products) > T_MAX:
        return None
    assert max(un_bound, psi_sum, s_bound, iota_sum) <= A_MAX
    notes = [f"regime {c.regime}; the sliding variable, the fed-forward step and the integral in 1/2^{fx} input LSB"]
    if two_word:
        notes.append("each term from 32-bit partial products: two-word mantissas (H 2^15 + L) and inputs where "
                     "one word is too few, combined exactly")
    return ZohFixedPlan(design=design, fmt=fmt, rounding=rounding, regime=c.regime, law=c, x_lsb=float(x_lsb),
                        u_lsb=float(u_lsb), fx=fx, f_u=f_u, dbound=DB, kappa=kappa, phi=phi, phi_shift=phi_shift,
                        sat_clamps=(s_reach >> phi_shift) + 1 > phi, p_max=p_max, i_max=i_max,
                        u_min_acc=u_min_acc, u_max_acc=u_max_acc, coefs=coefs, un_bound=un_bound, s_bound=s_bound,
                        iota_sum_bound=iota_sum, psi_sum_bound=psi_sum, notes=tuple(notes), acc_bits=acc_bits,
                        programs=programs)


# ----------------------------------------------------------------------------------------
# The primitives of the step, shared by the emitter and the integer reference
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ZohOps:
    wsub: str  # the difference of two words, widened
    mul: str  # signal * mantissa in the accumulator, proved to fit
    shr: str
    shl: str  # an exact left shift (proved not to saturate)
    add: str
    clamp: str
    out: str  # accumulator to the output word
    shr_floor: str  # the two-word program: floor(Y / 2^15), vh = floor(v / 2^15)
    lowbits: str  # the two-word program: vl = v mod 2^15


def zoh_ops(plan: ZohFixedPlan) -> ZohOps:
    W, r, A = plan.fmt.word, plan.rounding, plan.acc_bits
    if A == 32:
        out = {8: f"dsmc_shr_{r}_sat_i8", 16: f"dsmc_shr_{r}_sat_i16"}[W]
        mul = "dsmc_mul_fit_i32_i16"
    else:
        out = {8: f"dsmc_shr_{r}_sat_i8_i64", 16: f"dsmc_shr_{r}_sat_i16_i64", 32: f"dsmc_shr_{r}_sat_i32"}[W]
        mul = "dsmc_mul_fit_i64_i32"
    return ZohOps(wsub={8: "dsmc_wsub_i8", 16: "dsmc_wsub_i16", 32: "dsmc_wsub_i32"}[W], mul=mul,
                  shr=f"dsmc_shr_{r}_i{A}", shl=f"dsmc_shl_sat_i{A}", add=f"dsmc_add_i{A}", clamp=f"dsmc_clamp_i{A}",
                  out=out, shr_floor="dsmc_shr_floor_i32", lowbits="dsmc_lowbits_u16")


def limit_words(plan: ZohFixedPlan) -> tuple[int, int]:
    """The output limits as output words, within the word (init clamps u0 to them; the output's
    own saturation holds a limit of +full scale at the largest word)."""
    return (max(plan.u_min_acc >> plan.out_shift, plan.fmt.min_int),
            min(plan.u_max_acc >> plan.out_shift, plan.fmt.max_int))


STATE_A = ("x2", "x3", "xd_prev", "u_prev", "u_prev2", "dc_prev", "psi", "iota", "s")
STATE_B = ("xd_prev", "dc_prev", "u_acc")


class ZohFixedReference:
    """The generated fixed-point ZOH-law step in Python integers (``init`` / ``step`` / ``run``).

    ``ops``: ``fixed.primitives`` (ints) or a ``fixed.lanes.Lanes`` (int64 arrays, one
    element per independent run, :meth:`over_lanes`); the step is written once for both."""

    def __init__(self, plan: ZohFixedPlan, ops=fp):
        self.plan = plan
        self.ops = ops
        names = zoh_ops(plan)
        self._f = {name: getattr(ops, getattr(names, name)) for name in ZohOps.__dataclass_fields__}

    def over_lanes(self) -> "ZohFixedReference":
        return type(self)(self.plan, Lanes())

    def _t(self, name: str, v):
        q, f = self.plan.coefs[name], self._f
        if q.mantissa == 0:
            return v * 0
        pr = self.plan.programs.get(name)
        if pr is None or pr.form == "one":
            return f["shr"](f["mul"](v, q.mantissa), q.shift)
        return self._two_word(pr, v)

    def _two_word(self, pr: TermProgram, v):
        """T_K(v) by ``pr`` (TermProgram's docstring), the operations of the C in its order."""
        f, h, lo = self._f, pr.hi, pr.lo
        if pr.form != "m2":
            vh, vl = f["shr_floor"](v, WORD), f["lowbits"](v & fp.UINT32_MAX, WORD)
        if pr.form == "m2":
            x, y = f["mul"](v, h), f["mul"](v, lo)
        elif pr.form == "v2":
            x, y = f["mul"](vh, h), f["mul"](vl, lo)
        else:
            x, y = f["add"](f["mul"](v, h), f["mul"](vh, lo)), f["mul"](vl, lo)
        if pr.comb == "hi":
            return f["shr"](f["add"](x, f["shr_floor"](y, WORD)), pr.shift - WORD)
        if pr.comb == "mid":
            return f["add"](x, f["shr"](y, WORD))
        return f["add"](f["shl"](x, WORD - pr.shift), f["shr"](y, pr.shift))

    def _sat(self, s):
        """s on the grid of phi, clamped to +-PHI where |s| can pass it."""
        p, f = self.plan, self._f
        coarse = f["shr"](s, p.phi_shift)
        return f["clamp"](coarse, -p.phi, p.phi) if p.sat_clamps else coarse

    def init(self, x0, u0) -> None:
        p, o = self.plan, self.ops
        x0, u0 = o.ints(x0), o.ints(u0)
        lo, hi = limit_words(p)
        u0 = fp.select(u0 > hi, hi + 0 * u0, fp.select(u0 < lo, lo + 0 * u0, u0))
        self.xd_prev, self.dc_prev = x0, 0 * x0
        if p.regime == "A":
            self.x2 = self.x3 = x0
            self.u_prev = self.u_prev2 = u0
            self.psi = self._f["shl"](u0, p.out_shift)
            self.iota = self.s = 0 * x0
        else:
            self.u_acc = self._f["shl"](u0, p.out_shift)

    def step(self, x_meas, x_ref):
        p, f, o = self.plan, self._f, self.ops
        xm, xr = o.ints(x_meas), o.ints(x_ref)
        add, t = f["add"], self._t
        e = f["wsub"](xm, self.xd_prev)
        jump = f["wsub"](xr, self.xd_prev)
        jf = f["shl"](jump, p.fx)
        # clamp(jf, dc_prev - K, dc_prev + K) as dc_prev + clamp(jf - dc_prev, -K, K): constant
        # bounds (a clamp's precondition lo <= hi then holds for any analysis), and held within
        # +-DB << FX, where it stays anyway (|dc| <= max(|dc_prev|, |jf|)), for the same reason
        dd = f["clamp"](add(jf, -self.dc_prev), -p.kappa, p.kappa)  # dc - dc_prev
        dc = f["clamp"](add(self.dc_prev, dd), -p.dc_bound, p.dc_bound)
        if p.regime == "B":
            s = add(add(f["shl"](e, p.fx), -jf), dc)
            ss = self._sat(s)
            un = add(add(self.u_acc, t("K_F", dc)), t("K_S", ss))
            self.u_acc = f["clamp"](un, p.u_min_acc, p.u_max_acc)
            out = f["out"](self.u_acc, p.out_shift)
        else:
            d1 = f["wsub"](xm, self.x2)
            d2 = f["wsub"](self.x2, self.x3)
            du = f["wsub"](self.u_prev, self.u_prev2)
            psi = add(self.psi, t("K_G", add(f["shl"](self.u_prev, p.out_shift), -self.psi)))
            psi = add(add(add(psi, t("K_A1", d1)), t("K_A2", d2)), t("K_A3", du))
            psi = f["clamp"](psi, -p.p_max, p.p_max)
            iota1 = add(self.iota, t("K_LI", e))
            s = add(add(add(t("K_S1", d1), t("K_S2", d2)), t("K_S3", du)), t("K_SV", self.dc_prev))
            s = add(add(s, t("K_SP", e)), iota1)
            ss = self._sat(s)
            self.s = s
            un = add(add(add(psi, t("K_B1", d1)), t("K_B2", d2)), t("K_B3", du))
            un = add(add(add(un, t("K_CI", e)), t("K_DV", dd)), t("K_F", dc))
            un = add(un, t("K_S", ss))
            u = f["clamp"](un, p.u_min_acc, p.u_max_acc)
            iota = add(add(iota1, t("K_LA", add(jf, -dc))), t("K_GI", add(un, -u)))
            self.iota = f["clamp"](iota, -p.i_max, p.i_max)
            self.psi = psi
            out = f["out"](u, p.out_shift)
            self.x3, self.x2 = self.x2, xm
            self.u_prev2, self.u_prev = self.u_prev, out
        self.xd_prev, self.dc_prev = xr, dc
        return out

    def c_state(self) -> dict:
        return {name: getattr(self, name) for name in (STATE_A if self.plan.regime == "A" else STATE_B)}

    def run(self, x_meas, x_ref, x0: int = 0, u0: int = 0) -> np.ndarray:
        self.init(x0, u0)
        return np.array([self.step(a, b) for a, b in zip(x_meas, x_ref)], dtype=np.int64)


def state_bounds(plan: ZohFixedPlan) -> dict[str, tuple[int, int]]:
    """The state invariant (C names; the header orders the fields by size): init establishes it, step keeps it."""
    x = (plan.fmt.min_int, plan.fmt.max_int)
    uw = limit_words(plan)
    dc = (-plan.dc_bound, plan.dc_bound)
    if plan.regime == "B":
        return {"xd_prev": x, "dc_prev": dc, "u_acc": (plan.u_min_acc, plan.u_max_acc)}
    return {"x2": x, "x3": x, "xd_prev": x, "u_prev": uw, "u_prev2": uw, "dc_prev": dc,
            "psi": (-plan.p_max, plan.p_max), "iota": (-plan.i_max, plan.i_max), "s": (-plan.s_bound, plan.s_bound)}


def step_error_terms(plan: ZohFixedPlan) -> dict[str, float]:
    """The parts of :func:`step_error_bound` (V), by what they stand for."""
    r = 0.5 if plan.rounding == "nearest" else 1.0
    c, acc, fine = plan.law, plan.acc_lsb, plan.fine_lsb
    q = plan.coefs

    def err(name: str) -> float:  # the term's error in its own output units
        k = q[name]
        return k.abs_error * k.input_bound + (r if k.mantissa else 0.0)

    terms: dict[str, float] = {}
    coarse = fine * 2.0**plan.phi_shift
    sat_gain = abs(c.c_s) / (plan.phi * coarse)  # V per um of s, where sat is linear
    # kappa on the fine grid moves dc by 1/2 unit; phi on the coarse grid moves the knee by 1/2
    # unit, and s's own rounding onto that grid is one more rounding
    terms["kappa, phi"] = ((abs(c.c_f) + abs(c.c_dv)) * 0.5 * fine + abs(c.c_s) * 0.5 / plan.phi
                           + (abs(c.c_s) * r / plan.phi if plan.phi_shift else 0.0))
    if plan.regime == "B":
        terms.update({k: err(k) * acc for k in ("K_F", "K_S")})
        terms["s"] = sat_gain * 0.5 * fine  # dc's half unit in s
    else:
        psi_e = sum(err(k) for k in ("K_G", "K_A1", "K_A2", "K_A3"))
        terms["psi"] = psi_e * acc
        terms.update({k: err(k) * acc for k in ("K_B1", "K_B2", "K_B3", "K_CI", "K_DV", "K_F", "K_S")})
        s_e = sum(err(k) for k in ("K_LI", "K_S1", "K_S2", "K_S3", "K_SV", "K_SP"))
        terms["s"] = sat_gain * s_e * fine
    w = 1 << (plan.fmt.word - 1)
    hi, lo = min(plan.u_max_acc * acc, (w - 1) * plan.u_lsb), max(plan.u_min_acc * acc, -w * plan.u_lsb)
    lim = plan.design.limits
    terms["limits"] = max(abs(lim.u_max - hi), abs(lim.u_min - lo))
    terms["output"] = r * plan.u_lsb
    return terms


def step_error_bound(plan: ZohFixedPlan) -> float:
    """Bound on |u_fixed - u_law| (V) for one step from the same state: the law in float64
    (the regrouped form) given the integer state in physical units. Each term T_K(v) errs
    from K v by |M 2^-SH - K| |v|max plus one rounding; the sliding variable's errors reach
    u through sat, c_s/phi-Lipschitz; kappa and phi on the fine grid move dc and the knee by
    half a unit; the clamp is 1-Lipschitz and what the output can reach differs from the
    limits by ``limits``; then the output's rounding."""
    return sum(step_error_terms(plan).values())


def plan_summary_lines(plan: ZohFixedPlan) -> list[str]:
    lines = [f"fixed point: {plan.fmt.name} I/O, {plan.acc_bits}-bit accumulator, u in Q.{plan.f_u} "
             f"({plan.out_shift} guard bits), rounding {plan.rounding}; "
             f"kappa = {plan.kappa} in 1/2^{plan.fx} input LSB, phi = {plan.phi} in 2^{plan.phi_shift - plan.fx} "
             "input LSB"]
    for q in plan.coefficients():
        if q.mantissa:
            lines.append(f"{q.name} = {q.mantissa} >> {q.shift} ({q.doc.split(':')[0]}); rel err {q.rel_error:.1e}, "
                         f"{q.significant_bits} bits")
    lines.append(f"per-step bound against the float64 law from the same state: {step_error_bound(plan):.3g} V "
                 f"({step_error_bound(plan) / plan.u_lsb:.2f} output LSB)")
    return lines + list(plan.notes)
