"""Fixed-point ZOH law (``--law zoh --fixed FMT``): scaling, quantised constants, range proof
and the bit-exact integer reference.

The float law is the regrouped form of :class:`~dsmc_codegen.controllers.zoh.law.ZohCoefficients`.
The integer step (names are the C variables of the generated ``P_step``; every ``T_K(v)`` is
``shr(M_K * v, SH_K)``, an exact product by a 32-bit mantissa and one rounded shift, in a
64-bit accumulator; ``fine`` units are x LSB * 2^-FX, ``acc`` units u_fullscale * 2^-F_u):

    e     = x_meas - xd_prev,  jump = x_ref - xd_prev             x LSB, |.| <= DB = 2^W - 1
    dc    = dc_prev + clamp((jump << FX) - dc_prev, +-KAPPA)      fine: the fed-forward step
  regime A (the velocity in the sliding variable):
    d1 = x_meas - x2, d2 = x2 - x3, du = u_prev - u_prev2          x LSB, x LSB, output LSB
    psi   = clamp(psi + T_G((u_prev << OUT) - psi) + T_A1(d1) + T_A2(d2) + T_A3(du), +-P_MAX)  acc
    iota1 = iota + T_LI(e)                                         fine (iota = lambda_i eps)
    s     = T_S1(d1) + T_S2(d2) + T_S3(du) + T_SV(dc_prev) + T_SP(e) + iota1                fine
    un    = psi + T_B1(d1) + T_B2(d2) + T_B3(du) + T_CI(e) + T_DV(dc - dc_prev) + T_F(dc)
            + T_S(clamp(s, +-PHI))                                                          acc
    u     = clamp(un, U_MIN, U_MAX);  iota = clamp(iota1 + T_LA((jump << FX) - dc) + T_GI(un - u), +-I_MAX)
  regime B (the DC-gain model):
    s     = (e << FX) - ((jump << FX) - dc);  u = clamp(u_acc + T_F(dc) + T_S(clamp(s, +-PHI)), U_MIN, U_MAX)
    return sat_W(shr(u, OUT))

Exactly zero increment at rest: every position and output enters as a difference (d1, d2, du,
e, jump) and the perturbation filter as T_G(u_prev - psi), so at rest (all differences 0, iota 0)
psi only moves toward u_prev and the output word stays u_prev, whatever the constants round to.

The range proof: every product |M| * bound fits int64 (each at most 2^59, so that a sum of up
to eight terms and a state fits too), psi and iota are held by their clamps (bounds far beyond
what a physical signal reaches: they only make the invariant true for every input word), dc by
induction (|dc| <= max(|dc_prev|, |jump << FX|) <= DB << FX). Checked here, in the C's static
asserts, and on every recorded trace by the lanes' precondition check.
"""

from __future__ import annotations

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

# The accumulator: 64 bits for regime A (its velocity terms need 20+ significant bits per
# coefficient; a two-word 32-bit path is not built), and for 32-bit words; regime B, two terms of
# modest range, fits 32 bits on 8/16-bit words, where 64-bit arithmetic is a library call.
ACC_BITS = 64
GUARD_BITS = 20
PHI_UNITS = 1 << 15  # the boundary layer's width in units of the clamped s, at least (where phi allows)
# Every product and term at most 2^(TERM_BITS - 1) in magnitude, so that a sum of eight of them and a
# state fits the accumulator; mantissas of half the accumulator (the multiply is acc x half -> acc).
TERM_BITS = {64: 60, 32: 30}
MANT_BITS = {64: 32, 32: 16}


def accumulator(fmt: FixedFormat, regime: str, acc_bits: int | None) -> int:
    """The accumulator width: ``acc_bits`` if given and possible, else 32 for regime B on 8/16-bit
    words, 64 otherwise (the one-line error for a 32-bit accumulator where the law needs 64)."""
    if acc_bits is None:
        return 32 if regime == "B" and fmt.word <= 16 else 64
    if acc_bits == 32 and (regime == "A" or fmt.word == 32):
        why = ("regime A's velocity terms need 20+ significant bits per coefficient (a two-word 32-bit path is "
               "not built)" if regime == "A" else f"{fmt.name}'s 33-bit differences need 64")
        raise DsmcError(f"--acc: the ZOH law's fixed-point step here has a 64-bit accumulator: {why}; got --acc 32; "
                        "expected --acc 64 or no --acc")
    return acc_bits
_U_TERMS = ("K_B1", "K_B2", "K_B3", "K_CI", "K_DV", "K_F", "K_S")  # the terms of un beside psi
_HINT = {"what": "ZOH-law coefficient", "hint": "a wider word (--fixed q31) or a larger --x-fullscale"}


