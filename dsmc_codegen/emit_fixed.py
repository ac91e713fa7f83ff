"""Rendering a fixed-point plan as C. Stage four for fixed point.

All arithmetic on constants was done in ``quantise``; this module only formats the
plan's integers as C constants and picks the same primitives as ``fixed_reference``
(through :func:`~dsmc_codegen.fixed_reference.step_ops`), so the C and the integer
reference cannot drift apart.
"""

from __future__ import annotations

from .emit import (RUNTIME_ABI, StateField, _double_literal, _env, _header, banner)
from .api import check_prefix
from .fixed_reference import step_ops
from .formats import FixedFormat
from .model import Design
from .profiles import profile
from .quantise import FixedPlan, plan_fixed
from .resources import read_runtime

RUNTIME_FILES_FIXED = ("dsmc_runtime.h", "dsmc_fixed.h")

_SIGNALS = {  # name: (a, b, doc) of name = a - b
    "e": ("x_meas", "st->xd_prev", "e_k-1 = x_k-1 - xd_k-1"),
    "d_ref": ("x_ref", "x_meas", "xd_k - x_k-1"),
    "d_refp": ("x_ref", "st->xd_prev", "xd_k - xd_k-1"),
    "d_x2": ("st->x2", "x_meas", "x_k-2 - x_k-1"),
    "d_x3": ("st->x3", "st->x2", "x_k-3 - x_k-2"),
}
_C_SIGNAL = {"eps": "st->eps", "sw": "sw"}


def c_int_literal(value: int, ctype: str) -> str:
    """An integer constant of exactly ``ctype`` that is valid on a 16-bit-int target."""
    bits = int(ctype[3:-2])
    if bits == 64:
        return f"INT64_C({value})" if value >= -(1 << 63) + 1 else "INT64_MIN"
    if bits == 32:
        body = f"INT32_C({value})" if value > -(1 << 31) else "INT32_MIN"
        return f"(({ctype}){body})"
    return f"(({ctype}){value})" if value >= 0 else f"(({ctype})({value}))"


def x_from_phys_expr(prefix: str, fmt: FixedFormat, x_fullscale: float) -> str:
    """Round half away from zero after saturating; only doubles, usable in firmware setup."""
    scale = _double_literal(2.0**fmt.frac_bits / x_fullscale)
    hi, lo = fmt.max_int, fmt.min_int
    t = f"{prefix}_x_t"
    return (f"((v) * {scale} >= {hi}.0 ? ({t}){c_int_literal(hi, fmt.ctype)} : (v) * {scale} <= {lo}.0 ? "
            f"({t}){c_int_literal(lo, fmt.ctype)} : ({t})((v) * {scale} + ((v) >= 0.0 ? 0.5 : -0.5)))")


def _signals_asserts(plan: FixedPlan, prefix: str) -> list[dict]:
    """Grouping sig: each bound as an expression of the mantissas, so the compiler
    re-derives it, and the zero sum of the per-signal mantissas (exact zero at rest)."""
    A, W = plan.acc_bits, plan.fmt.word
    lim = f"INT{A}_MAX"
    L = (lambda v: f"{v}L") if A == 32 else (lambda v: f"INT64_C({v})")
    PU = prefix.upper()
    dbound, xbound = (1 << W) - 1, 1 << (W - 1)
    terms = {sig: q for q, sig in plan.sw_terms}
    out = [{"cond": f"{L(abs(terms['e'].mantissa))} * {L(dbound)} <= {lim}", "name": "k_sp_fits"}]
    if "eps_i" in terms:
        mi = abs(terms["eps_i"].mantissa)
        out.append({"cond": f"{L(mi)} * ({L(plan.eps_bound)} + {L(dbound)}) <= {lim}", "name": "eps_i_fits"})
    out.append({"cond": f"{L(abs(terms['e'].mantissa))} * {L(dbound)} + {L(plan.eps_i_bound)} <= {lim}",
                "name": "s_fits"})
    mags = " + ".join(L(abs(q.mantissa)) for q, _ in plan.u_terms)
    out.append({"cond": f"({mags}) * {L(xbound)} <= {lim}", "name": "lin_fits"})
    zero = " + ".join(f"({'(long)' if A == 32 else '(int64_t)'}{PU}_{q.name})" for q, _ in plan.u_terms)
    out.append({"cond": f"{zero} == 0", "name": "lin_sums_to_zero"})
    out.append({"cond": f"{L(max(abs(plan.u_min_acc), abs(plan.u_max_acc)))} + (({mags}) * {L(xbound)} >> "
                        f"{plan.lin_shift}) + 1 + {L(plan.sw_clamp)} <= {lim}", "name": "sum_fits"})
    return out


