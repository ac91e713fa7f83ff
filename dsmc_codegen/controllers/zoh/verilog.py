"""The ZOH law's fixed-point step as a Verilog program (``render.verilog``): the plan's integer
program, the one ``fixed.ZohFixedReference`` runs and ``templates/zoh_fixed.c.j2`` writes,
one register assignment per line in the C's order, every product on the shared multiplier.

The state registers are the C's ``P_state_t`` fields; what the C shifts at the end of the step
(x3 <= x2 <= x_meas, u_prev2 <= u_prev <= the output word, ...) is the module's last cycle.
"""

from __future__ import annotations

import re

from ...render.c_text import banner
from ...render.verilog import Action, HdlModule, Reg, bits_for, clamp, lit, module_files, schedule, shr
from .fixed import MANT_BITS, ZohFixedPlan, limit_words, plan_summary_lines, state_bounds
from .render import DESCRIPTION, derived_summary, design_summary


def hdl_module(plan: ZohFixedPlan, prefix: str, header: str = "", iw: int | None = None) -> HdlModule:
    W, A, r, fx = plan.fmt.word, plan.acc_bits, plan.rounding, plan.fx
    mb = MANT_BITS[A]
    iw = iw or A + 2  # every sum of the step, exactly (the plan bounds each within the accumulator), and a product
    q = plan.coefs
    bounds = state_bounds(plan)
    regs = [Reg(name, W if name in ("x2", "x3", "xd_prev", "u_prev", "u_prev2") else bits_for(max(-lo, hi)),
                {"x2": "x_k-2", "x3": "x_k-3", "xd_prev": "xd_k-1", "u_prev": "u_k-1, output word",
                 "u_prev2": "u_k-2, output word", "dc_prev": f"the last fed-forward step, 1/2^{fx} input LSB",
                 "psi": f"x/G0 - f_hat, Q.{plan.f_u}", "iota": f"lambda_i eps, 1/2^{fx} input LSB",
                 "s": f"the last sliding variable, 1/2^{fx} input LSB (telemetry: the step does not read it)",
                 "u_acc": f"u_k-1, Q.{plan.f_u}"}[name], True, read=name != "s")
            for name, (lo, hi) in bounds.items()]
    dcb = plan.dc_bound
    regs += [Reg("xr", W, "x_ref, latched in cycle 0"),
             Reg("e", W + 1, "x_meas - xd_prev"), Reg("jf", bits_for(dcb), "(x_ref - xd_prev) << FX"),
             Reg("dc", bits_for(dcb), "the fed-forward step"), Reg("un", iw, "u before the clamp"),
             Reg("uc", bits_for(max(-plan.u_min_acc, plan.u_max_acc)), "un clamped to [U_MIN_ACC, U_MAX_ACC]"),
             Reg("sc", bits_for(plan.phi if plan.sat_clamps else (_s_reach(plan) >> plan.phi_shift) + 1),
                 "s on the grid of phi, clamped")]
    lo_w, hi_w = limit_words(plan)
    params = [("KAPPA", iw, plan.kappa, f"kappa, 1/2^{fx} input LSB"),
              ("U_MIN_ACC", iw, plan.u_min_acc, f"u_min in Q.{plan.f_u}"),
              ("U_MAX_ACC", iw, plan.u_max_acc, f"u_max in Q.{plan.f_u}"),
              ("OUT_MIN", iw, plan.fmt.min_int, f"the output word's range: {plan.fmt.name}"),
              ("OUT_MAX", iw, plan.fmt.max_int, f"the output word's range: {plan.fmt.name}")]
    # init clamps u0 to the limits as words where they lie inside the word (as the C does)
    u0_lo, u0_hi = "OUT_MIN", "OUT_MAX"
    if lo_w > plan.fmt.min_int:
        params.append(("U0_MIN", iw, lo_w, "u_min as an output word (init)"))
        u0_lo = "U0_MIN"
    if hi_w < plan.fmt.max_int:
        params.append(("U0_MAX", iw, hi_w, "u_max as an output word (init)"))
        u0_hi = "U0_MAX"
    u0 = clamp("u0_x", u0_lo, u0_hi) if (u0_lo, u0_hi) != ("OUT_MIN", "OUT_MAX") else "u0_x"
    if plan.sat_clamps:
        params.append(("PHI", iw, plan.phi, f"phi, in units of s >> {plan.phi_shift}"))
    for k in q.values():
        if k.mantissa:
            params.append((k.name, mb, k.mantissa, f"{k.doc.split(':')[0]} (mantissa, >> {k.shift})"))

    def t(name: str) -> str:  # the term of the product just formed
        return shr("prod_x", q[name].shift, r, iw)

    def sum_into(dest: str, first: str, deps: tuple[str, ...], terms: list[tuple[str, str]], doc: str) -> list[Action]:
        """dest = first + T_K(v) + ...: one action per product (zero mantissas leave no term)."""
        acts = [Action(dest, first, deps, doc=f"{doc}: {first}")]
        for name, v in terms:
            if q[name].mantissa:
                acts.append(Action(dest, f"({dest}_x + {t(name)})", (dest,), (v, name),
                                   f"{dest} += shr_{r}({v} * {name}, {q[name].shift})"))
        return acts

    acts = [Action("xr", "x_ref_x", doc="xd_k = x_ref"),
            Action("e", "(x_meas_x - xd_prev_x)", ("xd_prev",), doc="e = x_meas - xd_prev"),
            Action("jf", f"((x_ref_x - xd_prev_x) <<< {fx})", ("xd_prev",), doc="jf = (x_ref - xd_prev) << FX"),
            # the C's hold of dc within +-DC_MAX never acts (it is there for the C's interval proof): not built
            Action("dc", f"(dc_prev_x + {clamp('(jf_x - dc_prev_x)', '-KAPPA', 'KAPPA')})",
                   ("jf", "dc_prev"), doc="dc = dc_prev + clamp(jf - dc_prev, +-KAPPA)")]
    def sat_of(v: str) -> str:
        grid = shr(f"{v}_x", plan.phi_shift, r, iw)
        return clamp(grid, "-PHI", "PHI") if plan.sat_clamps else grid

    if plan.regime == "B":
        regs.append(Reg("sb", iw, "s = (e << FX) - (jf - dc)"))
        acts += [Action("sb", f"(((e_x <<< {fx}) - jf_x) + dc_x)", ("e", "jf", "dc"), doc="s = (e << FX) - jf + dc"),
                 Action("sc", sat_of("sb"), ("sb",), doc="s on the grid of phi" + (", clamped" if plan.sat_clamps else ""))]
        acts += sum_into("un", "u_acc_x", ("u_acc",), [("K_F", "dc"), ("K_S", "sc")], "un = u_acc + T_F(dc) + T_S(sc)")
        acts.append(Action("uc", clamp("un_x", "U_MIN_ACC", "U_MAX_ACC"), ("un",), doc="clamp to [u_min, u_max]"))
        inits = (("xd_prev", "x_meas_x"), ("dc_prev", f"{iw}'sh0"),
                 ("u_acc", f"({u0} <<< {plan.out_shift})"))
        final = (("u_acc", "uc"), ("xd_prev", "xr"), ("dc_prev", "dc"))
        out = clamp(shr("uc_x", plan.out_shift, r, iw), "OUT_MIN", "OUT_MAX")
    else:
        regs.append(Reg("xm", W, "x_meas, latched in cycle 0"))
        acts.append(Action("xm", "x_meas_x", doc="x_k-1 = x_meas"))
        regs += [Reg(n, bits_for(plan.dbound), doc) for n, doc in
                 (("d1", "x_meas - x2"), ("d2", "x2 - x3"), ("du", "u_prev - u_prev2"))]
        u_acc = max(-plan.u_min_acc, plan.u_max_acc)
        regs += [Reg("gd", bits_for(plan.p_max + u_acc), "(u_prev << OUT) - psi"), Reg("psin", iw, "psi + its terms"),
                 Reg("psic", bits_for(plan.p_max), "the new psi: psin held within +-P_MAX"),
                 Reg("iota1", iw, "iota + T_LI(e)"), Reg("sn", bits_for(plan.s_bound), "the new s"),
                 Reg("ddc", bits_for(2 * dcb), "dc - dc_prev"), Reg("jd", bits_for(2 * dcb), "(jump << FX) - dc"),
                 Reg("ud", bits_for(plan.un_bound + u_acc), "un - uc: what the clamp removed"),
                 Reg("iotan", iw, "iota1 + its terms"),
                 Reg("iotac", bits_for(plan.i_max), "the new iota: iotan held within +-I_MAX"), Reg("uw", W, "the output word")]
        acts += [Action("d1", "(x_meas_x - x2_x)", ("x2",), doc="d1 = x_meas - x2"),
                 Action("d2", "(x2_x - x3_x)", ("x2", "x3"), doc="d2 = x2 - x3"),
                 Action("du", "(u_prev_x - u_prev2_x)", ("u_prev", "u_prev2"), doc="du = u_prev - u_prev2"),
                 Action("gd", f"((u_prev_x <<< {plan.out_shift}) - psi_x)", ("u_prev", "psi"),
                        doc="gd = (u_prev << OUT) - psi"),
                 Action("ddc", "(dc_x - dc_prev_x)", ("dc", "dc_prev"), doc="ddc = dc - dc_prev"),
                 Action("jd", "(jf_x - dc_x)", ("jf", "dc"), doc="jd = jf - dc")]
        acts += sum_into("psin", "psi_x", ("psi",), [("K_G", "gd"), ("K_A1", "d1"), ("K_A2", "d2"), ("K_A3", "du")],
                         "psi + T_G(gd) + T_A*(d*)")
        acts.append(Action("psic", clamp("psin_x", f"-{_p(plan.p_max, iw)}", _p(plan.p_max, iw)), ("psin",),
                           doc="psi held within +-P_MAX"))
        acts += sum_into("iota1", "iota_x", ("iota",), [("K_LI", "e")], "iota1 = iota + T_LI(e)")
        acts += sum_into("sn", "iota1_x", ("iota1",), [("K_S1", "d1"), ("K_S2", "d2"), ("K_S3", "du"),
                                                       ("K_SV", "dc_prev"), ("K_SP", "e")], "s = iota1 + T_S*(...)")
        acts.append(Action("sc", sat_of("sn"), ("sn",), doc="s on the grid of phi" + (", clamped" if plan.sat_clamps
                                                                                      else "")))
        acts += sum_into("un", "psic_x", ("psic",), [("K_B1", "d1"), ("K_B2", "d2"), ("K_B3", "du"), ("K_CI", "e"),
                                                      ("K_DV", "ddc"), ("K_F", "dc"), ("K_S", "sc")],
                         "un = psi + T_B*(...) + T_CI(e) + T_DV(ddc) + T_F(dc) + T_S(sc)")
        acts += [Action("uc", clamp("un_x", "U_MIN_ACC", "U_MAX_ACC"), ("un",), doc="clamp to [u_min, u_max]"),
                 Action("ud", "(un_x - uc_x)", ("un", "uc"), doc="ud = un - uc"),
                 Action("uw", clamp(shr("uc_x", plan.out_shift, r, iw), "OUT_MIN", "OUT_MAX"), ("uc",),
                        doc="the output word")]
        acts += sum_into("iotan", "iota1_x", ("iota1",), [("K_LA", "jd"), ("K_GI", "ud")],
                         "iota1 + T_LA(jd) + T_GI(ud)")
        acts.append(Action("iotac", clamp("iotan_x", f"-{_p(plan.i_max, iw)}", _p(plan.i_max, iw)), ("iotan",),
                           doc="iota held within +-I_MAX"))
        inits = (("x2", "x_meas_x"), ("x3", "x_meas_x"), ("xd_prev", "x_meas_x"), ("u_prev", u0), ("u_prev2", u0),
                 ("dc_prev", f"{iw}'sh0"), ("psi", f"({u0} <<< {plan.out_shift})"), ("iota", f"{iw}'sh0"),
                 ("s", f"{iw}'sh0"))
        final = (("x3", "x2"), ("x2", "xm"), ("xd_prev", "xr"), ("u_prev2", "u_prev"), ("u_prev", "uw"),
                 ("dc_prev", "dc"), ("psi", "psic"), ("iota", "iotac"), ("s", "sn"))
        out = "uw_x"
    wide = {r_.name for r_ in regs if r_.width >= iw}  # read as they are: no sign-extended view of them
    acts = [_bare(a, wide) for a in acts]
    steps, last = schedule(acts, {n: 0 for n in bounds})
    inits = tuple((reg, _bare_text(e, wide)) for reg, e in inits)
    out = _bare_text(out, wide)
    operands = {a.mul[0] for a in acts if a.mul}
    ma = max(r_.width for r_ in regs if r_.name in operands)
    if ma + mb > iw:  # the exact product is wider than the sums: the arithmetic takes its width
        return hdl_module(plan, prefix, header, ma + mb)
    return HdlModule(name=prefix, word=W, iw=iw, ma=ma, mb=mb, pw=ma + mb, regs=tuple(regs),
                     params=tuple(params), steps=tuple(steps), latency=last + 2, init_actions=inits, out_expr=out,
                     final=final, header=header)


