"""The DSMC's fixed-point plan: scaling, coefficient quantisation and range analysis.

From a validated design and a fixed-point format this builds a :class:`FixedPlan`:
every signal's integer range, every coefficient as mantissa + shift, the accumulator
format of u, and a proof that no operation overflows its type. Both the emitter and
the integer reference consume the plan, so they cannot disagree on a constant.

The step it plans (integers; all names are C variables of the generated step):

    e      = x_meas - xd_prev                        x LSB, |e| <= 2^W - 1
    eps    = clamp(eps + e, -E, E)                   x LSB (anti-windup bound E)
    sw     = clamp(P(e) + I(eps), -2^SWF, 2^SWF)     sat(s/phi) in Q.SWF
    u_acc  = u_prev + Te(e) + Td(x_ref - x_meas) + Tb(x2 - x_meas) + Tm(x3 - x2) + Ts(sw)
             (or Td(x_ref - xd_prev) + Ti(e) in place of Te + Td: see GROUPINGS)
    u_prev = clamp(u_acc, U_MIN, U_MAX)              u in Q.F_u of u_fullscale
    return   sat_W(shr_round(u_prev, F_u - n))

with each T(v) = shr_round(M * v, sh): an exact widening product by the mantissa M
followed by one right shift with the chosen rounding.

Grouping ``sig`` (the default wherever its range proof holds) plans the same law for
small cores, where every product is a library call and every shift a loop:

    e      = x_meas - xd_prev
    eps_i  = clamp(eps_i + K_SI e, -K_SI E, K_SI E)  = K_SI eps, exactly (eps_i is the state)
    sws    = clamp(shr_round(K_SP e + eps_i, n_s), -C_S, C_S)      = -c_s sat(s/phi)
    lin    = M_XR x_ref + M_XP xd_prev + M_X1 x_meas + M_X2 x2 + M_X3 x3   (sum of M = 0)
    u_acc  = u_prev + shr_round(lin, n_l) + sws

The increment is written per signal, so every product is W x W bits (the differences
of the other groupings need W + 1); the mantissas share one shift and sum to exactly
zero, so the increment at rest is exactly zero. The switching gain c_s moves into the
clamp (c_s sat(s/phi) = clamp(c_s s/phi, -c_s, c_s)), which saves the third product of
the sliding path, and eps is carried already multiplied by its mantissa, so the 22-bit
eps is never multiplied. Seven products and three shifts per step in place of nine
products and nine shifts; the price is that small coefficients share the common scale
(their absolute error stays below 2^-n_l accumulator LSB per input LSB, see the report).

Grouping ``wide`` (16-bit words, 32-bit accumulator) is sig with each per-signal mantissa in
two 16-bit words, for fast sampling, where sig's mantissas at shift 0 are too coarse
(:func:`_plan_wide`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

from ...design.discretise import eps_max, law_coefficients
from ...design.model import Design
from ...errors import DsmcError, RepresentationError
from ...fixed.formats import FixedFormat, c_int_type
from ...fixed.quantise import (MIN_SIGNIFICANT_BITS, AccumulatorScale, QCoef, check_limits_carried, fixed_options,
                               output_limits, quantise_coef, round_rule)

GROUPINGS = ("sig", "ed", "di")  # sig: per signal, one scale (above); ed: c_e e + c_d (xd - x1);
#                                 di: c_d (xd - xd_prev) - c_i e
# ... and wide: sig with two-word mantissas, for 16-bit words with a 32-bit accumulator only
# (_plan_wide), so it is not among the groupings every format and accumulator can try.
ALL_GROUPINGS = GROUPINGS + ("wide",)
WIDE_SPLIT = 13  # wide: M = H 2^13 + L; |L| <= 3 2^12 after the words are balanced to sum to zero each,
#                   so that five products x L (|x| <= 2^15) sum in 32 bits
WIDE_FRAC_MAX = 16  # wide: u_frac keeps the n_w bits the sum's shifts drop in a uint16_t: n_w <= 16
MIN_GUARD_BITS = 4  # u_prev keeps at least this many bits below the output LSB
# The accuracy the default program must reach: the per-step bound within about one output LSB.
# With round-to-nearest that is <= 1.1 LSB including the output's own 1/2 LSB, i.e. 0.6 LSB of
# arithmetic error; with floor the output rounding costs 1 LSB, so the same 0.6 on top of it.
# The paper point (sig/32, 0.56) is inside it; at T = 1 ms and 10 ms sig/32 is not (0.62 and
# 0.71), and wide/32 (0.01-0.02) costs 1.6-1.8x sig's cycles on the AVR and 1.3x on the M0.
ARITHMETIC_BAR_LSB = 0.6
# Below one LSB of a 20-bit converter (the finest that drive piezo amplifiers) an error cannot
# reach the actuator: for 32-bit words the bar is counted in those LSB, not the word's own
# (which are 2^11 times finer, and would warn of nanovolts).
FINEST_CONVERTER_BITS = 20


@dataclass(frozen=True)
class FixedPlan(AccumulatorScale):
    design: Design
    fmt: FixedFormat
    acc_bits: int  # 32 or 64
    rounding: str
    grouping: str
    diff_ctype: str  # type of e and the differences
    acc_ctype: str  # type of u_prev, eps, products
    mant_ctype: str
    x_lsb: float  # um per input LSB
    u_lsb: float  # V per output LSB
    f_u: int  # fraction bits of u_prev (of u_fullscale)
    swf: int  # fraction bits of sw
    eps_bound: int  # E, in x LSB
    u_min_acc: int
    u_max_acc: int
    sw_terms: tuple[tuple[QCoef, str], ...]  # (coefficient, signal) of sat's argument
    u_terms: tuple[tuple[QCoef, str], ...]  # (coefficient, signal) of the increment
    acc_bound: int  # |u_prev + sum of terms| <= this, proved
    sw_pre_bound: int
    saturating: bool  # the increment sum needs saturating adds (no proof of range)
    notes: tuple[str, ...] = field(default=())
    # grouping "sig" only: the common shifts, the switching clamp and eps_i's bound
    lin_shift: int = 0  # n_l: shift of the per-signal sum
    sw_shift: int = 0  # n_s: shift of K_SP e + eps_i
    sw_clamp: int = 0  # C_S = c_s in accumulator LSB
    eps_i_bound: int = 0  # |K_SI| E
    # grouping "wide" only: the low words of the per-signal mantissas (u_terms hold the high
    # words), their split point and the bound of hi + floor(lo / 2^split)
    lo_terms: tuple[tuple[QCoef, str], ...] = ()
    lo_shift: int = 0  # S = WIDE_SPLIT
    hi_bound: int = 0
    # wide: C_F, c_s at the sliding path's scale (2^-sw_shift of u_prev's LSB). The switching
    # term is clamped there, before its shift, and the bits the shift drops join u_frac, so
    # c_s is held to 2^-sw_shift of an accumulator LSB, not rounded to one (at 20 us c_s is
    # 4.6 accumulator LSB: rounded to 5 it drifted an open-loop replay by 367 output LSB)
    sw_clamp_fine: int = 0

    @property
    def layout(self) -> str:
        """"signals" for sig and wide (per-signal increment, eps_i state, clamp of c_s); "terms"."""
        return "signals" if self.grouping in ("sig", "wide") else "terms"

    @property
    def wide(self) -> bool:
        return self.grouping == "wide"

    @property
    def wide_shift(self) -> int:
        """wide: n_w = lin_shift + lo_shift, the scale of the full mantissas M_i, of lo and of
        u_frac (the bits the sum's two floors drop)."""
        return self.lin_shift + self.lo_shift

    @property
    def eps_state_bound(self) -> int:
        """The anti-windup bound of the eps state as stored (eps_i = K_SI eps for sig)."""
        return self.eps_i_bound if self.layout == "signals" else self.eps_bound

    @property
    def x_range(self) -> float:
        """The largest |x| an input can carry, um."""
        return self.x_lsb * (1 << (self.fmt.word - 1))


def plan_fixed(design: Design, fmt: FixedFormat, *, acc_bits: int | None = None, rounding: str = "nearest",
               grouping: str | None = None, hdl: bool = False) -> FixedPlan:
    """Scale, quantise and prove the fixed-point step for ``design`` in ``fmt``. ``hdl``: for
    the Verilog backend, which builds every grouping but wide (its datapath has one word per
    mantissa): the default skips wide, and asking for it is refused."""
    if grouping is None:
        return choose_program(design, fmt, acc_bits, rounding, hdl)
    if hdl and grouping == "wide":
        raise DsmcError("--grouping: the Verilog backend has no wide datapath; got --grouping wide with --backend "
                        "verilog; expected sig, ed or di. hint: --acc 64 keeps the bound at fast sampling")
    acc_bits = fixed_options(fmt, acc_bits, rounding)
    W = fmt.word
    if grouping not in ALL_GROUPINGS:
        raise DsmcError(f"--grouping: unknown grouping; got {grouping!r}; expected one of {', '.join(ALL_GROUPINGS)}")
    sc, lim, g = design.scaling, design.limits, design.gains
    n = fmt.frac_bits
    x_lsb = sc.x_fullscale * 2.0**-n
    u_lsb = sc.u_fullscale * 2.0**-n
    check_limits_carried(fmt, lim.u_min, lim.u_max, sc.u_fullscale)
    c = law_coefficients(design)
    diff_bits = 64 if W == 32 else 32
    mant_bits = 16 if acc_bits == 32 else 32
    dbound = (1 << W) - 1  # |difference of two W-bit inputs|
    where = f"{fmt.name}/acc{acc_bits}"

    # sat(s/phi) in Q.swf. Beyond |s| >= phi + lambda_p |e|max the switching term is
    # saturated whatever e does, so eps is held there (anti-windup) - and eps then fits.
    swf = 15 if acc_bits == 32 else 30
    if g.lambda_i > 0:
        eps_real = eps_max(design, (1 << (W - 1)) * x_lsb)  # the one definition, shared with the float step
        eps_bound = min(math.ceil(eps_real / x_lsb), (1 << (diff_bits - 1)) - 1 - dbound)
    else:
        eps_bound = 0
    if grouping == "wide":
        return _plan_wide(design, fmt, acc_bits, rounding, eps_bound, dbound, diff_bits, where)
    if grouping == "sig":
        return _plan_signals(design, fmt, acc_bits, rounding, eps_bound, dbound, mant_bits, diff_bits, where)
    k_sw = x_lsb / g.phi * 2**swf
    sw_terms = [(quantise_coef("K_P", "lambda_p x_lsb 2^swf / phi: e to sw", g.lambda_p * k_sw, dbound, mant_bits,
                                acc_bits, rounding, g.lambda_p, "", where), "e")]
    if eps_bound:
        sw_terms.append((quantise_coef("K_I", "lambda_i x_lsb 2^swf / phi: eps to sw", g.lambda_i * k_sw,
                                        eps_bound, mant_bits, acc_bits, rounding, g.lambda_i, "", where,
                                        hint="use --acc 64; eps must reach (phi + lambda_p |e|max) / lambda_i "
                                             "before sat() saturates, so a small lambda_i needs a wide eps"), "eps"))
    sw_terms = [t for t in sw_terms if t[0].mantissa != 0 or t[0].real != 0]
    sw_pre_bound = sum(q.term_bound() for q, _ in sw_terms)
    if sw_pre_bound > (1 << (acc_bits - 1)) - 1:
        raise RepresentationError(f"{where}: the sliding function overflows the accumulator; got a bound of "
                                  f"{sw_pre_bound}; expected < 2^{acc_bits - 1}. hint: --acc 64")

    # The increment, in V per input unit, with the signal each multiplies.
    if grouping == "ed":
        u_specs = [("K_E", "c_e = kbar lambda_p/(lambda_a dbar)", c.c_e, "e", dbound, "V/um"),
                   ("K_D", "c_d = kbar/dbar", c.c_d, "d_ref", dbound, "V/um")]
    else:
        u_specs = [("K_D", "c_d = kbar/dbar", c.c_d, "d_refp", dbound, "V/um"),
                   ("K_I_E", "-c_i = -kbar lambda_i/(lambda_a dbar)", -c.c_i, "e", dbound, "V/um")]
    u_specs += [("K_B", "-c_b = -bbar/dbar", -c.c_b, "d_x2", dbound, "V/um"),
                ("K_M", "-c_m = -mbar/dbar", -c.c_m, "d_x3", dbound, "V/um"),
                ("K_S", "-c_s = -lambda_s/dbar", -c.c_s, "sw", 1 << swf, "V")]
    # Real-valued bound of |u_prev| + sum |terms| in units of u_fullscale; the
    # accumulator's fraction bits f_u are the most that keep it below 2^(acc-1).
    per_unit = {"V/um": x_lsb, "V": 2.0**-swf}
    real_bound = max(abs(lim.u_min), abs(lim.u_max)) / sc.u_fullscale + sum(
        abs(k) * per_unit[unit] * bound / sc.u_fullscale for _, _, k, _, bound, unit in u_specs)
    f_u = math.floor(math.log2(((1 << (acc_bits - 1)) - 64) / real_bound))
    # ... and no more than lets every coefficient fit its mantissa with a shift >= 0.
    m_max = (1 << (mant_bits - 1)) - 1
    for _, _, k, _, bound, unit in u_specs:
        if k:
            f_u = min(f_u, math.floor(math.log2(min(m_max, ((1 << (acc_bits - 1)) - 1) // bound)
                                                * sc.u_fullscale / (abs(k) * per_unit[unit]))))
    f_u = min(f_u, acc_bits - 2)
    saturating = False
    notes = []
    if f_u < n + MIN_GUARD_BITS:
        f_u = n + MIN_GUARD_BITS
        saturating = True
        notes.append(f"the increment cannot be proved to fit {acc_bits} bits with {MIN_GUARD_BITS} guard bits; "
                     "the sum saturates instead")
    acc_lsb = sc.u_fullscale * 2.0**-f_u
    u_terms = []
    for name, doc, k, sig, bound, unit in u_specs:
        K = k * per_unit[unit] / acc_lsb
        u_terms.append((quantise_coef(name, doc, K, bound, mant_bits, acc_bits, rounding, k, unit, where), sig))
    u_min_acc, u_max_acc = output_limits(lim.u_min, lim.u_max, sc.u_fullscale, fmt, f_u, where)
    acc_bound = max(abs(u_min_acc), abs(u_max_acc)) + sum(q.term_bound() for q, _ in u_terms)
    if acc_bound > (1 << (acc_bits - 1)) - 1 and not saturating:
        raise AssertionError("range analysis: bound exceeds the accumulator after choosing f_u")  # a bug, not input
    for q, _ in u_terms:
        if q.product_bound > (1 << (acc_bits - 1)) - 1:
            raise AssertionError(f"range analysis: product {q.name} exceeds the accumulator")
    return FixedPlan(design=design, fmt=fmt, acc_bits=acc_bits, rounding=rounding, grouping=grouping,
                     diff_ctype=c_int_type(diff_bits), acc_ctype=c_int_type(acc_bits),
                     mant_ctype=c_int_type(mant_bits), x_lsb=x_lsb, u_lsb=u_lsb, f_u=f_u, swf=swf,
                     eps_bound=eps_bound, u_min_acc=u_min_acc, u_max_acc=u_max_acc, sw_terms=tuple(sw_terms),
                     u_terms=tuple(u_terms), acc_bound=acc_bound, sw_pre_bound=sw_pre_bound,
                     saturating=saturating, notes=tuple(notes))


def output_rounding_lsb(rounding: str) -> float:
    return 0.5 if rounding == "nearest" else 1.0


def bar_lsb(rounding: str) -> float:
    """The accuracy bar of the per-step bound, output LSB, output rounding included (1.1 for nearest)."""
    return output_rounding_lsb(rounding) + ARITHMETIC_BAR_LSB


def bar_volts(plan: "FixedPlan") -> float:
    """The bar in V: :func:`bar_lsb` of the output LSB, or of a 20-bit converter's LSB over the
    same full scale where the word is finer (32-bit words)."""
    lsb = max(plan.u_lsb, plan.design.scaling.u_fullscale * 2.0**-(FINEST_CONVERTER_BITS - 1))
    return bar_lsb(plan.rounding) * lsb


def bound_lsb(plan: "FixedPlan") -> float:
    """The plan's per-step bound (output rounding included), in output LSB."""
    return predicted_step_error(plan) / plan.u_lsb


def meets_bar(plan: "FixedPlan") -> bool:
    return predicted_step_error(plan) <= bar_volts(plan)


def program_tiers(fmt: FixedFormat, acc_bits: int | None) -> list[tuple[int, tuple[str, ...]]]:
    """The programs of a format in cost order: sig with a 32-bit accumulator (seven W x W
    products, three shifts), then for 16-bit words wide (twelve 16 x 16 products, four shifts:
    measured 1.9-2.0x the paper point's cycles on the AVR in its 8-bit shape, 1.3x its
    instructions on the M0: bench/design_space.py --cycles), then ed or di with 32 bits (nine products and shifts: 2.4x on the AVR, 1.5x on
    the M0), then sig, ed or di with 64 bits (6-8x on AVR and M0: 64-bit products are
    library calls there; the only accumulator of 32-bit words). ``acc_bits`` given: only its
    tiers."""
    accs = [acc_bits] if acc_bits is not None else ([64] if fmt.word == 32 else [32, 64])
    tiers: list[tuple[int, tuple[str, ...]]] = []
    for a in accs:
        if a == 32:
            tiers += [(32, ("sig",))] + ([(32, ("wide",))] if fmt.word == 16 else []) + [(32, ("ed", "di"))]
        else:
            tiers += [(64, GROUPINGS)]
    return tiers


def choose_program(design: Design, fmt: FixedFormat, acc_bits: int | None, rounding: str,
                   hdl: bool = False) -> "FixedPlan":
    """The default program: the first tier of :func:`program_tiers` that holds a plan within
    the accuracy bar (the smallest bound of a tier's plans, as before); if none does,
    the plan with the smallest bound of all (the report and the console then warn). A
    grouping whose range cannot be proved is skipped (RepresentationError); if none can be
    planned, the refusal of the last grouping tried at the first accumulator width is raised
    (di's at 32 bits: its hint names the fix). ``hdl``: without wide (see :func:`plan_fixed`)."""
    fixed_options(fmt, acc_bits, rounding)  # the option errors first, as for an explicit program
    plans, refusals = [], []
    for acc, groupings in program_tiers(fmt, acc_bits):
        tier = []
        for g in (g for g in groupings if not (hdl and g == "wide")):
            try:
                tier.append(plan_fixed(design, fmt, acc_bits=acc, rounding=rounding, grouping=g))
            except RepresentationError as exc:
                refusals.append((acc, exc))
        if tier:
            best = min(tier, key=lambda p: (predicted_step_error(p), p.grouping == "sig"))
            if meets_bar(best):
                return best
            plans.append(best)
    if not plans:
        first = program_tiers(fmt, acc_bits)[0][0]
        raise [exc for acc, exc in refusals if acc == first][-1]
    return min(plans, key=predicted_step_error)  # min keeps the first (cheapest) of equal bounds


def _fits(v: int, bits: int) -> bool:
    return v <= (1 << (bits - 1)) - 1


def _sum_to_zero(reals: list[Fraction], rounding: str) -> list[int]:
    """Round each exact value by the constant rule, then move the fewest mantissas by one,
    those whose rounding left them farthest from their value, until the sum is zero.
    The values sum to exactly zero, so at most len(reals) - 1 moves are needed; the
    choice minimises the sum of |mantissa - value| among integer vectors with zero sum."""
    m = [round_rule(v, rounding) for v in reals]
    r = sum(m)
    step = -1 if r > 0 else 1
    while r != 0:
        # the cost of moving m_i by `step`; ties: the earlier signal
        i = min(range(len(m)), key=lambda j: (abs(m[j] + step - reals[j]) - abs(m[j] - reals[j]), j))
        m[i] += step
        r += step
    return m


def _per_signal_specs(design: Design) -> list[tuple[str, str, Fraction, str]]:
    """The increment written per signal, exactly (V/um): (name, meaning, coefficient, signal)
    for grouping sig and wide; the coefficients sum to zero.
    increment = c_d (xd - xdp) - c_i (x1 - xdp) - c_b (x2 - x1) - c_m (x3 - x2)."""
    c = law_coefficients(design)
    cd, ci, cb, cm = (Fraction(v) for v in (c.c_d, c.c_i, c.c_b, c.c_m))
    return [("XR", "c_d: x_ref (xd_k)", cd, "x_ref"),
            ("XP", "c_i - c_d: xd_prev (xd_k-1)", ci - cd, "xd_prev"),
            ("X1", "c_b - c_i: x_meas (x_k-1)", cb - ci, "x_meas"),
            ("X2", "c_m - c_b: x2 (x_k-2)", cm - cb, "x2"),
            ("X3", "-c_m: x3 (x_k-3)", -cm, "x3")]


def _plan_signals(design: Design, fmt: FixedFormat, acc_bits: int, rounding: str, eps_bound: int, dbound: int,
                  mant_bits: int, diff_bits: int, where: str) -> FixedPlan:
    """Grouping ``sig``: see the module docstring. Raises RepresentationError where the
    range cannot be proved with a common scale (the caller then falls back to ed/di)."""
    sc, lim = design.scaling, design.limits
    W, n = fmt.word, fmt.frac_bits
    x_lsb = sc.x_fullscale * 2.0**-n
    u_lsb = sc.u_fullscale * 2.0**-n
    xbound = 1 << (W - 1)  # |x| of an input word
    top = (1 << (acc_bits - 1)) - 1
    m_max = (1 << (mant_bits - 1)) - 1
    lin_specs = [(f"K_{name}", doc, k, sig) for name, doc, k, sig in _per_signal_specs(design)]
    c_s = Fraction(law_coefficients(design).c_s)

    # u_prev's fraction bits: the most that keep |u| + |increment| + c_s below 2^(A-1),
    # and let the largest per-signal coefficient fit the mantissa at shift 0.
    real_bound = (max(abs(lim.u_min), abs(lim.u_max)) + sum(abs(float(k)) for _, _, k, _ in lin_specs) * x_lsb
                  * xbound + abs(float(c_s))) / sc.u_fullscale
    f_u = math.floor(math.log2((top - 64) / real_bound))
    kmax = max(abs(float(k)) for _, _, k, _ in lin_specs)
    if kmax:
        f_u = min(f_u, math.floor(math.log2(m_max * sc.u_fullscale / (kmax * x_lsb))))
    f_u = min(f_u, acc_bits - 2)
    if f_u < n + MIN_GUARD_BITS:
        raise RepresentationError(f"{where}: grouping sig cannot keep {MIN_GUARD_BITS} guard bits below the output "
                                  f"LSB; got {f_u - n}; expected at least {MIN_GUARD_BITS}. hint: --grouping di "
                                  "or --acc 64")
    to_acc = Fraction(x_lsb) * 2**f_u / Fraction(sc.u_fullscale)  # V/um -> accumulator LSB per input LSB
    K_lin = [k * to_acc for _, _, k, _ in lin_specs]

    # n_l: the largest common shift at which every mantissa fits and the sum is provable
    def lin_at(shift):
        return _sum_to_zero([k * 2**shift for k in K_lin], rounding)

    n_l = 0
    while n_l < acc_bits - 2:
        m = lin_at(n_l + 1)
        if max(map(abs, m)) > m_max or not _fits(sum(map(abs, m)) * xbound, acc_bits):
            break
        n_l += 1
    m_lin = lin_at(n_l)
    if max(map(abs, m_lin)) > m_max or not _fits(sum(map(abs, m_lin)) * xbound, acc_bits):
        raise RepresentationError(f"{where}: grouping sig: the per-signal sum does not fit {acc_bits} bits; got "
                                  f"sum |M| x |x| = {sum(map(abs, m_lin)) * xbound}; expected < 2^{acc_bits - 1}. "
                                  "hint: --grouping di")
    mant_ct = c_int_type(mant_bits)
    u_terms = tuple((QCoef(name, doc, float(K), mm, n_l, mant_ct, xbound, float(k), "V/um"), sig)
                    for (name, doc, k, sig), K, mm in zip(lin_specs, K_lin, m_lin))

    sw_terms, n_s, sw_clamp, eps_i_bound, sw_pre_bound, E = _sliding_path(
        design, f_u, to_acc, eps_bound, dbound, m_max, acc_bits, rounding, mant_ct, where)
    u_min_acc, u_max_acc = output_limits(lim.u_min, lim.u_max, sc.u_fullscale, fmt, f_u, where)
    acc_bound = (max(abs(u_min_acc), abs(u_max_acc)) + (sum(map(abs, m_lin)) * xbound >> n_l) + 1 + sw_clamp)
    if not _fits(acc_bound, acc_bits):
        raise RepresentationError(f"{where}: grouping sig: the increment does not fit {acc_bits} bits; got "
                                  f"{acc_bound}; expected < 2^{acc_bits - 1}. hint: --grouping di")
    return FixedPlan(design=design, fmt=fmt, acc_bits=acc_bits, rounding=rounding, grouping="sig",
                     diff_ctype=c_int_type(diff_bits), acc_ctype=c_int_type(acc_bits), mant_ctype=mant_ct,
                     x_lsb=x_lsb, u_lsb=u_lsb, f_u=f_u, swf=0, eps_bound=E, u_min_acc=u_min_acc,
                     u_max_acc=u_max_acc, sw_terms=tuple(sw_terms), u_terms=u_terms, acc_bound=acc_bound,
                     sw_pre_bound=sw_pre_bound, saturating=False, lin_shift=n_l, sw_shift=n_s, sw_clamp=sw_clamp,
                     eps_i_bound=eps_i_bound)


def _plan_wide(design: Design, fmt: FixedFormat, acc_bits: int, rounding: str, eps_bound: int, dbound: int,
               diff_bits: int, where: str) -> FixedPlan:
    """Grouping ``wide``: sig's step with each per-signal mantissa in two words, for 16-bit
    words and a 32-bit accumulator where sig's 16-bit mantissas are too coarse (fast T:
    they grow as 1/T^2 and nearly cancel, so their rounding times a full-scale input
    dominates). M_i = H_i 2^S + L_i (S = WIDE_SPLIT; the H_i and the L_i each sum to zero), and

        hi  = sum H_i x_i                  (int32, proved)
        lo  = u_frac + sum L_i x_i         (int32, proved: sum |L_i| 2^15 + 2^n_w < 2^31)
        lin = floor((hi + floor(lo / 2^S)) / 2^(n_w - S))   = floor((u_frac + sum M_i x_i) / 2^n_w)

    exactly, and the n_w bits the two floors drop are u_frac's next value (u_prev's fraction,
    a state): the increment is not rounded at all (n_w <= 16), so no rounding integrates in
    u_prev over the steps. Every product is 16 x 16 -> 32 bits and the
    mantissas have up to 29 significant bits. The M_i sum to exactly zero, so the increment at
    rest is exactly zero. u_prev's fraction bits are the most at which the sums are provable
    (floor(hi / 2^(n_w - S)) is within +-((hi_bound >> (n_w - S)) + 1), as the
    rounding was); the sliding path is sig's."""
    sc, lim = design.scaling, design.limits
    W, n = fmt.word, fmt.frac_bits
    if W != 16 or acc_bits != 32:
        raise RepresentationError(f"{where}: grouping wide is the 16-bit-word program with a 32-bit accumulator; "
                                  f"got {fmt.name} with --acc {acc_bits}; expected q15 (or Q.n of 16 bits) with "
                                  "--acc 32. hint: --grouping sig or di")
    S = WIDE_SPLIT
    x_lsb = sc.x_fullscale * 2.0**-n
    u_lsb = sc.u_fullscale * 2.0**-n
    xbound = 1 << (W - 1)
    m_max = (1 << 15) - 1
    lin_specs = _per_signal_specs(design)
    c_s = Fraction(law_coefficients(design).c_s)

    def split(K, n_w):
        """The zero-sum mantissas at 2^n_w, split, and the proved bounds; None if they do not fit."""
        M = _sum_to_zero([k * 2**n_w for k in K], rounding)
        H = [math.floor(Fraction(m, 1 << S) + Fraction(1, 2)) for m in M]  # L in [-2^(S-1), 2^(S-1))
        L = [m - (h << S) for m, h in zip(M, H)]
        # The high words to a zero sum too (then so are the low ones, as the M are): each
        # word sum is then a sum of differences x_i - x_k-1, which the 8-bit shape forms.
        # |sum H| <= 2 (five roundings by at most 1/2); each move takes the word whose L
        # ends smallest, so |L| <= 3 2^(S-1).
        while sum(H):
            step = 1 if sum(H) > 0 else -1
            j = min(range(len(H)), key=lambda i: (abs(L[i] + (step << S)), i))
            H[j] -= step
            L[j] += step << S
        if max(map(abs, H)) > m_max or max(map(abs, L)) > m_max:
            return None
        lo_bound = sum(map(abs, L)) * xbound + 2 * ((1 << n_w) - 1)  # lo opens with u_frac and sw's fraction, each < 2^n_w
        if not _fits(lo_bound, acc_bits):
            return None
        hi_bound = sum(map(abs, H)) * xbound + (lo_bound >> S) + 1
        return (M, H, L, hi_bound) if _fits(hi_bound, acc_bits) else None

    for f_u in range(acc_bits - 2, n + MIN_GUARD_BITS - 1, -1):
        to_acc = Fraction(x_lsb) * 2**f_u / Fraction(sc.u_fullscale)
        K = [k * to_acc for _, _, k, _ in lin_specs]
        u_min_acc, u_max_acc = output_limits(lim.u_min, lim.u_max, sc.u_fullscale, fmt, f_u, where)
        sw_clamp = round_rule(abs(c_s) * 2**f_u / Fraction(sc.u_fullscale), "nearest")
        # n_w: the finest scale (largest shift > S) at which the words fit and the sum is provable
        n_w, found = S + 1, None
        while n_w <= WIDE_FRAC_MAX:
            got = split(K, n_w)
            if got is None:
                break
            found, n_w = (n_w, got), n_w + 1
        if found is None:
            continue
        n_w, (M, H, L, hi_bound) = found
        # the switching term's whole part, floor(C / 2^n_s), is at most c_s rounded plus 1
        acc_bound = max(abs(u_min_acc), abs(u_max_acc)) + (hi_bound >> (n_w - S)) + 1 + sw_clamp + 1
        if _fits(acc_bound, acc_bits):
            break
    else:
        raise RepresentationError(f"{where}: grouping wide cannot keep {MIN_GUARD_BITS} guard bits below the output "
                                  f"LSB with a provable sum; got fewer; expected at least {MIN_GUARD_BITS}. hint: "
                                  "--acc 64")
    mant_ct = c_int_type(16)
    u_terms = tuple((QCoef(f"H_{name}", f"{doc}, high word", float(k * to_acc), h, n_w - S, mant_ct, xbound,
                           float(k), "V/um"), sig) for (name, doc, k, sig), h in zip(lin_specs, H))
    lo_terms = tuple((QCoef(f"L_{name}", f"{doc}, low word", float(k * to_acc), l, n_w, mant_ct, xbound,
                            float(k), "V/um"), sig) for (name, doc, k, sig), l in zip(lin_specs, L))
    sw_terms, n_s, sw_clamp, eps_i_bound, sw_pre_bound, E = _sliding_path(
        design, f_u, to_acc, eps_bound, dbound, m_max, acc_bits, rounding, mant_ct, where)
    # beyond INT32_MAX the clamp cannot bind (|K_SP e + eps_i| <= sw_pre_bound < 2^31)
    sw_clamp_fine = min(round_rule(abs(c_s) * 2**(f_u + n_s) / Fraction(sc.u_fullscale), "nearest"), (1 << 31) - 1)
    return FixedPlan(design=design, fmt=fmt, acc_bits=acc_bits, rounding=rounding, grouping="wide",
                     diff_ctype=c_int_type(diff_bits), acc_ctype=c_int_type(acc_bits), mant_ctype=mant_ct,
                     x_lsb=x_lsb, u_lsb=u_lsb, f_u=f_u, swf=0, eps_bound=E, u_min_acc=u_min_acc,
                     u_max_acc=u_max_acc, sw_terms=sw_terms, u_terms=u_terms, acc_bound=acc_bound,
                     sw_pre_bound=sw_pre_bound, saturating=False, lin_shift=n_w - S, sw_shift=n_s,
                     sw_clamp=sw_clamp, eps_i_bound=eps_i_bound, lo_terms=lo_terms, lo_shift=S, hi_bound=hi_bound,
                     sw_clamp_fine=sw_clamp_fine)


def wide_mantissas(plan: FixedPlan) -> list[int]:
    """wide: the full mantissas M_i = H_i 2^S + L_i, at 2^(lin_shift + S)."""
    return [(h.mantissa << plan.lo_shift) + lo.mantissa for (h, _), (lo, _) in zip(plan.u_terms, plan.lo_terms)]


def _sliding_path(design: Design, f_u: int, to_acc: Fraction, eps_bound: int, dbound: int, m_max: int,
                  acc_bits: int, rounding: str, mant_ct: str, where: str):
    """The switching term of sig and wide at u_prev's Q.f_u: (sw_terms, n_s, C_S, |K_SI| E,
    the bound of K_SP e + eps_i, E). Raises RepresentationError where it cannot be proved."""
    g = design.gains
    sc = design.scaling
    c_s = Fraction(law_coefficients(design).c_s)
    # The switching term in accumulator LSB: -c_s sat(s/phi) = clamp(-(c_s/phi) s, -c_s, c_s).
    sw_clamp = round_rule(abs(c_s) * 2**f_u / Fraction(sc.u_fullscale), "nearest")
    kp_real = -c_s * Fraction(g.lambda_p) / Fraction(g.phi) * to_acc
    ki_real = -c_s * Fraction(g.lambda_i) / Fraction(g.phi) * to_acc
    E = eps_bound if g.lambda_i > 0 else 0

    def sw_at(shift):
        mp = round_rule(kp_real * 2**shift, rounding)
        mi = round_rule(ki_real * 2**shift, rounding) if E else 0
        ok = (abs(mp) <= m_max and abs(mi) <= m_max and _fits(abs(mi) * (E + dbound), acc_bits)
              and _fits(abs(mp) * dbound + abs(mi) * E, acc_bits))
        return mp, mi, ok

    n_s = 0
    while n_s < acc_bits - 2 and sw_at(n_s + 1)[2]:
        n_s += 1
    # A byte-aligned shift costs nothing on 8-bit cores (bytes move, no bit passes): with a
    # 32-bit accumulator (the small-core path) take the multiple of 8 below n_s where the
    # sliding mantissas still hold their gains to 2^-9 relative (what 9 significant bits
    # guarantee at worst); barrel shifters do not care.
    n8 = n_s - n_s % 8
    if acc_bits == 32 and n8 >= 8 and n8 != n_s:
        mp8, mi8, ok8 = sw_at(n8)
        close = all(abs(Fraction(m, 1 << n8) - k) <= abs(k) / 512 for m, k in ((mp8, kp_real), (mi8, ki_real))
                    if k != 0)
        if ok8 and close:
            n_s = n8
    mp, mi, ok = sw_at(n_s)
    hint = "use --acc 64 (or --grouping di)"
    if not ok:
        raise RepresentationError(f"{where}: grouping sig: the sliding path does not fit {acc_bits} bits; got "
                                  f"|K_SP| = {abs(mp)}, |K_SI| (E + |e|) = {abs(mi) * (E + dbound)}; expected "
                                  f"< 2^{acc_bits - 1}. hint: {hint}")
    sw_terms = [(QCoef("K_SP", "-c_s lambda_p / phi: e to the switching term", float(kp_real), mp, n_s, mant_ct,
                       dbound, -float(c_s) * g.lambda_p / g.phi, "V/um"), "e")]
    if E:
        sw_terms.append((QCoef("K_SI", "-c_s lambda_i / phi: eps to the switching term", float(ki_real), mi, n_s,
                               mant_ct, E, -float(c_s) * g.lambda_i / g.phi, "V/um"), "eps_i"))
    for q, _ in sw_terms:  # few bits are refused unless the gain is still held to 2^-9 (byte shift above)
        if q.real and q.significant_bits < MIN_SIGNIFICANT_BITS and q.rel_error > 2.0**-9:
            raise RepresentationError(
                f"{where}: coefficient {q.name} = {q.unit_real:.6g} {q.unit} keeps {q.significant_bits} significant "
                f"bits; got mantissa {q.mantissa} >> {q.shift}; expected at least {MIN_SIGNIFICANT_BITS}. hint: "
                f"{hint}; eps must reach (phi + lambda_p |e|max) / lambda_i before sat() saturates")
    eps_i_bound = abs(mi) * E
    sw_pre_bound = abs(mp) * dbound + eps_i_bound
    return tuple(sw_terms), n_s, sw_clamp, eps_i_bound, sw_pre_bound, E


def predicted_step_error(plan: FixedPlan, include_output: bool = True) -> float:
    """Bound on |u_fixed - u_float| for one step from the same state, V.

    Coefficient error times the largest input of each term, plus one rounding of each
    shift (1/2 LSB nearest, 1 LSB floor) in the accumulator, plus the error of sw
    (its coefficients and rounding) times c_s, plus the output rounding (1/2 or 1
    output LSB) when ``include_output``.
    """
    r = 0.5 if plan.rounding == "nearest" else 1.0
    acc_lsb = plan.acc_lsb
    if plan.layout == "signals":
        # |sum_i (M_i 2^-n_l - K_i) x_i| <= sum_i |..| |x|max, one rounding of the sum; the
        # clamp is 1-Lipschitz, so the switching term errs by at most its argument's error
        # (coefficients x input bounds, one rounding) plus the rounding of C_S itself.
        if plan.wide:  # the full mantissas at 2^n_w against the exact K; the sum is not rounded
            # (the bits its shifts drop go to u_frac)
            scale = 2.0 ** plan.wide_shift
            lin = sum(abs(m / scale - q.real) * q.input_bound
                      for m, (q, _) in zip(wide_mantissas(plan), plan.u_terms))
        else:
            lin = sum(q.abs_error * q.input_bound for q, _ in plan.u_terms) + r
        cs_exact = abs(law_coefficients(plan.design).c_s) / acc_lsb
        if plan.wide:  # clamped at 2^-n_s of an LSB, its fraction carried (a floor below 2^-n_w where n_s > n_w)
            cs = plan.sw_clamp_fine / 2.0**plan.sw_shift
            r_sw = 2.0**-plan.wide_shift if plan.sw_shift > plan.wide_shift else 0.0
        else:
            cs, r_sw = float(plan.sw_clamp), r
        sw = min(sum(q.abs_error * q.input_bound for q, _ in plan.sw_terms) + r_sw, 2.0 * cs)
        err = (lin + sw + abs(cs - cs_exact)) * acc_lsb
        return err + (r * plan.u_lsb if include_output else 0.0)
    sw_err = sum(q.abs_error * q.input_bound for q, _ in plan.sw_terms) + r * len(plan.sw_terms)
    err = 0.0
    for q, sig in plan.u_terms:
        err += (q.abs_error * q.input_bound + r) * acc_lsb
        if sig == "sw":
            err += abs(q.stored) * min(sw_err, 2.0 * 2**plan.swf) * acc_lsb
    if include_output:
        err += r * plan.u_lsb
    return err
