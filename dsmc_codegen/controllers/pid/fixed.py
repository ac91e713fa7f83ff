"""Fixed-point PID of eq. (31): quantisation plan, range proof and bit-exact integer reference.

The float law is :class:`~dsmc_codegen.controllers.pid.reference.PidReference` with its default
convention (Ki*T sum(e), Kd (e_k - e_k-1), aligned error, conditional-integration
anti-windup, output clamp). The integer step it plans (names are the C variables of the
generated ``P_step``):

    e     = xd_prev - x_meas                         x LSB, |e| <= DB = 2^W - 1
    de    = e - e_prev                               x LSB, |de| <= 2 DB
    pd    = P(e) + D(de)                             u in Q.F_u of u_fullscale
    acc   = pd + I(S)                                the output if S does not take e
    if not ((acc >= U_MAX and e > 0) or (acc <= U_MIN and e < 0)):
        S   = S + e                                  x LSB (the sum of errors)
        acc = pd + I(S)
    e_prev = e;  xd_prev = x_ref
    return   sat_W(shr_round(clamp(acc, U_MIN, U_MAX), F_u - n))

with each T(v) = shr_round(M * v, sh): an exact product by the mantissa M, then one right
shift with the chosen rounding, exactly the DSMC's coefficient scheme (fixed/quantise.py). Only
primitives of ``c_runtime/dsmc_fixed.h`` are used; here they are their integer twins from
:mod:`dsmc_codegen.fixed.primitives`, called in the order the template emits them.

Why the integral S cannot overflow (the anti-windup bound, proved for the quantised
coefficients, not the real ones): let PD be the proved bound of |pd| and
S* = S_MAX - DB. For S >= S*, I(S) >= floor(M_I S* / 2^sh) >= PD + max(U_MAX, -U_MIN)
(checked in :func:`plan_pid_fixed` and again by a static assert in the C), so
acc >= U_MAX and S does not take a positive e; S therefore only grows while S < S*, to at
most S* - 1 + DB < S_MAX; the negative side is symmetric (floor(x + 1/2) <= ceil(x)).
``init`` clamps its preset into [-S_MAX, S_MAX], so |S| <= S_MAX for ever. Every product
is then bounded by |M| times its input bound, every sum by the sum of term bounds, and
each of those is checked against the accumulator here and by a static assert in the C.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from ...design.model import Design
from ...errors import RepresentationError
from ...fixed import primitives as fp
from ...fixed.lanes import Lanes
from ...fixed.formats import FixedFormat, c_int_type
from ...fixed.quantise import (AccumulatorScale, QCoef, check_limits_carried, fixed_options,  # one rule for every kind
                               output_limits, quantise_coef)

PID_CONVENTION = "ki_T"  # the only convention generated as C (PidReference's default)
_PID = {"what": "PID coefficient", "hint": "--acc 64 or a wider word (--fixed q31)"}


@dataclass(frozen=True)
class PidFixedPlan(AccumulatorScale):
    design: Design
    fmt: FixedFormat
    acc_bits: int
    rounding: str
    diff_ctype: str  # e, de
    acc_ctype: str  # pd, acc, S
    mant_ctype: str
    x_lsb: float
    u_lsb: float
    f_u: int  # fraction bits of the accumulator (of u_fullscale)
    dbound: int  # |e| <= dbound
    kp: QCoef  # e -> acc
    kd: QCoef  # de -> acc
    ki: QCoef | None  # S -> acc (None: no integral term, Ki = 0)
    kinv: QCoef | None  # u0 (output LSB) -> S, the bumpless preset of init
    s_max: int  # |S| <= s_max
    s_star: int  # S >= s_star cannot grow (and <= -s_star cannot shrink)
    hold_target: int  # floor(M_I s_star / 2^sh) >= hold_target = pd_bound + max(U_MAX, -U_MIN, 0)
    u_min_acc: int
    u_max_acc: int
    pd_bound: int  # |pd| <= this
    acc_bound: int  # |pd + I(S)| <= this
    notes: tuple[str, ...] = field(default=())

    def coefficients(self) -> list[QCoef]:
        return [q for q in (self.kp, self.kd, self.ki, self.kinv) if q is not None]

    @property
    def preset_bound(self) -> int:
        """|K_INV u0 >> sh| + 1 for every output word u0: a bound on init's preset."""
        if self.kinv is None:
            return 0
        return ((abs(self.kinv.mantissa) << (self.fmt.word - 1)) >> self.kinv.shift) + 1

    @property
    def init_clamped(self) -> bool:
        """Whether init must clamp its preset into [-S_MAX, S_MAX]: not where every output
        word's preset is within it already (then the clamp could never act)."""
        return self.ki is not None and self.preset_bound > self.s_max


