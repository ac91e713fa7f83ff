"""The PID's fixed-point step as a Verilog program (``render.verilog``): the plan's integer
program, the one ``fixed.PidFixedReference`` runs and ``templates/pid_fixed.c.j2`` writes.

The conditional integration needs the output without the new error first: acc1 = pd +
I(S) decides whether S takes e, and the output is pd + I(S) with the S that results. When
S is held the two are the same product, so the datapath always forms the second one (one
product more, no mux on the result). init's preset of S (u0 times K_INV) is the one
product outside the shared multiplier: a multiplication by a constant, in the init path.
"""

from __future__ import annotations

from ...render.c_text import banner
from ...render.verilog import Action, HdlModule, Reg, bits_for, clamp, module_files, schedule, shr
from .fixed import PidFixedPlan, plan_summary_lines
from .render import DESCRIPTION, pid_derived_summary, pid_design_summary


def hdl_module(plan: PidFixedPlan, prefix: str, header: str = "") -> HdlModule:
    W, A, r = plan.fmt.word, plan.acc_bits, plan.rounding
    mb = int(plan.mant_ctype[3:-2])
    iw = max(A + 2, W + mb + 2)  # partial sums, and init's u0 * K_INV, exactly
    s_width = bits_for(plan.s_max) if plan.ki is not None else 2
    regs = [Reg("xd_prev", W, "xd_k-1, input LSB", True),
            Reg("e_prev", W + 1, "e of the last call (xd - x), input LSB", True),
            Reg("integral", s_width, f"sum of e, input LSB, |integral| <= {plan.s_max}", True),
            Reg("e", W + 1, "xd_prev - x_meas, cycle 0"),
            Reg("xr", W, "x_ref, latched in cycle 0"), Reg("pd", iw, "P(e) + D(de)"),
            Reg("acc1", iw, "pd + I(S): the output if S does not take e"), Reg("acc", iw, "pd + I(S), S updated"),
            Reg("uc", iw, "acc clamped to [U_MIN_ACC, U_MAX_ACC]")]
    params = [("U_MIN_ACC", iw, plan.u_min_acc, f"u_min in Q.{plan.f_u} of u_fullscale"),
              ("U_MAX_ACC", iw, plan.u_max_acc, f"u_max in Q.{plan.f_u} of u_fullscale"),
              ("OUT_MIN", iw, plan.fmt.min_int, f"the output word's range: {plan.fmt.name}"),
              ("OUT_MAX", iw, plan.fmt.max_int, f"the output word's range: {plan.fmt.name}")]
    acts = [Action("e", "(xd_prev_x - x_meas_x)", ("xd_prev",), doc="e = xd_prev - x_meas"),
            Action("xr", "x_ref_x", doc="xd_k = x_ref")]
    if plan.kd.mantissa:
        regs.append(Reg("de", W + 2, "e - e_prev"))
        acts.append(Action("de", "(e_x - e_prev_x)", ("e", "e_prev"), doc="de = e - e_prev"))
    terms = [(q, sig) for q, sig in ((plan.kp, "e"), (plan.kd, "de")) if q.mantissa]
    for q, _ in terms:
        params.append((q.name, mb, q.mantissa, f"{q.doc.split(':')[0]} (mantissa, >> {q.shift})"))
    if not terms:
        acts.append(Action("pd", f"{iw}'sh0", doc="no P and no D term"))
    for k, (q, sig) in enumerate(terms):
        t = shr("prod_x", q.shift, r, iw)
        acts.append(Action("pd", t if k == 0 else f"(pd + {t})", () if k == 0 else ("pd",), (sig, q.name),
                           f"pd += shr_{r}({sig} * {q.name}, {q.shift})"))
    if plan.ki is not None:
        qi, qv = plan.ki, plan.kinv
        params += [(qi.name, mb, qi.mantissa, f"{qi.doc.split(':')[0]} (mantissa, >> {qi.shift})"),
                   ("K_INV", iw, qv.mantissa, f"{qv.doc.split(':')[0]} (mantissa, >> {qv.shift})")]
        ti = shr("prod_x", qi.shift, r, iw)
        acts += [Action("acc1", f"(pd + {ti})", ("pd",), ("integral", qi.name), "pd + I(S)"),
                 Action("integral", "(((acc1 >= U_MAX_ACC) && (e_x > 0)) || ((acc1 <= U_MIN_ACC) && (e_x < 0))) "
                        "? integral_x : (integral_x + e_x)", ("acc1", "e", "integral"),
                        doc="S takes e unless the output is at a limit and e pushes further"),
                 Action("acc", f"(pd + {ti})", ("pd",), ("integral", qi.name), "pd + I(S), S updated")]
        s_init = shr("(u0_x * K_INV)", qv.shift, r, iw)
        if plan.init_clamped:  # as the C: only where some output word's preset passes the bound
            params.append(("S_MAX", iw, plan.s_max, "anti-windup bound of the integral, input LSB"))
            s_init = clamp(s_init, "-S_MAX", "S_MAX")
    else:
        acts.append(Action("acc", "pd", ("pd",), doc="no integral term"))
        s_init = f"{iw}'sh0"
    acts.append(Action("uc", clamp("acc", "U_MIN_ACC", "U_MAX_ACC"), ("acc",), doc="clamp to [u_min, u_max]"))
    steps, last = schedule(acts, {"xd_prev": 0, "e_prev": 0, "integral": 0})
    ma = max([W + 2] + ([s_width] if plan.ki is not None else []))
    inits = (("xd_prev", "x_meas_x"), ("e_prev", f"{iw}'sh0"), ("integral", s_init))
    return HdlModule(name=prefix, word=W, iw=iw, ma=ma, mb=mb, pw=min(ma + mb, A), regs=tuple(regs),
                     params=tuple(params), steps=tuple(steps), latency=last + 2, init_actions=inits,
                     out_expr=clamp(shr("uc", plan.out_shift, r, iw), "OUT_MIN", "OUT_MAX"),
                     final=(("e_prev", "e"), ("xd_prev", "xr")), header=header)


def render_verilog(design, plan: PidFixedPlan, prefix: str, output: dict) -> dict[str, str]:
    """``{P.v, P_report.md, P_report.json}``: the PID step as a Verilog module and its report
    (the plan's summary and the module's architecture)."""
    lines = plan_summary_lines(plan)
    text = banner(design, output, DESCRIPTION, pid_design_summary(design), pid_derived_summary(design) + lines)
    return module_files(hdl_module(plan, prefix, text), text, prefix, f"the PID in {plan.fmt.name} as Verilog",
                        lines, {"format": plan.fmt.name, "acc_bits": plan.acc_bits, "rounding": plan.rounding})