def fixed_asserts(plan: FixedPlan, prefix: str = "dsmc") -> list[dict]:
    if plan.layout == "signals":
        return _signals_asserts(plan, prefix)
    A = plan.acc_bits
    lim = f"INT{A}_MAX"
    c = "INT64_C" if A == 64 else "INT32_C"
    out = []
    for q, _ in plan.sw_terms + plan.u_terms:
        if A == 32:
            out.append({"cond": f"{abs(q.mantissa)}L * {q.input_bound}L <= {lim}", "name": f"{q.name.lower()}_fits"})
        else:
            out.append({"cond": f"{c}({abs(q.mantissa)}) <= {lim} / {c}({q.input_bound})",
                        "name": f"{q.name.lower()}_fits"})
    if not plan.saturating:
        out.append({"cond": f"{c}({plan.acc_bound}) <= {lim}", "name": "sum_fits"})
    out.append({"cond": f"{c}({plan.sw_pre_bound}) <= {lim}", "name": "sw_fits"})
    return out


def emit_fixed(design: Design, fmt: FixedFormat, prefix: str = "dsmc", *, acc_bits: int | None = None,
               rounding: str = "nearest", grouping: str | None = None, plan: FixedPlan | None = None,
               report: bool = True, target: str | None = None) -> dict[str, str]:
    """``target``: a profile name (profiles.PROFILES); the report then says what the format
    costs there, and a core without a barrel shifter gets the word-shift runtime path."""
    check_prefix(prefix)
    prof = profile(target)
    plan = plan or plan_fixed(design, fmt, acc_bits=acc_bits, rounding=rounding, grouping=grouping)
    from .report import report_dict, report_json, report_markdown, report_summary_lines

    ops = step_ops(plan)
    PU = prefix.upper()
    extra = {"acc": plan.acc_bits, "rounding": plan.rounding, "grouping": plan.grouping}
    if prof is not None:
        extra["target"] = prof.name
    r = report_dict(plan, prefix, target=prof)  # re-plans the alternatives: compute it once
    text = banner(design, fmt.name, prefix, "DSMC step", report_summary_lines(plan, short=True, r=r), extra)
    n = fmt.frac_bits
    header = _header(
        design, prefix, x_ctype=fmt.ctype, u_ctype=fmt.ctype,
        x_doc=f"{fmt.name}, x_q = x / {design.scaling.x_fullscale!r} um * 2^{n} ({plan.x_lsb:.6g} um per LSB).",
        u_doc=f"{fmt.name}, u_q = u / {design.scaling.u_fullscale!r} V * 2^{n} ({plan.u_lsb:.6g} V per LSB).",
        state_fields=[StateField(f"{prefix}_x_t", "x2", "x_k-2, input LSB"),
                      StateField(f"{prefix}_x_t", "x3", "x_k-3, input LSB"),
                      StateField(f"{prefix}_x_t", "xd_prev", "xd_k-1, input LSB"),
                      StateField(plan.acc_ctype, "u_prev", f"u_k-1 as clamped, Q.{plan.f_u} of u_fullscale"),
                      (StateField(plan.acc_ctype, "eps_i", f"M_SI eps (the integral part of the switching "
                                  f"term), |eps_i| <= {plan.eps_i_bound}")
                       if plan.layout == "signals" else
                       StateField(plan.diff_ctype, "eps", f"eps, input LSB, |eps| <= {plan.eps_bound}"))],
        x_from_phys=x_from_phys_expr(prefix, fmt, design.scaling.x_fullscale),
        u_to_phys=f"((double)(q) * {_double_literal(design.scaling.u_fullscale * 2.0**-n)})",
        x_conv_doc=", rounded to nearest (half away from zero) and saturated",
        phys_lit=_double_literal, banner_text=text)

    def coef_entry(q):
        return {"macro": f"{PU}_{q.name}", "literal": c_int_literal(q.mantissa, plan.mant_ctype), "shift": q.shift,
                "doc": f"{q.doc} = {q.unit_real:.6g}{(' ' + q.unit) if q.unit else ''}; K = {q.stored:.8g}, "
                       f"rel err {q.rel_error:.1e}, {q.significant_bits} bits"}

    coefs = [coef_entry(q) for q, _ in plan.sw_terms + plan.u_terms]
    used = {s for _, s in plan.sw_terms + plan.u_terms} | {"e"}
    names = [s for s in _SIGNALS if s in used]
    width = max(len(f"const {plan.diff_ctype} {s} = {ops.wsub}({_SIGNALS[s][0]}, {_SIGNALS[s][1]});") for s in names)
    signals = [{"name": s, "a": _SIGNALS[s][0], "b": _SIGNALS[s][1], "doc": _SIGNALS[s][2],
                "pad": width + 1 - len(f"const {plan.diff_ctype} {s} = {ops.wsub}({_SIGNALS[s][0]}, {_SIGNALS[s][1]});")}
               for s in names]

    def term_list(terms):
        rows = []
        for q, sig in terms:
            rows.append({"signal": _C_SIGNAL.get(sig, sig), "macro": f"{PU}_{q.name}", "doc": q.doc.split(":")[0]})
        w = max(len(r["signal"]) + len(r["macro"]) * 2 for r in rows)
        for r in rows:
            r["pad"] = w + 1 - len(r["signal"]) - len(r["macro"]) * 2
        return rows

    ct = plan.acc_ctype
    sig_terms = []
    if plan.layout == "signals":
        sig_terms = [{"signal": {"x_ref": "x_ref", "xd_prev": "st->xd_prev", "x_meas": "x_meas", "x2": "st->x2",
                                 "x3": "st->x3"}[sig], "macro": f"{PU}_{q.name}", "doc": q.doc}
                     for q, sig in plan.u_terms]
        w = max(len(t["signal"]) + len(t["macro"]) for t in sig_terms)
        for t in sig_terms:
            t["pad"] = w + 1 - len(t["signal"]) - len(t["macro"])
    law = {"di": "u = u_prev + c_d (xd - xd_prev) - c_i e - c_b (x2 - x1) - c_m (x3 - x2) - c_s sat(s)",
           "ed": "u = u_prev + c_e e + c_d (xd - x1) - c_b (x2 - x1) - c_m (x3 - x2) - c_s sat(s)",
           "sig": "u = u_prev + c_d xd + (c_i - c_d) xd_prev + (c_b - c_i) x1 + (c_m - c_b) x2 - c_m x3\n"
                  " *       + clamp(-(c_s / phi) (lambda_p e + lambda_i eps), -c_s, c_s)"}[plan.grouping]
    body = _env().get_template("fixed.c.j2").render(
        banner=text, P=prefix, PU=PU, abi=RUNTIME_ABI, fmt=fmt.name, acc_bits=plan.acc_bits,
        coefficients=coefs, eps_max=c_int_literal(plan.eps_bound, plan.diff_ctype),
        eps_doc=f"{plan.eps_bound * plan.x_lsb:.6g} um", sw_one=c_int_literal(1 << plan.swf, ct), swf=plan.swf,
        u_min_acc=c_int_literal(plan.u_min_acc, ct), u_max_acc=c_int_literal(plan.u_max_acc, ct), f_u=plan.f_u,
        out_shift=plan.out_shift, asserts=fixed_asserts(plan, prefix), ops=ops, layout=plan.layout,
        lin_shift=plan.lin_shift, sw_shift=plan.sw_shift, sw_clamp=c_int_literal(plan.sw_clamp, ct),
        eps_i_max=c_int_literal(plan.eps_i_bound, ct), sig_terms=sig_terms,
        shift_by_words=(prof is not None and not prof.barrel_shifter), target=prof.name if prof else "",
        has_eps_i=any(sig == "eps_i" for _, sig in plan.sw_terms), xfs=f"{design.scaling.x_fullscale:g}",
        x_lsb=f"{plan.x_lsb:.6g}", ufs=f"{design.scaling.u_fullscale:g}", acc_lsb=f"{plan.acc_lsb:.3g}",
        guard=plan.out_shift,
        sum_doc=("the increment sum saturates (its range could not be proved);" if plan.saturating else ""),
        rounding=("to nearest, ties up (floor(x/2^n + 1/2))" if plan.rounding == "nearest"
                  else "floor (toward minus infinity)"),
        law_doc=law, signals=signals, diff_ctype=plan.diff_ctype, acc_ctype=ct,
        sw_terms=term_list(plan.sw_terms), u_terms=term_list(plan.u_terms))
    files = {f"{prefix}.h": header, f"{prefix}.c": body}
    for name in RUNTIME_FILES_FIXED:
        files[name] = read_runtime(name)
    if report:
        files[f"{prefix}_report.md"] = report_markdown(plan, prefix, r)
        files[f"{prefix}_report.json"] = report_json(plan, prefix, r)
    return files