def _s_reach(plan: ZohFixedPlan) -> int:
    """|s| at most (fine units): regime A's proved bound, regime B's (x_meas - x_ref) << FX + dc."""
    return plan.s_bound if plan.regime == "A" else 2 * plan.dc_bound


def _bare_text(text: str, wide: set[str]) -> str:
    return re.sub(r"\b(\w+)_x\b", lambda m: m.group(1) if m.group(1) in wide else m.group(0), text)


def _bare(a: Action, wide: set[str]) -> Action:
    return Action(a.dest, _bare_text(a.expr, wide), a.deps, a.mul, a.doc)


def _p(v: int, iw: int) -> str:
    return lit(v, iw)


def render_verilog(design, plan: ZohFixedPlan, prefix: str, output: dict) -> dict[str, str]:
    """``{P.v, P_report.md, P_report.json}``: the ZOH law's step as a Verilog module and its
    report (the plan's summary and the module's architecture)."""
    lines = plan_summary_lines(plan)
    text = banner(design, output, DESCRIPTION, design_summary(design), derived_summary(design) + lines)
    return module_files(hdl_module(plan, prefix, text), text, prefix, f"the ZOH law in {plan.fmt.name} as Verilog",
                        lines, {"format": plan.fmt.name, "acc_bits": plan.acc_bits, "rounding": plan.rounding})
