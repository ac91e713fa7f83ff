"""Fixed-point scaling, coefficient quantisation and range analysis. Stage three.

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

from .discretise import law_coefficients
from .errors import DsmcError, RepresentationError
from .formats import FixedFormat, c_int_type
from .model import Design

ROUNDINGS = ("nearest", "floor")
GROUPINGS = ("ed", "di")  # ed: c_e e + c_d (xd - x1);  di: c_d (xd - xd_prev) - c_i e
MIN_SIGNIFICANT_BITS = 8  # a coefficient keeping fewer bits than this is refused
MIN_GUARD_BITS = 4  # u_prev keeps at least this many bits below the output LSB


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


@dataclass(frozen=True)
class FixedPlan:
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

    @property
    def out_shift(self) -> int:
        return self.f_u - self.fmt.frac_bits

    @property
    def acc_lsb(self) -> float:
        return self.design.scaling.u_fullscale * 2.0**-self.f_u

    @property
    def x_range(self) -> float:
        """The largest |x| an input can carry, um."""
        return self.x_lsb * (1 << (self.fmt.word - 1))


def _quantise_coef(name: str, doc: str, K: float, input_bound: int, mant_bits: int, acc_bits: int,
                   rounding: str, unit_real: float, unit: str, where: str,
                   hint: str = "use a wider word (--fixed q31), --acc 64, or a smaller --u-fullscale") -> QCoef:
    """Largest shift such that |M| fits the mantissa type and |M| * input_bound fits the
    accumulator: the most significant bits within the accumulator's headroom."""
    m_max = (1 << (mant_bits - 1)) - 1
    m_lim = min(m_max, ((1 << (acc_bits - 1)) - 1) // max(input_bound, 1))
    exact = Fraction(K)
    if K == 0.0:
        return QCoef(name, doc, K, 0, 0, c_int_type(mant_bits), input_bound, unit_real, unit)
    if m_lim < 1 or abs(exact) > m_lim:
        raise RepresentationError(
            f"{where}: coefficient {name} = {unit_real:.6g} {unit} is too large for this format; got "
            f"{abs(K):.6g} output units per input unit, expected at most {m_lim}. hint: raise "
            "--u-fullscale, lower --x-fullscale, or use --acc 64")
    shift = 0
    while shift < acc_bits - 2 and abs(round_rule(exact * 2 ** (shift + 1), rounding)) <= m_lim:
        shift += 1
    mantissa = round_rule(exact * 2**shift, rounding)
    q = QCoef(name, doc, K, mantissa, shift, c_int_type(mant_bits), input_bound, unit_real, unit)
    if q.significant_bits < MIN_SIGNIFICANT_BITS:
        raise RepresentationError(
            f"{where}: coefficient {name} = {unit_real:.6g} {unit} keeps {q.significant_bits} significant "
            f"bits; got mantissa {mantissa} >> {shift} (its input needs {input_bound.bit_length()} bits); expected at "
            f"least {MIN_SIGNIFICANT_BITS}. hint: {hint}")
    return q


def plan_fixed(design: Design, fmt: FixedFormat, *, acc_bits: int | None = None, rounding: str = "nearest",
               grouping: str | None = None) -> FixedPlan:
    """Scale, quantise and prove the fixed-point step for ``design`` in ``fmt``."""
    if rounding not in ROUNDINGS:
        raise DsmcError(f"--rounding: unknown mode; got {rounding!r}; expected nearest or floor")
    W = fmt.word
    if acc_bits is None:
        acc_bits = 64 if W == 32 else 32
    if acc_bits not in (32, 64):
        raise DsmcError(f"--acc: unsupported accumulator width; got {acc_bits}; expected 32 or 64")
    if W == 32 and acc_bits == 32:
        raise DsmcError(f"--acc: a 32-bit accumulator cannot hold the 33-bit differences of {fmt.name} "
                        "inputs; got --acc 32; expected --acc 64 for 32-bit words")
    if grouping is None:
        return min((plan_fixed(design, fmt, acc_bits=acc_bits, rounding=rounding, grouping=g) for g in GROUPINGS),
                   key=lambda p: predicted_step_error(p))
    if grouping not in GROUPINGS:
        raise DsmcError(f"--grouping: unknown grouping; got {grouping!r}; expected one of {', '.join(GROUPINGS)}")
    sc, lim, g = design.scaling, design.limits, design.gains
    n = fmt.frac_bits
    x_lsb = sc.x_fullscale * 2.0**-n
    u_lsb = sc.u_fullscale * 2.0**-n
    u_top = (1 << (W - 1)) * u_lsb  # what the output word can carry, V
    for where, v in (("limits.u_min", lim.u_min), ("limits.u_max", lim.u_max)):
        if abs(v) > u_top:
            raise RepresentationError(f"{where}: {v:g} V is outside what {fmt.name} can carry with u_fullscale = "
                                      f"{sc.u_fullscale:g} V; got |{v:g}| V; expected at most {u_top:g} V. hint: "
                                      "raise --u-fullscale")
    c = law_coefficients(design)
    diff_bits = 64 if W == 32 else 32
    mant_bits = 16 if acc_bits == 32 else 32
    dbound = (1 << W) - 1  # |difference of two W-bit inputs|
    where = f"{fmt.name}/acc{acc_bits}"

    # sat(s/phi) in Q.swf. Beyond |s| >= phi + lambda_p |e|max the switching term is
    # saturated whatever e does, so eps is held there (anti-windup) - and eps then fits.
    swf = 15 if acc_bits == 32 else 30
    if g.lambda_i > 0:
        eps_real = (g.phi + g.lambda_p * 2 * (1 << (W - 1)) * x_lsb) / g.lambda_i
        eps_bound = min(math.ceil(eps_real / x_lsb), (1 << (diff_bits - 1)) - 1 - dbound)
    else:
        eps_bound = 0
    k_sw = x_lsb / g.phi * 2**swf
    sw_terms = [(_quantise_coef("K_P", "lambda_p x_lsb 2^swf / phi: e to sw", g.lambda_p * k_sw, dbound, mant_bits,
                                acc_bits, rounding, g.lambda_p, "", where), "e")]
    if eps_bound:
        sw_terms.append((_quantise_coef("K_I", "lambda_i x_lsb 2^swf / phi: eps to sw", g.lambda_i * k_sw,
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
        u_terms.append((_quantise_coef(name, doc, K, bound, mant_bits, acc_bits, rounding, k, unit, where), sig))
    u_min_acc = math.ceil(Fraction(lim.u_min) / Fraction(sc.u_fullscale) * 2**f_u)
    u_max_acc = math.floor(Fraction(lim.u_max) / Fraction(sc.u_fullscale) * 2**f_u)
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


def predicted_step_error(plan: FixedPlan, include_output: bool = True) -> float:
    """Bound on |u_fixed - u_float| for one step from the same state, V.

    Coefficient error times the largest input of each term, plus one rounding of each
    shift (1/2 LSB nearest, 1 LSB floor) in the accumulator, plus the error of sw
    (its coefficients and rounding) times c_s, plus the output rounding (1/2 or 1
    output LSB) when ``include_output``.
    """
    r = 0.5 if plan.rounding == "nearest" else 1.0
    acc_lsb = plan.acc_lsb
    sw_err = sum(q.abs_error * q.input_bound for q, _ in plan.sw_terms) + r * len(plan.sw_terms)
    err = 0.0
    for q, sig in plan.u_terms:
        err += (q.abs_error * q.input_bound + r) * acc_lsb
        if sig == "sw":
            err += abs(q.stored) * min(sw_err, 2.0 * 2**plan.swf) * acc_lsb
    if include_output:
        err += r * plan.u_lsb
    return err
