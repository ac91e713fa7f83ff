"""Rendering the PID baseline of eq. (31) as C (``--controller pid``).

The same call convention, types, macros, banner and runtime headers as the DSMC (the
header is the DSMC's template, ``controller.h.j2``, with the PID's state and docs), so
firmware, ``build`` and ``verify`` treat both controllers alike. The law is exactly
:class:`~dsmc_codegen.pid_reference.PidReference` with its default convention: Ki*T sum(e),
Kd (e_k - e_k-1), aligned error, conditional-integration anti-windup, output clamp.
Float: ``templates/pid_float.c.j2``; fixed point: ``templates/pid_fixed.c.j2`` with the
plan of :mod:`dsmc_codegen.pid_fixed`.
"""

from __future__ import annotations

from .api import PID_FUNCTIONS, check_prefix
from .emit import (RUNTIME_ABI, RUNTIME_FILES_FLOAT, StateField, _double_literal, _env, _header, banner,
                   c_float_literal)
from .emit_fixed import RUNTIME_FILES_FIXED, c_int_literal, x_from_phys_expr
from .formats import FixedFormat, FloatFormat
from .model import Design
from .pid_fixed import PID_CONVENTION, PidFixedPlan, pid_ops, plan_pid_fixed, plan_summary_lines, per_sample_gains
from .resources import read_runtime

PID_DESCRIPTION = ("PID baseline of eq. (31) of Q. Xu, IET Control Theory Appl. 2013, 7(18):2153-2163:",
                   "Ki*T sum(e), Kd (e_k - e_k-1), e = xd_k-1 - x_k-1, conditional-integration anti-windup.")


def pid_design_summary(design: Design) -> list[str]:
    p, g, lim, sc = design.plant, design.pid, design.limits, design.scaling
    return [
        f"plant:    b = {p.b!r} 1/s, k = {p.k!r} 1/s^2, d = {p.d!r} um/(V s^2) (not used by the PID)",
        f"sampling: T = {design.T!r} s",
        f"pid:      kp = {g.kp!r} V/um, ki = {g.ki!r} V/(um s), kd = {g.kd!r} V/um; convention {PID_CONVENTION}",
        f"limits:   u_min = {lim.u_min!r} V, u_max = {lim.u_max!r} V",
        f"scaling:  x_fullscale = {sc.x_fullscale!r} um, u_fullscale = {sc.u_fullscale!r} V",
    ]


def pid_derived_summary(design: Design) -> list[str]:
    kp, ki_s, kd_s = per_sample_gains(design)
    return [f"per sample: Kp = {kp:.6g} V/um, Ki T = {ki_s:.6g} V/um, Kd = {kd_s:.6g} V/um"]


def _extra(fmt_extra: dict | None) -> dict:
    return {"controller": "pid", **(fmt_extra or {})}


def emit_pid_float(design: Design, fmt: FloatFormat, prefix: str = "pid") -> dict[str, str]:
    check_prefix(prefix)
    ct = fmt.ctype
    PU = prefix.upper()
    kp, ki_s, kd_s = per_sample_gains(design)
    text = banner(design, fmt.name, prefix, "PID step", extra=_extra(None), description=PID_DESCRIPTION,
                  inputs=pid_design_summary(design), derived=pid_derived_summary(design))
    header = _header(
        design, prefix, x_ctype=ct, u_ctype=ct,
        x_doc="position in um, as a plain " + ct + ".", u_doc="voltage in V, as a plain " + ct + ".",
        state_fields=[StateField(f"{prefix}_x_t", "xd_prev", "xd_k-1, um"),
                      StateField(ct, "e_prev", "e of the last call (xd - x), um"),
                      StateField(ct, "integral", "sum of e, um (times Ki T it is V)")],
        x_from_phys=f"(({prefix}_x_t)(v))", u_to_phys="((double)(q))", x_conv_doc=" (a cast)",
        phys_lit=_double_literal, banner_text=text, functions=PID_FUNCTIONS)

    def lit(v: float) -> str:
        return c_float_literal(v, fmt)

    coefficients = [("KP", kp, "Kp, V/um"), ("KI_T", ki_s, "Ki T, V/um per sample"),
                    ("KD", kd_s, "Kd, V/um per sample"), ("U_MIN_Q", design.limits.u_min, "u_min, V"),
                    ("U_MAX_Q", design.limits.u_max, "u_max, V")]
    body = _env().get_template("pid_float.c.j2").render(
        banner=text, P=prefix, PU=PU, abi=RUNTIME_ABI, fmt=fmt.name, ctype=ct, zero=lit(0.0), has_i=ki_s != 0.0,
        coefficients=[{"macro": f"{PU}_{m}", "literal": lit(v), "doc": f"{d}: {v!r}"} for m, v, d in coefficients])
    files = {f"{prefix}.h": header, f"{prefix}.c": body}
    for name in RUNTIME_FILES_FLOAT:
        files[name] = read_runtime(name)
    return files


def pid_fixed_asserts(plan: PidFixedPlan) -> list[dict]:
    """The range proof, as C constant expressions that cannot themselves overflow."""
    A = plan.acc_bits
    lim = f"INT{A}_MAX"

    def c(v: int) -> str:
        return f"INT64_C({v})" if A == 64 else f"{v}L"

    out = []
    for q in plan.coefficients():
        if q.mantissa:
            out.append({"cond": f"{c(abs(q.mantissa))} <= {lim} / {c(q.input_bound)}", "name": f"{q.name.lower()}_fits"})
    out.append({"cond": f"{c(plan.acc_bound)} <= {lim}", "name": "sum_fits"})
    if plan.ki is not None:
        out.append({"cond": f"{c(plan.s_max)} <= {lim} - {c(plan.dbound)}", "name": "integral_fits"})
        # the anti-windup proof: at |S| >= S_MAX - DB the term alone holds the output at a limit
        out.append({"cond": f"(({c(plan.ki.mantissa)} * {c(plan.s_max - plan.dbound)}) >> {plan.ki.shift}) >= "
                            f"{c(plan.hold_target)}", "name": "integral_held"})
    return out


