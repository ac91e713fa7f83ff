"""Bit-exact integer reference of the generated fixed-point step.

Built only from the integer twins in ``fixed.primitives`` (the same names and
contracts as ``c_runtime/dsmc_fixed.h``) and the constants of a
:class:`~dsmc_codegen.controllers.dsmc.plan.FixedPlan`, in exactly the order the template emits
them. Never a float: ``tests/test_fixed_step.py`` compares it with the C for every
output of every step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...fixed import primitives as fp
from ...fixed.lanes import Lanes
from .plan import FixedPlan


@dataclass(frozen=True)
class StepOps:
    """The primitive chosen for each operation of the step, by name (shared with emit)."""

    wsub: str  # difference of two inputs, widened
    add_in: str  # eps + e
    clamp_acc: str  # clamp in the accumulator type
    clamp_diff: str  # clamp in the difference type (eps)
    mul: str  # exact product: signal * mantissa
    shr: str  # shift with rounding, in the accumulator type
    add: str  # accumulate (proved) or saturating accumulate
    out: str  # narrow u_prev to the output word
    shl_sat: str  # u0 into the accumulator scale
    narrow_sw: str  # sw (|sw| <= 2^30 after its clamp) into the difference type, or "" if it is that type
    mul_x: str = ""  # grouping sig: exact product of an input word and a mantissa
    shr_lo: str = ""  # grouping wide: floor(lo / 2^S), the low words' carry into the high sum


def step_ops(plan: FixedPlan) -> StepOps:
    W, A, r = plan.fmt.word, plan.acc_bits, plan.rounding
    wsub = {8: "dsmc_wsub_i8", 16: "dsmc_wsub_i16", 32: "dsmc_wsub_i32"}[W]
    diff = 64 if W == 32 else 32
    mul = {(32, 32): "dsmc_mul_fit_i32_i16", (32, 64): "dsmc_mul_i32_i32",
           (64, 64): "dsmc_mul_fit_i64_i32"}[(diff, A)]
    if A == 32:
        out = {8: f"dsmc_shr_{r}_sat_i8", 16: f"dsmc_shr_{r}_sat_i16"}[W]
    else:
        out = {8: f"dsmc_shr_{r}_sat_i8_i64", 16: f"dsmc_shr_{r}_sat_i16_i64", 32: f"dsmc_shr_{r}_sat_i32"}[W]
    return StepOps(wsub=wsub, add_in=f"dsmc_add_i{diff}", clamp_acc=f"dsmc_clamp_i{A}",
                   clamp_diff=f"dsmc_clamp_i{diff}", mul=mul, shr=f"dsmc_shr_{r}_i{A}",
                   add=f"dsmc_add_sat_i{A}" if plan.saturating else f"dsmc_add_i{A}", out=out,
                   shl_sat=f"dsmc_shl_sat_i{A}",
                   narrow_sw="dsmc_sat_i32" if (A, diff) == (64, 32) and plan.layout == "terms" else "",
                   mul_x=({32: "dsmc_mul_i16_i16", 64: "dsmc_mul_i32_i32"}[A] if plan.layout == "signals" else ""),
                   shr_lo="dsmc_shr_floor_i32" if plan.wide else "")


class FixedReference:
    """The generated step, in Python integers. Same API as the float reference.

    ``ops``: the namespace of the twins, ``fixed.primitives`` (ints, the default) or a
    ``fixed.lanes.Lanes`` (int64 arrays, one element per independent run: what a proof
    steps, :meth:`over_lanes`). The step is written once for both."""

    def __init__(self, plan: FixedPlan, ops=fp):
        self.plan = plan
        self.ops = ops
        names = step_ops(plan)
        f = {name: getattr(ops, getattr(names, name)) for name in StepOps.__dataclass_fields__
             if getattr(names, name)}
        self._f = f
        self.x2 = self.x3 = self.xd_prev = 0
        self.u_prev = 0
        self.u_frac = 0  # wide: u_prev's fraction, in 2^-wide_shift of its LSB
        self.eps = 0
        self.sw = 0

    def over_lanes(self) -> "FixedReference":
        """The same reference over lanes (``fixed.lanes``): init and step take arrays."""
        return type(self)(self.plan, Lanes())

    def init(self, x0: int, u0: int) -> None:
        p, f, ints = self.plan, self._f, self.ops.ints
        self.x2 = self.x3 = self.xd_prev = ints(x0)
        self.u_prev = f["clamp_acc"](f["shl_sat"](ints(u0), p.out_shift), p.u_min_acc, p.u_max_acc)
        self.u_frac = self.eps = self.x2 * 0  # 0, in every lane

    def step(self, x_meas: int, x_ref: int) -> int:
        if self.plan.layout == "signals":
            return self._step_signals(self.ops.ints(x_meas), self.ops.ints(x_ref))
        p, f = self.plan, self._f
        x_meas, x_ref = self.ops.ints(x_meas), self.ops.ints(x_ref)
        signals = {
            "e": f["wsub"](x_meas, self.xd_prev),
            "d_ref": f["wsub"](x_ref, x_meas),
            "d_refp": f["wsub"](x_ref, self.xd_prev),
            "d_x2": f["wsub"](self.x2, x_meas),
            "d_x3": f["wsub"](self.x3, self.x2),
        }
        self.eps = f["clamp_diff"](f["add_in"](self.eps, signals["e"]), -p.eps_bound, p.eps_bound)
        signals["eps"] = self.eps
        acc = 0
        for q, sig in p.sw_terms:
            acc = f["add"](acc, f["shr"](f["mul"](signals[sig], q.mantissa), q.shift))
        self.sw = f["clamp_acc"](acc, -(1 << p.swf), 1 << p.swf)
        if "narrow_sw" in f:
            self.sw = f["narrow_sw"](self.sw)
        signals["sw"] = self.sw
        acc = self.u_prev
        for q, sig in p.u_terms:
            acc = f["add"](acc, f["shr"](f["mul"](signals[sig], q.mantissa), q.shift))
        self.u_prev = f["clamp_acc"](acc, p.u_min_acc, p.u_max_acc)
        self.x3, self.x2, self.xd_prev = self.x2, x_meas, x_ref
        return f["out"](self.u_prev, p.out_shift)

    def c_state(self) -> dict:
        return {"x2": self.x2, "x3": self.x3, "xd_prev": self.xd_prev, "u_prev": self.u_prev,
                ("eps_i" if self.plan.layout == "signals" else "eps"): self.eps,
                **({"u_frac": self.u_frac} if self.plan.wide else {})}

    @property
    def eps_lsb(self) -> int:
        """eps in input LSB, whichever form the state keeps it in."""
        if self.plan.layout == "signals":
            m = next((q.mantissa for q, sig in self.plan.sw_terms if sig == "eps_i"), 0)
            return self.eps // m if m else 0  # exact: eps_i is always K_SI eps
        return self.eps

    def _step_signals(self, x_meas: int, x_ref: int) -> int:
        """Grouping sig and wide (plan's docstrings); ``self.eps`` holds eps_i = K_SI eps."""
        p, f = self.plan, self._f
        e = f["wsub"](x_meas, self.xd_prev)
        terms = dict((sig, q) for q, sig in p.sw_terms)
        if "eps_i" in terms:
            self.eps = f["clamp_acc"](f["add"](self.eps, f["mul"](e, terms["eps_i"].mantissa)),
                                      -p.eps_i_bound, p.eps_i_bound)
        acc = f["add"](f["mul"](e, terms["e"].mantissa), self.eps)
        if p.wide:  # clamped on its own scale; the whole part joins u, the fraction the low sum
            sws = f["clamp_acc"](acc, -p.sw_clamp_fine, p.sw_clamp_fine)
            self.sw = f["shr_lo"](sws, p.sw_shift)
        else:
            self.sw = f["clamp_acc"](f["shr"](acc, p.sw_shift), -p.sw_clamp, p.sw_clamp)
        signals = {"x_ref": x_ref, "xd_prev": self.xd_prev, "x_meas": x_meas, "x2": self.x2, "x3": self.x3}
        lin = 0
        for q, sig in p.u_terms:
            lin = f["add"](lin, f["mul_x"](signals[sig], q.mantissa))
        if p.wide:
            return self._step_wide(x_meas, x_ref, signals, lin, self._sw_fraction(sws))
        acc = f["add"](f["add"](self.u_prev, f["shr"](lin, p.lin_shift)), self.sw)
        self.u_prev = f["clamp_acc"](acc, p.u_min_acc, p.u_max_acc)
        self.x3, self.x2, self.xd_prev = self.x2, x_meas, x_ref
        return f["out"](self.u_prev, p.out_shift)

    def _sw_fraction(self, sws):
        """wide: the bits of the clamped switching term that floor(sws / 2^n_s) drops, on lo's
        scale 2^-n_w (floored there where n_s > n_w)."""
        p, ops = self.plan, self.ops
        d = p.sw_shift - p.wide_shift
        if d >= 0:
            return ops.dsmc_lowbits_u16(self._f["shr_lo"](sws, d) & fp.UINT32_MAX, p.wide_shift)
        if p.sw_shift == 0:
            return sws * 0
        return ops.dsmc_lowbits_u16(sws & fp.UINT32_MAX, p.sw_shift) << -d

    def _step_wide(self, x_meas: int, x_ref: int, signals: dict, hi: int, sw_frac) -> int:
        """Grouping wide from its high words' sum on: hi + floor(lo / 2^S), floored by
        lin_shift, is sum M_i x_i floored by both shifts, exactly (plan._plan_wide); u_frac
        and the switching term's fraction open lo, and the bits the shifts drop are u_frac's
        next value."""
        p, f, ops = self.plan, self._f, self.ops
        lo = f["add"](self.u_frac, sw_frac)  # u_frac and sw's fraction open the low sum, on its scale
        for q, sig in p.lo_terms:
            lo = f["add"](lo, f["mul_x"](signals[sig], q.mantissa))
        hi = f["add"](hi, f["shr_lo"](lo, p.lo_shift))
        frac = (ops.dsmc_lowbits_u16(lo & fp.UINT32_MAX, p.lo_shift)
                + (ops.dsmc_lowbits_u16(hi & fp.UINT32_MAX, p.lin_shift) << p.lo_shift))  # the bits the shifts drop
        acc = f["add"](f["add"](self.u_prev, f["shr_lo"](hi, p.lin_shift)), self.sw)
        frac = ops.select((acc >= p.u_max_acc) | (acc < p.u_min_acc), 0, frac)  # clamped onto a limit: fraction 0
        self.u_prev = f["clamp_acc"](acc, p.u_min_acc, p.u_max_acc)
        self.u_frac = frac
        self.x3, self.x2, self.xd_prev = self.x2, x_meas, x_ref
        return f["out"](self.u_prev, p.out_shift)

    def run(self, x_meas, x_ref, x0: int = 0, u0: int = 0) -> np.ndarray:
        self.init(x0, u0)
        return np.array([self.step(a, b) for a, b in zip(x_meas, x_ref)], dtype=np.int64)