def fine_bits(fmt: FixedFormat, acc_bits: int = 64) -> int:
    """FX: fraction bits below the input LSB for the reference step, the integral and the
    sliding variable (a 16-bit input LSB of 2 nm is coarser than lambda_i e or kappa at fast T;
    a 32-bit one is not, and a 32-bit accumulator has no room for them)."""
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

    @property
    def fine_lsb(self) -> float:
        return self.x_lsb * 2.0**-self.fx

    @property
    def dc_bound(self) -> int:
        return self.dbound << self.fx

    def coefficients(self) -> list[QCoef]:
        return list(self.coefs.values())


def _coef_specs(c: ZohCoefficients, x_lsb: Fraction, u_lsb: Fraction, acc_lsb: Fraction, fx: int, phi: int,
                DB: int, psi_in: int, un_in: int) -> list[tuple[str, str, Fraction, int, float, str]]:
    """(name, doc, K exactly in its units, input bound, physical value, unit) of every
    coefficient of the step, in the step's order."""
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
        ("K_DV", "c_dv: dc - dc_prev to u", F(c.c_dv) * fine / acc_lsb, 2 * dcb, c.c_dv, "V/um"),
        ("K_F", "c_f: dc to u", F(c.c_f) * fine / acc_lsb, dcb, c.c_f, "V/um"),
        ("K_S", "-c_s / phi: the clamped s to u", -cs, phi, -c.c_s / c.phi, "V/um"),
        ("K_LA", "lambda_A: the unfed jump to iota", F(c.lambda_a), 2 * dcb, c.lambda_a, ""),
        ("K_GI", "g: what the clamp removed to iota", F(c.g) * acc_lsb / fine, un_in, c.g, "um/V"),
    ]


def _term_bound(q: QCoef) -> int:
    return q.term_bound() if q.mantissa else 0


def plan_zoh_fixed(design: Design, fmt: FixedFormat, *, rounding: str = "nearest",
                   acc_bits: int | None = None) -> ZohFixedPlan:
    """Scale, quantise and prove the fixed-point ZOH-law step for ``design`` in ``fmt``.

    The plan is frozen, so one serves every call with the same inputs: the search takes ~0.1 s
    (21 scales in exact fractions) and verify plans twice. Keyed by ``repr`` too, since designs
    that compare equal may still print differently (0.0 and -0.0, 1 and 1.0), and the plan
    carries its design into the files' header comment."""
    return _plan_zoh_fixed(repr(design), design, fmt, rounding, acc_bits)


@functools.lru_cache(maxsize=64)
def _plan_zoh_fixed(_shown: str, design: Design, fmt: FixedFormat, rounding: str,
                    acc_bits: int | None) -> ZohFixedPlan:
    c = coefficients(design)
    acc_bits = accumulator(fmt, c.regime, acc_bits)
    fixed_options(fmt, acc_bits, rounding)
    n = fmt.frac_bits
    sc, lim = design.scaling, design.limits
    where = f"law zoh {fmt.name}"
    check_limits_carried(fmt, lim.u_min, lim.u_max, sc.u_fullscale)
    fx = fine_bits(fmt, acc_bits)
    fine = Fraction(sc.x_fullscale) / (1 << n) / (1 << fx)
    kappa = math.floor(Fraction(c.kappa) / fine + Fraction(1, 2))
    # sat(s/phi) on a coarse grid of PHI_UNITS across phi: finer than the output needs (a unit is
    # 1/4 output LSB of c_s at the default scales), coarse enough that every unit of PHI shows
    phi_fine = Fraction(c.phi) / fine
    phi_shift = max(0, math.floor(math.log2(phi_fine / PHI_UNITS))) if phi_fine >= PHI_UNITS else 0
    phi = max(1, math.floor(phi_fine / (1 << phi_shift) + Fraction(1, 2)))
    i_max = math.ceil(Fraction(c.iota_max) / fine) if c.regime == "A" else 0
    # The accumulator's scale: of F_u = n .. n + GUARD_BITS (bits below the output LSB), the
    # one whose proved per-step bound is smallest: a finer scale rounds less, but leaves the
    # coefficients of the widest inputs fewer mantissa bits within the 59-bit terms.
    best = None
    for f_u in range(n, n + GUARD_BITS + 1):
        plan = _plan_at(design, fmt, rounding, c, f_u, fx, kappa, phi, phi_shift, i_max, where, acc_bits)
        if plan is not None and (best is None or step_error_bound(plan) < step_error_bound(best)):
            best = plan
    if best is None:
        raise RepresentationError(
            f"{where}: no accumulator scale keeps every term of the step within 64 bits with at least the output's "
            f"{n} fraction bits; got the coefficients of regime {c.regime} at T = {design.T:g} s; expected terms "
            "below 2^59. hint: a wider word (--fixed q31), a larger --x-fullscale or a lower --bandwidth")
    return best