def per_sample_gains(design: Design) -> tuple[float, float, float]:
    """(Kp, Ki T, Kd): the gains per sample of PidReference's default convention."""
    g = design.pid
    return g.kp, g.ki * design.T, g.kd


def plan_pid_fixed(design: Design, fmt: FixedFormat, *, acc_bits: int | None = None,
                   rounding: str = "nearest") -> PidFixedPlan:
    """Scale, quantise and prove the fixed-point PID step for ``design`` in ``fmt``."""
    acc_bits = fixed_options(fmt, acc_bits, rounding)
    W, n = fmt.word, fmt.frac_bits
    sc, lim = design.scaling, design.limits
    x_lsb = sc.x_fullscale * 2.0**-n
    u_lsb = sc.u_fullscale * 2.0**-n
    check_limits_carried(fmt, lim.u_min, lim.u_max, sc.u_fullscale)
    kp, ki_s, kd_s = per_sample_gains(design)
    where = f"pid {fmt.name}/acc{acc_bits}"
    A_MAX = (1 << (acc_bits - 1)) - 1
    mant_bits = 16 if acc_bits == 32 else 32
    m_max = (1 << (mant_bits - 1)) - 1
    DB = (1 << W) - 1
    e_max = DB * x_lsb  # um
    u_abs = max(abs(lim.u_min), abs(lim.u_max), 0.0)
    pd_real = kp * e_max + kd_s * 2 * e_max  # V
    # The integral's bound in x LSB does not depend on the accumulator scaling; a margin
    # of 1/64 covers the quantisation of every coefficient (checked exactly below).
    margin = Fraction(1, 64)
    for _attempt in range(8):
        s_guess = (math.ceil((u_abs + pd_real) / (ki_s * x_lsb) * float(1 + margin)) + DB + 16) if ki_s > 0 else 0
        if s_guess + DB > A_MAX:
            raise RepresentationError(
                f"{where}: the PID integral needs {s_guess.bit_length() + 1} bits; got a bound of {s_guess} input "
                f"LSB ((|u|max + |Kp e + Kd de|max) / (Ki T)); expected at most {A_MAX - DB}. hint: --acc 64, a "
                "larger ki, or a larger --x-fullscale")
        i_real = ki_s * x_lsb * s_guess  # V
        real_bound = (pd_real + i_real) / sc.u_fullscale  # units of u_fullscale
        f_u = math.floor(math.log2((A_MAX - 64) / real_bound)) if real_bound > 0 else acc_bits - 2
        specs = [(kp, DB), (kd_s, 2 * DB)] + ([(ki_s, s_guess)] if ki_s > 0 else [])
        for k, bound in specs:
            if k > 0:
                f_u = min(f_u, math.floor(math.log2(min(m_max, A_MAX // bound) * sc.u_fullscale / (k * x_lsb))))
        f_u = min(f_u, acc_bits - 2)
        if f_u < n:
            raise RepresentationError(
                f"{where}: the PID terms need more than the accumulator: u would keep {f_u} fraction bits of "
                f"u_fullscale; got {f_u}; expected at least {n} (the output's). hint: --acc 64, smaller gains or a "
                "larger --u-fullscale")
        acc_lsb = Fraction(sc.u_fullscale) * Fraction(1, 1 << f_u)
        xl = Fraction(x_lsb)
        qp = quantise_coef("K_P", "Kp x_lsb / acc_lsb: e to u", Fraction(kp) * xl / acc_lsb, DB, mant_bits, acc_bits,
                           rounding, kp, "V/um", where, **_PID)
        qd = quantise_coef("K_D", "Kd x_lsb / acc_lsb: e_k - e_k-1 to u", Fraction(kd_s) * xl / acc_lsb, 2 * DB,
                           mant_bits, acc_bits, rounding, kd_s, "V/um", where, **_PID)
        pd_bound = sum(q.term_bound() for q in (qp, qd) if q.mantissa)
        u_min_acc, u_max_acc = output_limits(lim.u_min, lim.u_max, sc.u_fullscale, fmt, f_u, where)
        hold_target = pd_bound + max(u_max_acc, -u_min_acc, 0)
        if ki_s > 0:
            qi = quantise_coef("K_I", "Ki T x_lsb / acc_lsb: sum of e to u", Fraction(ki_s) * xl / acc_lsb, s_guess,
                               mant_bits, acc_bits, rounding, ki_s, "V/um", where, **_PID)
            # smallest S* with floor(M_I S* / 2^sh) >= hold_target
            s_star = -((-hold_target << qi.shift) // qi.mantissa)
            s_max = s_guess
            if s_star + DB > s_max:
                margin *= 2  # the quantised K_I came out too small for the guess: widen and retry
                continue
            i_bound = qi.term_bound()
            # bumpless preset of init: S0 = u0 2^out_shift / K_I (stored K_I), from the output word
            kinv = Fraction(1 << (f_u - n)) / Fraction(qi.mantissa, 1 << qi.shift)
            qinv = quantise_coef("K_INV", "2^out_shift / K_I: u0 to the integral (init)", kinv, 1 << (W - 1),
                                 mant_bits, acc_bits, rounding, 1.0 / ki_s, "um/V", where, **_PID)
        else:
            qi = qinv = None
            s_star = s_max = i_bound = 0
        break
    else:  # pragma: no cover - the margin doubles eight times; a bug, not input
        raise AssertionError("pid range analysis: the integral bound did not converge")
    acc_bound = pd_bound + i_bound
    if acc_bound > A_MAX:
        raise AssertionError("pid range analysis: bound exceeds the accumulator after choosing f_u")  # a bug
    for q in (qp, qd, qi, qinv):
        if q is not None and q.product_bound > A_MAX:
            raise AssertionError(f"pid range analysis: product {q.name} exceeds the accumulator")
    notes = []
    if ki_s == 0:
        notes.append("Ki = 0: no integral term")
    return PidFixedPlan(design=design, fmt=fmt, acc_bits=acc_bits, rounding=rounding,
                        diff_ctype=c_int_type(64 if W == 32 else 32), acc_ctype=c_int_type(acc_bits),
                        mant_ctype=c_int_type(mant_bits), x_lsb=x_lsb, u_lsb=u_lsb, f_u=f_u, dbound=DB, kp=qp, kd=qd,
                        ki=qi, kinv=qinv, s_max=s_max, s_star=s_star, hold_target=hold_target,
                        u_min_acc=u_min_acc, u_max_acc=u_max_acc, pd_bound=pd_bound, acc_bound=acc_bound,
                        notes=tuple(notes))


def step_error_terms(plan: PidFixedPlan) -> dict[str, float]:
    """The parts of :func:`step_error_bound` (V), by what they stand for."""
    r = 0.5 if plan.rounding == "nearest" else 1.0
    acc_lsb, lim, u_lsb = plan.acc_lsb, plan.design.limits, plan.u_lsb
    terms = {q.name: (q.abs_error * q.input_bound + (r if q.mantissa else 0.0)) * acc_lsb
             for q in (plan.kp, plan.kd, plan.ki) if q is not None}
    # what the output can reach: the clamp's bounds, and the word's range beyond which the
    # output saturates (q7's 127 LSB = 9.92 V under a 10 V limit)
    w = 1 << (plan.fmt.word - 1)
    hi, lo = min(plan.u_max_acc * acc_lsb, (w - 1) * u_lsb), max(plan.u_min_acc * acc_lsb, -w * u_lsb)
    terms["limits"] = max(abs(lim.u_max - hi), abs(lim.u_min - lo))
    terms["output"] = r * u_lsb
    return terms


def step_error_bound(plan: PidFixedPlan) -> float:
    """Bound on |u_fixed - u_law| for one step from the same state, V (the float64 law of
    :class:`~dsmc_codegen.controllers.pid.reference.PidReference` given the integer state in
    physical units: e, e_prev, xd_prev and the sum S times the input LSB).

    Each term T(v) = shr_round(M v, sh) errs from K v by |M 2^-sh - K| |v|max plus one
    rounding (1/2 LSB nearest, 1 LSB floor) of the accumulator; the clamp is 1-Lipschitz,
    and what the output can reach (the limits rounded inward onto the output grid, the
    word's own range) differs from the law's limits by ``limits``; then the output's own
    rounding. Where the two decide the conditional integration differently, both are
    within that error of a limit and clamped to it, so the bound holds there too
    (tests/test_plausibility.py measures it, and that every part of it is needed).
    """
    return sum(step_error_terms(plan).values())


def plan_summary_lines(plan: PidFixedPlan) -> list[str]:
    lines = [f"fixed point: {plan.fmt.name} I/O, {plan.acc_bits}-bit accumulator, u in Q.{plan.f_u} "
             f"({plan.out_shift} guard bits), rounding {plan.rounding}",
             f"integral: |S| <= {plan.s_max} input LSB ({plan.s_max * plan.x_lsb:.6g} um), held by the "
             f"conditional integration from {plan.s_star} LSB on (proved)"]
    for q in plan.coefficients():
        lines.append(f"{q.name} = {q.mantissa} >> {q.shift} ({q.doc.split(':')[0]}); rel err {q.rel_error:.1e}, "
                     f"{q.significant_bits} bits")
    return lines + list(plan.notes)


# ----------------------------------------------------------------------------------------
# The primitives of the step, shared by the emitter and the integer reference
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class PidOps:
    wsub: str  # e = xd_prev - x_meas, widened to the difference type
    sub_e: str  # de = e - e_prev (as add of the negation; |e_prev| <= DB, so the negation is exact)
    mul_e: str  # e * M, de * M -> accumulator
    mul_s: str  # S * M, u0 * M -> accumulator
    shr: str
    add: str  # accumulator adds (proved)
    add_s: str  # S + e
    clamp: str  # accumulator clamp (output, init preset)
    out: str  # accumulator to the output word


def pid_ops(plan: PidFixedPlan) -> PidOps:
    W, A, r = plan.fmt.word, plan.acc_bits, plan.rounding
    diff = 64 if W == 32 else 32
    mul_e = {(32, 32): "dsmc_mul_fit_i32_i16", (32, 64): "dsmc_mul_i32_i32", (64, 64): "dsmc_mul_fit_i64_i32"}[(diff, A)]
    mul_s = {32: "dsmc_mul_fit_i32_i16", 64: "dsmc_mul_fit_i64_i32"}[A]
    if A == 32:
        out = {8: f"dsmc_shr_{r}_sat_i8", 16: f"dsmc_shr_{r}_sat_i16"}[W]
    else:
        out = {8: f"dsmc_shr_{r}_sat_i8_i64", 16: f"dsmc_shr_{r}_sat_i16_i64", 32: f"dsmc_shr_{r}_sat_i32"}[W]
    return PidOps(wsub={8: "dsmc_wsub_i8", 16: "dsmc_wsub_i16", 32: "dsmc_wsub_i32"}[W], sub_e=f"dsmc_add_i{diff}",
                  mul_e=mul_e, mul_s=mul_s, shr=f"dsmc_shr_{r}_i{A}", add=f"dsmc_add_i{A}", add_s=f"dsmc_add_i{A}",
                  clamp=f"dsmc_clamp_i{A}", out=out)


class PidFixedReference:
    """The generated fixed-point PID step in Python integers (``init`` / ``step`` / ``run``).

    ``ops``: ``fixed.primitives`` (ints) or a ``fixed.lanes.Lanes`` (int64 arrays, one
    element per independent run, :meth:`over_lanes`); the step is written once for both,
    so the C's conditional integration is a select: a held step adds 0 to the integral
    and forms the same sum again, which is the C's value."""

    def __init__(self, plan: PidFixedPlan, ops=fp):
        self.plan = plan
        self.ops = ops
        names = pid_ops(plan)
        self._f = {name: getattr(ops, getattr(names, name)) for name in PidOps.__dataclass_fields__}
        self.S = 0
        self.e_prev = 0
        self.xd_prev = 0
        self.held = False  # whether the last step held the integral (for tests)

    def over_lanes(self) -> "PidFixedReference":
        """The same reference over lanes (``fixed.lanes``): init and step take arrays."""
        return type(self)(self.plan, Lanes())

    def _term(self, mul, v, q: QCoef | None):
        if q is None or q.mantissa == 0:
            return 0
        return self._f["shr"](mul(v, q.mantissa), q.shift)

    def init(self, x0: int, u0: int) -> None:
        p, f = self.plan, self._f
        self.xd_prev = self.ops.ints(x0)
        self.e_prev = self.xd_prev * 0  # 0, in every lane
        if p.ki is not None:
            self.S = f["clamp"](self._term(f["mul_s"], self.ops.ints(u0), p.kinv), -p.s_max, p.s_max)
        else:
            self.S = self.e_prev

    def step(self, x_meas: int, x_ref: int) -> int:
        p, f = self.plan, self._f
        x_meas, x_ref = self.ops.ints(x_meas), self.ops.ints(x_ref)
        e = f["wsub"](self.xd_prev, x_meas)
        de = f["sub_e"](e, -self.e_prev)
        pd = f["add"](self._term(f["mul_e"], e, p.kp), self._term(f["mul_e"], de, p.kd))
        if p.ki is not None:
            acc = f["add"](pd, self._term(f["mul_s"], self.S, p.ki))
            self.held = ((acc >= p.u_max_acc) & (e > 0)) | ((acc <= p.u_min_acc) & (e < 0))
            self.S = f["add_s"](self.S, self.ops.select(self.held, 0 * e, e))
            acc = f["add"](pd, self._term(f["mul_s"], self.S, p.ki))
            assert np.all((self.S >= -p.s_max) & (self.S <= p.s_max)), (self.S, p.s_max)  # the proved anti-windup bound
        else:
            acc = pd
        self.e_prev = e
        self.xd_prev = x_ref
        return f["out"](f["clamp"](acc, p.u_min_acc, p.u_max_acc), p.out_shift)

    def c_state(self) -> dict:
        return {"xd_prev": self.xd_prev, "e_prev": self.e_prev, "integral": self.S}

    def run(self, x_meas, x_ref, x0: int = 0, u0: int = 0) -> np.ndarray:
        self.init(x0, u0)
        return np.array([self.step(a, b) for a, b in zip(x_meas, x_ref)], dtype=np.int64)
