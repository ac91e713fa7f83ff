"""The DSMC's fixed-point step as a Verilog program: the plan's integer program (the
one ``integer.FixedReference`` runs and ``templates/fixed.c.j2`` writes), action by action,
for the shared-multiplier datapath of ``render.verilog``.

Every constant is read from the plan (mantissas, shifts, clamps, bounds); the rounding of
every shift is the plan's, and the sums are the C's: exact where the plan proves they fit
(then the order of the terms does not matter, and the products of e are formed as
x_meas * K - xd_prev * K, so that with 16-bit words every product is 16 x 16 bits and fits
one iCE40 SB_MAC16), saturating at the accumulator's bounds in the C's order where it
does not.
"""

from __future__ import annotations

from ...contract import carried_digest
from ...render.c_text import banner
from ...render.verilog import (PROOF, Action, HdlModule, Reg, bits_for, clamp, module_report, module_report_markdown,
                               floor_shr, plus_half, render_module, rounding_half,
                               schedule)
from .plan import FixedPlan
from .render import DESCRIPTION, derived_summary, design_summary
from .report import report_dict, report_json, report_markdown, report_summary_lines

# the C names of the differences of grouping ed/di: name -> (a, b) of a - b
_DIFFS = {"e": ("x_meas", "xd_prev"), "d_ref": ("x_ref", "x_meas"), "d_refp": ("x_ref", "xd_prev"),
          "d_x2": ("x2", "x_meas"), "d_x3": ("x3", "x2")}
_LATCHED = {"x_meas": "xm", "x_ref": "xr"}  # an input as the step reads it after cycle 0