def _plan_at(design: Design, fmt: FixedFormat, rounding: str, c: ZohCoefficients, f_u: int, fx: int, kappa: int,
             phi: int, phi_shift: int, i_max: int, where: str, acc_bits: int) -> ZohFixedPlan | None:
    """The plan with u in Q.f_u, or None where a term does not fit."""
    W, n = fmt.word, fmt.frac_bits
    sc, lim = design.scaling, design.limits
    x_lsb, u_lsb = Fraction(sc.x_fullscale) / (1 << n), Fraction(sc.u_fullscale) / (1 << n)
    DB = (1 << W) - 1
    A_MAX = (1 << (acc_bits - 1)) - 1
    T_MAX = (1 << (TERM_BITS[acc_bits] - 1)) - 1
    acc_lsb = Fraction(sc.u_fullscale) / (1 << f_u)
    try:
        u_min_acc, u_max_acc = output_limits(lim.u_min, lim.u_max, sc.u_fullscale, fmt, f_u, where)
        u_acc = max(abs(u_min_acc), abs(u_max_acc))
        p_max = math.ceil(Fraction(c.psi_max) / acc_lsb) if c.regime == "A" else 0  # psi's clamp
        psi_in = p_max + u_acc
        specs = _coef_specs(c, x_lsb, u_lsb, acc_lsb, fx, phi, DB, psi_in, 0)
        # |un| before K_GI is sized for it: the real terms, with room for their rounding
        un_guess = math.ceil((p_max + sum(math.ceil(abs(K) * b) + 2 for name, _, K, b, _, _ in specs
                                          if name in _U_TERMS) + u_acc) * (1 + 2**-20) + 64)
        specs = _coef_specs(c, x_lsb, u_lsb, acc_lsb, fx, phi, DB, psi_in, un_guess + u_acc)
        coefs = {name: quantise_coef(name, doc, K, bound, MANT_BITS[acc_bits], TERM_BITS[acc_bits], rounding, real,
                                     unit, where, **_HINT)
                 for name, doc, K, bound, real, unit in specs}
    except RepresentationError:
        return None
    tb = {k: _term_bound(q) for k, q in coefs.items()}
    if c.regime == "B":
        un_bound = u_acc + tb["K_F"] + tb["K_S"]
        psi_sum = s_bound = iota_sum = 0
        s_reach = 2 * (DB << fx)  # s = (x_meas - x_ref) << FX + dc
    else:
        psi_sum = p_max + tb["K_G"] + tb["K_A1"] + tb["K_A2"] + tb["K_A3"]
        un_bound = p_max + sum(tb[k] for k in _U_TERMS)
        if un_bound > un_guess:  # the rounding of the terms above the guess: a bug, never input
            raise AssertionError("zoh range analysis: |un| exceeds the bound its coefficient K_GI was sized for")
        s_bound = sum(tb[k] for k in ("K_S1", "K_S2", "K_S3", "K_SV", "K_SP")) + i_max + tb["K_LI"]
        iota_sum = i_max + tb["K_LI"] + tb["K_LA"] + tb["K_GI"]
        s_reach = s_bound
    if max(un_bound, psi_sum, s_bound, iota_sum, *(q.product_bound for q in coefs.values())) > T_MAX:
        return None
    assert max(un_bound, psi_sum, s_bound, iota_sum) <= A_MAX
    notes = [f"regime {c.regime}; the sliding variable, the fed-forward step and the integral in 1/2^{fx} input LSB"]
    return ZohFixedPlan(design=design, fmt=fmt, rounding=rounding, regime=c.regime, law=c, x_lsb=float(x_lsb),
                        u_lsb=float(u_lsb), fx=fx, f_u=f_u, dbound=DB, kappa=kappa, phi=phi, phi_shift=phi_shift,
                        sat_clamps=(s_reach >> phi_shift) + 1 > phi, p_max=p_max, i_max=i_max,
                        u_min_acc=u_min_acc, u_max_acc=u_max_acc, coefs=coefs, un_bound=un_bound, s_bound=s_bound,
                        iota_sum_bound=iota_sum, psi_sum_bound=psi_sum, notes=tuple(notes), acc_bits=acc_bits)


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
                  out=out)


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
        q = self.plan.coefs[name]
        if q.mantissa == 0:
            return v * 0
        return self._f["shr"](self._f["mul"](v, q.mantissa), q.shift)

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
        dc = f["clamp"](add(self.dc_prev, f["clamp"](add(jf, -self.dc_prev), -p.kappa, p.kappa)),
                        -p.dc_bound, p.dc_bound)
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
            un = add(add(add(un, t("K_CI", e)), t("K_DV", add(dc, -self.dc_prev))), t("K_F", dc))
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