def emit_pid_fixed(design: Design, fmt: FixedFormat, prefix: str = "pid", *, acc_bits: int | None = None,
                   rounding: str = "nearest", plan: PidFixedPlan | None = None) -> dict[str, str]:
    check_prefix(prefix)
    plan = plan or plan_pid_fixed(design, fmt, acc_bits=acc_bits, rounding=rounding)
    ops = pid_ops(plan)
    PU = prefix.upper()
    n = fmt.frac_bits
    extra = _extra({"acc": plan.acc_bits, "rounding": plan.rounding})
    text = banner(design, fmt.name, prefix, "PID step", plan_summary_lines(plan), extra,
                  description=PID_DESCRIPTION, inputs=pid_design_summary(design), derived=pid_derived_summary(design))
    header = _header(
        design, prefix, x_ctype=fmt.ctype, u_ctype=fmt.ctype,
        x_doc=f"{fmt.name}, x_q = x / {design.scaling.x_fullscale!r} um * 2^{n} ({plan.x_lsb:.6g} um per LSB).",
        u_doc=f"{fmt.name}, u_q = u / {design.scaling.u_fullscale!r} V * 2^{n} ({plan.u_lsb:.6g} V per LSB).",
        state_fields=[StateField(f"{prefix}_x_t", "xd_prev", "xd_k-1, input LSB"),
                      StateField(plan.diff_ctype, "e_prev", "e of the last call (xd - x), input LSB"),
                      StateField(plan.acc_ctype, "integral", f"sum of e, input LSB, |integral| <= {plan.s_max}")],
        x_from_phys=x_from_phys_expr(prefix, fmt, design.scaling.x_fullscale),
        u_to_phys=f"((double)(q) * {_double_literal(design.scaling.u_fullscale * 2.0**-n)})",
        x_conv_doc=", rounded to nearest (half away from zero) and saturated",
        phys_lit=_double_literal, banner_text=text, functions=PID_FUNCTIONS)

    coefs = [{"macro": f"{PU}_{q.name}", "literal": c_int_literal(q.mantissa, plan.mant_ctype), "shift": q.shift,
              "doc": f"{q.doc} = {q.unit_real:.6g} {q.unit}; K = {float(q.stored):.8g}, rel err {q.rel_error:.1e}, "
                     f"{q.significant_bits} bits"}
             for q in plan.coefficients() if q.mantissa]
    terms = []
    if plan.kp.mantissa:
        terms.append(f"{ops.shr}({ops.mul_e}(e, {PU}_K_P), {PU}_K_P_SH)")
    if plan.kd.mantissa:
        terms.append(f"{ops.shr}({ops.mul_e}(de, {PU}_K_D), {PU}_K_D_SH)")
    if not terms:
        pd_expr = c_int_literal(0, plan.acc_ctype)
    elif len(terms) == 1:
        pd_expr = terms[0]
    else:
        pd_expr = f"{ops.add}({terms[0]},\n                 {terms[1]})"
    ct = plan.acc_ctype
    body = _env().get_template("pid_fixed.c.j2").render(
        banner=text, P=prefix, PU=PU, abi=RUNTIME_ABI, fmt=fmt.name, acc_bits=plan.acc_bits, coefficients=coefs,
        u_min_acc=c_int_literal(plan.u_min_acc, ct), u_max_acc=c_int_literal(plan.u_max_acc, ct), f_u=plan.f_u,
        out_shift=plan.out_shift, has_i=plan.ki is not None, has_d=bool(plan.kd.mantissa),
        s_max=c_int_literal(plan.s_max, ct), s_max_doc=f"{plan.s_max * plan.x_lsb:.6g} um",
        asserts=pid_fixed_asserts(plan), ops=ops, xfs=f"{design.scaling.x_fullscale:g}", x_lsb=f"{plan.x_lsb:.6g}",
        ufs=f"{design.scaling.u_fullscale:g}", acc_lsb=f"{plan.acc_lsb:.3g}", dbound=plan.dbound,
        rounding=("to nearest, ties up (floor(x/2^n + 1/2))" if plan.rounding == "nearest"
                  else "floor (toward minus infinity)"),
        diff_ctype=plan.diff_ctype, acc_ctype=ct, pd_expr=pd_expr)
    files = {f"{prefix}.h": header, f"{prefix}.c": body}
    for name in RUNTIME_FILES_FIXED:
        files[name] = read_runtime(name)
    return files


def emit_pid(design: Design, fmt: FloatFormat | FixedFormat, prefix: str = "pid", **options) -> dict[str, str]:
    """All files of the PID controller: ``{filename: text}``."""
    if isinstance(fmt, FloatFormat):
        if options.get("plan") is not None:
            raise TypeError("emit_pid: a float PID takes no fixed-point plan")
        return emit_pid_float(design, fmt, prefix)
    options.pop("grouping", None)  # a DSMC option; the PID has one grouping
    options.pop("report", None)
    return emit_pid_fixed(design, fmt, prefix, **options)
