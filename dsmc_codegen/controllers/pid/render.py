"""The PID baseline of eq. (31) rendered as C (``--controller pid``).

The same call convention, types, macros, banner and runtime headers as the DSMC (the
header is the shared ``controller.h.j2`` with the PID's state and docs), so firmware,
``build`` and ``verify`` treat both kinds alike. The law is exactly
:class:`~dsmc_codegen.controllers.pid.reference.PidReference` with its default convention:
Ki*T sum(e), Kd (e_k - e_k-1), aligned error, conditional-integration anti-windup, output
clamp. Float: ``templates/pid_float.c.j2``; fixed point: ``templates/pid_fixed.c.j2`` with
the plan of :mod:`dsmc_codegen.controllers.pid.fixed`.
"""

from __future__ import annotations

from ...contract import FUNCTIONS, CFunction
from ...design.model import Design
from ...design.profiles import TargetProfile, advice
from ...fixed.floats import limits
from ...fixed.formats import FloatFormat
from ...render.c_text import (Description, StateField, abi_check, banner, c_float_literal, c_int_literal,
                              controller_header, environment, file_set, tail_tags, fixed_coefficient, float_coefficients,
                              rounding_doc)
from .fixed import PID_CONVENTION, PidFixedPlan, pid_ops, plan_summary_lines, per_sample_gains

DESCRIPTION = Description("PID step", (
    "PID baseline of eq. (31) of Q. Xu, IET Control Theory Appl. 2013, 7(18):2153-2163:",
    "Ki*T sum(e), Kd (e_k - e_k-1), e = xd_k-1 - x_k-1, conditional-integration anti-windup."))

# The DSMC's prototypes, so one cdef and one firmware call site fit both kinds; only the
# documentation differs.
FUNCTIONS_PID = (
    CFunction(FUNCTIONS[0].ret, "init", FUNCTIONS[0].params,
              "Reset the PID: xd_k-1 = x0, e_k-1 = 0, integral preset so that the output is u0 at zero error."),
    CFunction(FUNCTIONS[1].ret, "step", FUNCTIONS[1].params,
              "One control period: x_meas = newest measurement, x_ref = target one sample ahead (kept for the "
              "next call; the error is e = xd_k-1 - x_meas); returns u clamped to [u_min, u_max]."),
)


# The float step's rule for NaN and +-inf (templates/pid_float.c.j2), for the header comment.
NONFINITE_LINE = "non-finite x_meas or x_ref (NaN, +-inf): the state is left as it was, the last output returned"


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


def target_lines(prof: TargetProfile | None, fmt_name: str, acc_bits: int | None) -> list[str]:
    return [f"target {prof.name}: {a}" for a in advice(prof, fmt_name, acc_bits)] if prof else []


def render_float(design: Design, fmt: FloatFormat, prefix: str, output: dict,
                 prof: TargetProfile | None) -> dict[str, str]:
    kp, ki_s, kd_s = per_sample_gains(design)
    lo, hi = (float(v) for v in limits(design.limits.u_min, design.limits.u_max, fmt.bits))  # rounded inward
    text = banner(design, output, DESCRIPTION, pid_design_summary(design),
                  pid_derived_summary(design) + [NONFINITE_LINE] + target_lines(prof, fmt.name, None))
    fields = [StateField(f"{prefix}_x_t", "xd_prev", "xd_k-1, um"),
              StateField(fmt.ctype, "e_prev", "e of the last call (xd - x), um"),
              StateField(fmt.ctype, "integral", "sum of e, um (times Ki T it is V)"),
              StateField(f"{prefix}_u_t", "u_prev", "the last output, V (held on a non-finite input)")]
    header = controller_header(design, fmt, prefix, fields, text, FUNCTIONS_PID)
    coefficients = [("KP", kp, "Kp, V/um"), ("KI_T", ki_s, "Ki T, V/um per sample"),
                    ("KD", kd_s, "Kd, V/um per sample"), ("U_MIN_Q", lo, "u_min, V"),
                    ("U_MAX_Q", hi, "u_max, V")]
    body = environment().get_template("pid_float.c.j2").render(
        banner=text, P=prefix, PU=prefix.upper(), abi_check=abi_check(prefix, text), fmt=fmt.name, ctype=fmt.ctype,
        zero=c_float_literal(0.0, fmt), has_i=ki_s != 0.0, coefficients=float_coefficients(prefix, fmt, coefficients),
        tags=tail_tags(fields, prefix, fmt))
    return file_set(prefix, fmt, header, body)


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
        if not plan.init_clamped:  # init's preset needs no clamp: |K_INV u0 >> sh| <= S_MAX for every u0
            out.append({"cond": f"(({c(abs(plan.kinv.mantissa))} * {c(1 << (plan.fmt.word - 1))}) >> {plan.kinv.shift}) "
                                f"+ 1 <= {c(plan.s_max)}", "name": "preset_fits"})
        # the anti-windup proof: at |S| >= S_MAX - DB the term alone holds the output at a limit
        out.append({"cond": f"(({c(plan.ki.mantissa)} * {c(plan.s_max - plan.dbound)}) >> {plan.ki.shift}) >= "
                            f"{c(plan.hold_target)}", "name": "integral_held"})
    return out


def render_fixed(design: Design, plan: PidFixedPlan, prefix: str, output: dict,
                 prof: TargetProfile | None,
                 state_bounds: dict[str, tuple[int, int]] | None = None) -> dict[str, str]:
    fmt = plan.fmt
    ops = pid_ops(plan)
    PU = prefix.upper()
    text = banner(design, output, DESCRIPTION, pid_design_summary(design),
                  pid_derived_summary(design) + plan_summary_lines(plan)
                  + target_lines(prof, fmt.name, plan.acc_bits))
    fields = [StateField(f"{prefix}_x_t", "xd_prev", "xd_k-1, input LSB"),
              StateField(plan.diff_ctype, "e_prev", "e of the last call (xd - x), input LSB"),
              StateField(plan.acc_ctype, "integral", f"sum of e, input LSB, |integral| <= {plan.s_max}")]
    header = controller_header(design, fmt, prefix, fields, text, FUNCTIONS_PID, state_bounds=state_bounds)
    coefs = [fixed_coefficient(prefix, q, plan.mant_ctype) for q in plan.coefficients() if q.mantissa]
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
    body = environment().get_template("pid_fixed.c.j2").render(
        banner=text, P=prefix, PU=PU, abi_check=abi_check(prefix, text), fmt=fmt.name, acc_bits=plan.acc_bits, coefficients=coefs,
        u_min_acc=c_int_literal(plan.u_min_acc, ct), u_max_acc=c_int_literal(plan.u_max_acc, ct), f_u=plan.f_u,
        out_shift=plan.out_shift, has_i=plan.ki is not None, has_d=bool(plan.kd.mantissa),
        init_clamped=plan.init_clamped,
        s_max=c_int_literal(plan.s_max, ct), s_max_doc=f"{plan.s_max * plan.x_lsb:.6g} um",
        asserts=pid_fixed_asserts(plan), ops=ops, xfs=f"{design.scaling.x_fullscale:g}", x_lsb=f"{plan.x_lsb:.6g}",
        ufs=f"{design.scaling.u_fullscale:g}", acc_lsb=f"{plan.acc_lsb:.3g}", dbound=plan.dbound,
        rounding=rounding_doc(plan.rounding),
        diff_ctype=plan.diff_ctype, acc_ctype=ct, pd_expr=pd_expr, tags=tail_tags(fields, prefix, fmt))
    return file_set(prefix, fmt, header, body)