def hdl_module(plan: FixedPlan, prefix: str, header: str = "") -> HdlModule:
    """The datapath of ``plan``'s step, scheduled."""
    W, A, r = plan.fmt.word, plan.acc_bits, plan.rounding
    iw = max(A + 2, W + plan.out_shift + 2)  # every partial sum below, and u0 * 2^OUT_SHIFT, exactly
    signals = plan.layout == "signals"
    eps = "eps_i" if signals else "eps"
    # The state at the widths its range proof gives it (the C's types are wider where a C type
    # must be a standard width): the same values in fewer flip-flops.
    eps_width = bits_for(plan.eps_state_bound)
    u_width = bits_for(max(abs(plan.u_min_acc), abs(plan.u_max_acc)))
    regs = [Reg("x2", W, "x_k-2, input LSB", True), Reg("x3", W, "x_k-3, input LSB", True),
            Reg("xd_prev", W, "xd_k-1, input LSB", True),
            Reg("u_prev", u_width, f"u_k-1 as clamped, Q.{plan.f_u} of u_fullscale", True),
            Reg(eps, eps_width, ("K_SI eps" if signals else "eps, input LSB") + f", |{eps}| <= "
                f"{plan.eps_state_bound}", True),
            Reg("xm", W, "x_meas, latched in cycle 0"), Reg("xr", W, "x_ref, latched in cycle 0")]
    params = [("U_MIN_ACC", iw, plan.u_min_acc, f"u_min in u_prev's Q.{plan.f_u} of u_fullscale"),
              ("U_MAX_ACC", iw, plan.u_max_acc, f"u_max in u_prev's Q.{plan.f_u} of u_fullscale")]
    mb = int(plan.mant_ctype[3:-2])
    for q, _ in plan.sw_terms + plan.u_terms:
        params.append((q.name, mb, q.mantissa, f"{q.doc.split(':')[0]} (mantissa, >> {q.shift})"))
    P = {name: name for name, *_ in params}
    acts = [Action("xm", "x_meas_x", doc="x_k-1 = x_meas"), Action("xr", "x_ref_x", doc="xd_k = x_ref")]

    def add(a: str, b: str) -> str:  # dsmc_add_i<A> (proved) or dsmc_add_sat_i<A>
        return f"({a} + {b})" if not plan.saturating else clamp(f"({a} + {b})", "ACC_MIN", "ACC_MAX")

    if plan.saturating:
        params += [("ACC_MIN", iw, -(1 << (A - 1)), f"INT{A}_MIN"), ("ACC_MAX", iw, (1 << (A - 1)) - 1,
                                                                      f"INT{A}_MAX")]
    if signals:
        terms = {sig: q for q, sig in plan.sw_terms}
        params += [("EPS_I_MAX", iw, plan.eps_i_bound, "anti-windup bound of eps_i = K_SI eps"),
                   ("SW_CLAMP", iw, plan.sw_clamp, "c_s in u_prev's scale: the switching term's bound")]
        regs += [Reg("t_sp", iw, "xd_prev * K_SP, less the rounding half of the switching path's shift"),
                 Reg("d_sp", iw, "K_SP e, plus the rounding half"),
                 Reg("s", iw, "K_SP e + eps_i (+ half): -(c_s / phi) s_k-1, scaled"),
                 Reg("sws", iw, "-c_s sat(s_k-1 / phi) in u_prev's scale"),
                 Reg("lin", iw, "the per-signal sum (+ the rounding half of its shift)"),
                 Reg("us", iw, "u_prev + sws"), Reg("u_acc", iw, "u_k before its clamp")]
        # One adder or one clamp per cycle (the UP5K's carry chains set Fmax): the rounding
        # halves join the sums early, the shifts are floor shifts of the exact sums.
        if "eps_i" in terms:
            regs += [Reg("t_si", iw, "xd_prev * K_SI"), Reg("d_si", iw, "K_SI e"),
                     Reg("eps_pre", iw, "eps_i + K_SI e, before its clamp")]
            acts += [Action("t_si", "prod_x", mul=("xd_prev", "K_SI"), doc="xd_prev * K_SI"),
                     Action("d_si", "(prod_x - t_si)", ("t_si",), ("xm", "K_SI"), "K_SI e = (x_meas - xd_prev) K_SI"),
                     Action("eps_pre", "(eps_i_x + d_si)", ("eps_i", "d_si"), doc="eps_i + K_SI e"),
                     Action("eps_i", clamp("eps_pre", "-EPS_I_MAX", "EPS_I_MAX"), ("eps_pre",),
                            doc="held at +-EPS_I_MAX (anti-windup)")]
        # t_sp = xd_prev K_SP - half, so prod - t_sp = K_SP e + half: shr(K_SP e + eps_i) = s >>> n_s
        h = rounding_half(plan.sw_shift, r, iw)
        t_sp = f"(prod_x - {h})" if h else "prod_x"
        acts += [Action("t_sp", t_sp, mul=("xd_prev", "K_SP"), doc="xd_prev * K_SP - half"),
                 Action("d_sp", "(prod_x - t_sp)", ("t_sp",), ("xm", "K_SP"), "K_SP e + half"),
                 Action("s", "(d_sp + eps_i_x)", ("d_sp", "eps_i"), doc="K_SP e + eps_i + half"),
                 Action("sws", clamp(floor_shr("s", plan.sw_shift), "-SW_CLAMP", "SW_CLAMP"), ("s",),
                        doc=f"clamp(shr_{r}(K_SP e + eps_i, {plan.sw_shift}), -SW_CLAMP, SW_CLAMP)")]
        src = {"x_ref": "xr", "xd_prev": "xd_prev", "x_meas": "xm", "x2": "x2", "x3": "x3"}
        for k, (q, sig) in enumerate(plan.u_terms):
            acts.append(Action("lin", plus_half("prod_x", plan.lin_shift, r, iw) if k == 0 else "(lin + prod_x)",
                               () if k == 0 else ("lin",), (src[sig], P[q.name]), f"lin += {sig} * {q.name}"))
        acts += [Action("us", "(u_prev_x + sws)", ("u_prev", "sws"), doc="u_prev + sws"),
                 Action("u_acc", f"(us + {floor_shr('lin', plan.lin_shift)})", ("us", "lin"),
                        doc=f"u_prev + shr_{r}(lin, {plan.lin_shift}) + sws, eq. (20)")]
        ma = W
    else:
        used = {s for _, s in plan.sw_terms + plan.u_terms} | {"e"}
        diffs = [d for d in _DIFFS if d in used]
        regs += [Reg(d, W + 1, f"{_DIFFS[d][0]} - {_DIFFS[d][1]}, cycle 0") for d in diffs]
        port = {"x_meas": "x_meas_x", "x_ref": "x_ref_x", "x2": "x2_x", "x3": "x3_x", "xd_prev": "xd_prev_x"}
        acts += [Action(d, f"({port[_DIFFS[d][0]]} - {port[_DIFFS[d][1]]})", ("x2", "x3", "xd_prev"),
                        doc=f"{d} = {_DIFFS[d][0]} - {_DIFFS[d][1]}") for d in diffs]
        params += [("EPS_MAX", iw, plan.eps_bound, "anti-windup bound of eps, input LSB"),
                   ("SW_ONE", iw, 1 << plan.swf, f"sat(s/phi) = 1 in Q.{plan.swf}")]
        sw_bits = bits_for(1 << plan.swf)
        regs += [Reg("eps_pre", iw, "eps + e, before its clamp"), Reg("pr", iw, "a product plus its rounding half"),
                 Reg("sw_acc", iw, "the argument of sat(), Q.swf"),
                 Reg("sw", sw_bits, f"sat(s_k-1 / phi), Q.{plan.swf}"),
                 Reg("u_acc", iw, "u_k before its clamp")]
        acts += [Action("eps_pre", "(eps_x + e_x)", ("eps", "e"), doc="eps + e"),
                 Action("eps", clamp("eps_pre", "-EPS_MAX", "EPS_MAX"), ("eps_pre",), doc="held at +-EPS_MAX")]

        def term(dest: str, q, sig: str, onto: tuple[str, str] | None) -> list[Action]:
            """dest = onto + shr(sig * q) (``onto``: (expression, register), or None for 0): the
            product plus its rounding half in one cycle, the shift and the add in the next."""
            shifted = floor_shr("pr", q.shift)
            return [Action("pr", plus_half("prod_x", q.shift, r, iw), (), (sig, P[q.name]), f"{sig} * {q.name} + half"),
                    Action(dest, add(onto[0], shifted) if onto else shifted, ("pr",) + ((onto[1],) if onto else ()),
                           doc=f"{dest} += shr_{r}({sig} * {q.name}, {q.shift})")]

        for k, (q, sig) in enumerate(plan.sw_terms):
            acts += term("sw_acc", q, sig, None if k == 0 else ("sw_acc", "sw_acc"))
        acts.append(Action("sw", clamp("sw_acc", "-SW_ONE", "SW_ONE"), ("sw_acc",), doc="sat(s/phi), eq. (29)"))
        for k, (q, sig) in enumerate(plan.u_terms):
            acts += term("u_acc", q, sig, ("u_prev_x", "u_prev") if k == 0 else ("u_acc", "u_acc"))
        ma = max(max(W + 1, bits_for(plan.eps_bound) if any(s == "eps" for _, s in plan.sw_terms) else 0),
                 sw_bits if any(s == "sw" for _, s in plan.u_terms) else 0)
    acts.append(Action("u_prev", clamp("u_acc", "U_MIN_ACC", "U_MAX_ACC"), ("u_acc",),
                       doc="u_prev = clamp(u, U_MIN_ACC, U_MAX_ACC)"))
    out_expr = clamp(floor_shr("uh", plan.out_shift), "OUT_MIN", "OUT_MAX")
    if plus_half("u_prev_x", plan.out_shift, r, iw) != "u_prev_x":
        regs.append(Reg("uh", iw, "u_prev plus the output shift's rounding half"))
        acts.append(Action("uh", plus_half("u_prev_x", plan.out_shift, r, iw), ("u_prev",), doc="u_prev + half"))
    else:
        out_expr = clamp(floor_shr("u_prev_x", plan.out_shift), "OUT_MIN", "OUT_MAX")
    params += [("OUT_MIN", iw, plan.fmt.min_int, f"the output word's range: {plan.fmt.name}"),
               ("OUT_MAX", iw, plan.fmt.max_int, f"the output word's range: {plan.fmt.name}")]
    ready = {"xm": 1, "xr": 1, "x2": 0, "x3": 0, "xd_prev": 0, "u_prev": 0, eps: 0}
    steps, last = schedule(acts, ready)
    init_u = clamp(f"(u0_x <<< {plan.out_shift})", "U_MIN_ACC", "U_MAX_ACC")
    inits = (("x2", "x_meas_x"), ("x3", "x_meas_x"), ("xd_prev", "x_meas_x"), ("u_prev", init_u),
             (eps, _zero(iw)))
    return HdlModule(name=prefix, word=W, iw=iw, ma=ma, mb=mb, pw=min(ma + mb, A), regs=tuple(regs),
                     params=tuple(params), steps=tuple(steps), latency=last + 2, init_actions=inits,
                     out_expr=out_expr,
                     final=(("x3", "x2"), ("x2", "xm"), ("xd_prev", "xr")), header=header)


def _zero(iw: int) -> str:
    return f"{iw}'sh0"


def render_verilog(design, plan: FixedPlan, prefix: str, output: dict) -> dict[str, str]:
    """``{P.v, P_report.md, P_report.json}``: the plan's step as a Verilog module, with the
    C backend's quantisation report and a section on the module."""
    r = report_dict(plan, prefix)
    text = banner(design, output, DESCRIPTION, design_summary(design),
                  derived_summary(design) + report_summary_lines(plan, short=True, r=r))
    m = hdl_module(plan, prefix, text)
    h = module_report(m)
    r = {**r, "verilog": h, "proof": PROOF, "inputs_digest": carried_digest(text)}  # of this generation too
    return {f"{prefix}.v": render_module(m),
            f"{prefix}_report.md": report_markdown(plan, prefix, r) + module_report_markdown(h),
            f"{prefix}_report.json": report_json(plan, prefix, r)}
