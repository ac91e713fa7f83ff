"""The quantisation report: what the chosen word lengths cost, in numbers.

Written beside the C as ``P_report.md`` (for people) and ``P_report.json`` (for
machines), and summarised on stderr. Everything is read from the
:class:`~dsmc_codegen.controllers.dsmc.plan.FixedPlan`; nothing here changes the generated code.

QSD widening. Eq. (26) bounds the quasi-sliding band by lambda_a lambda_s / kbar +
(lambda_a / kbar) delta_p. Quantisation acts as an added bounded perturbation of the
discrete model (5): an error du in the applied voltage enters as dbar du, and a
position error nu (|nu| <= q_x / 2, q_x the position LSB) in each of the three
positions of the one-step perturbation estimate (7) enters as
(|mbar| + |bbar| + |kbar|) q_x / 2. Hence

    QSD_q = QSD + (lambda_a / kbar) (|dbar| du + (|mbar| + |bbar| + |kbar|) q_x / 2)

with du the per-step bound on |u_fixed - u_float| (coefficients, roundings and the
output LSB).
"""

from __future__ import annotations

import json
import math

from ...version import __version__
from ...contract import DIGEST_TEXT, MARKER
from ...design.discretise import discretise, law_coefficients, qsd_width
from ...design.profiles import MEASURED, MEASURED_BY, advice
from ...fixed.converters import plan_converters
from ...errors import DsmcError, tag_warning
from ...render import markdown as md
from ..base import implausible_line, plausible, stability_hint
from .loop import closed_loop
from .plan import (GROUPINGS, FixedPlan, bar_volts, bound_lsb, choose_program, meets_bar, plan_fixed,
                   predicted_step_error, wide_mantissas)

QSD_WARN_FRACTION = 0.10  # a quasi-sliding band beyond a tenth of the full scale is worth a warning


def qsd_analysis(plan: FixedPlan, sensor_resolution: float | None = None) -> dict:
    d = plan.design
    dm = discretise(d)
    la = d.gains.lambda_a
    base = qsd_width(d, dm, 0.0)
    du = predicted_step_error(plan)
    q_x = max(plan.x_lsb, sensor_resolution or 0.0)
    dp_u = abs(dm.dbar) * du
    dp_x = (abs(dm.mbar) + abs(dm.bbar) + abs(dm.kbar)) * q_x / 2
    widening = la / abs(dm.kbar) * (dp_u + dp_x)
    return {"qsd_sampling_um": base, "qsd_delta_p_um": qsd_width(d, dm) - base if d.delta_p else 0.0,
            "du_per_step_V": du, "dp_from_u_um_per_s2": dp_u, "dp_from_x_um_per_s2": dp_x,
            "widening_um": widening, "qsd_quantised_um": qsd_width(d, dm) + widening, "q_x_um": q_x}


def suggest_word_length(plan: FixedPlan) -> int | None:
    """Smallest word W (8..32) whose LSB-driven widening stays below the sampling part.

    An estimate from the LSB terms alone (output rounding and position LSB, which
    dominate for well-scaled coefficients); C types come in 8, 16 and 32 bits."""
    d = plan.design
    dm = discretise(d)
    base = qsd_width(d, dm, 0.0)
    r = 0.5 if plan.rounding == "nearest" else 1.0
    for W in range(8, 33):
        lsb_u = d.scaling.u_fullscale * 2.0 ** -(W - 1)
        lsb_x = d.scaling.x_fullscale * 2.0 ** -(W - 1)
        wid = d.gains.lambda_a / abs(dm.kbar) * (abs(dm.dbar) * 2 * r * lsb_u
                                                  + (abs(dm.mbar) + abs(dm.bbar) + abs(dm.kbar)) * lsb_x / 2)
        if wid < base:
            return W
    return None


def _alternatives(plan: FixedPlan) -> dict:
    out = {}
    for g in GROUPINGS:
        try:
            p = plan_fixed(plan.design, plan.fmt, acc_bits=plan.acc_bits, rounding=plan.rounding, grouping=g)
            out[f"grouping {g}"] = predicted_step_error(p, include_output=False)
        except DsmcError as exc:
            out[f"grouping {g}"] = str(exc)
    for a in (32, 64):
        if a == plan.acc_bits:
            continue
        try:
            g = "sig" if plan.wide else plan.grouping  # wide exists with 32 bits only
            key = f"acc {a}" + (" (sig)" if plan.wide else "")
            p = plan_fixed(plan.design, plan.fmt, acc_bits=a, rounding=plan.rounding, grouping=g)
            out[key] = predicted_step_error(p, include_output=False)
        except DsmcError as exc:
            out[key] = str(exc)
    return out


def sub_lsb_terms(plan: FixedPlan) -> list[dict]:
    """Terms whose largest contribution to one step is below one output LSB."""
    c = law_coefficients(plan.design)
    out = []
    if c.c_s < plan.u_lsb:
        out.append({"term": "c_s sat(s) (switching term)", "max_V": c.c_s, "lsb_fraction": c.c_s / plan.u_lsb})
    for q, sig in plan.u_terms:
        per_lsb = abs(q.stored) * plan.acc_lsb * (1 if sig != "sw" else 2.0**plan.swf)
        if sig != "sw" and per_lsb < plan.u_lsb:
            out.append({"term": f"{q.doc.split(':')[0]} per input LSB", "max_V": per_lsb,
                        "lsb_fraction": per_lsb / plan.u_lsb})
    return out


def _signal_rows(plan: FixedPlan) -> list[dict]:
    d, W = plan.design, plan.fmt.word
    rows = [{"signal": "x_meas, x_ref, x2, x3, xd_prev", "type": plan.fmt.ctype, "format": plan.fmt.name,
             "lsb": f"{plan.x_lsb:.6g} um", "range": f"+-{plan.x_range:.6g} um"}]
    if plan.layout == "signals":
        rows += [
            {"signal": "e", "type": plan.diff_ctype, "format": "input LSB", "lsb": f"{plan.x_lsb:.6g} um",
             "range": f"+-{(1 << W) - 1} LSB (+-{2 * plan.x_range:.6g} um)"},
            {"signal": "eps_i = K_SI eps (state)", "type": plan.acc_ctype,
             "format": f"accumulator LSB x 2^{plan.sw_shift}, saturating", "lsb": f"{plan.acc_lsb:.3g} V / 2^"
             f"{plan.sw_shift}", "range": f"+-{plan.eps_i_bound} (eps +-{plan.eps_bound * plan.x_lsb:.6g} um)"},
            {"signal": "switching term -c_s sat(s/phi)", "type": plan.acc_ctype, "format": f"Q.{plan.f_u} of "
             f"{d.scaling.u_fullscale:g} V", "lsb": f"{plan.acc_lsb:.3g} V",
             "range": f"[-{plan.sw_clamp}, {plan.sw_clamp}]; before the shift |.| <= {plan.sw_pre_bound}"},
            {"signal": "per-signal sum", "type": plan.acc_ctype, "format": f"accumulator LSB x 2^{plan.lin_shift}",
             "lsb": f"{plan.acc_lsb:.3g} V / 2^{plan.lin_shift}",
             "range": f"+-{sum(abs(q.mantissa) for q, _ in plan.u_terms) << (W - 1)}"}]
        if plan.wide:
            rows[-1] = {"signal": "per-signal sum, high word hi + floor(lo / 2^S)", "type": plan.acc_ctype,
                        "format": f"accumulator LSB x 2^{plan.lin_shift}",
                        "lsb": f"{plan.acc_lsb:.3g} V / 2^{plan.lin_shift}", "range": f"+-{plan.hi_bound}"}
            n_f = plan.wide_shift
            rows.append({"signal": "per-signal sum, low word lo = u_frac + sum L_i x_i", "type": plan.acc_ctype,
                         "format": f"accumulator LSB x 2^{n_f}", "lsb": f"{plan.acc_lsb:.3g} V / 2^{n_f}",
                         "range": f"+-{(sum(abs(q.mantissa) for q, _ in plan.lo_terms) << (W - 1)) + (1 << n_f) - 1}"})
            rows.append({"signal": "u_frac (state): u_prev's fraction, the bits both shifts drop", "type": "uint16_t",
                         "format": f"accumulator LSB x 2^{n_f}", "lsb": f"{plan.acc_lsb:.3g} V / 2^{n_f}",
                         "range": f"[0, {(1 << n_f) - 1}]; 0 at a limit"})
    else:
        rows += [
            {"signal": "e and the differences", "type": plan.diff_ctype, "format": "input LSB",
             "lsb": f"{plan.x_lsb:.6g} um", "range": f"+-{(1 << W) - 1} LSB (+-{2 * plan.x_range:.6g} um)"},
            {"signal": "eps (state)", "type": plan.diff_ctype, "format": "input LSB, saturating",
             "lsb": f"{plan.x_lsb:.6g} um",
             "range": f"+-{plan.eps_bound} LSB (+-{plan.eps_bound * plan.x_lsb:.6g} um)"},
            {"signal": "sw = sat(s/phi)", "type": plan.acc_ctype, "format": f"Q.{plan.swf}",
             "lsb": f"2^-{plan.swf}", "range": f"[-1, 1]; before the clamp |.| <= {plan.sw_pre_bound}"}]
    rows += [
        {"signal": "u_prev (state), accumulator", "type": plan.acc_ctype, "format": f"Q.{plan.f_u} of "
         f"{d.scaling.u_fullscale:g} V", "lsb": f"{plan.acc_lsb:.3g} V",
         "range": f"[{plan.u_min_acc}, {plan.u_max_acc}]; sum |.| <= {plan.acc_bound}"},
        {"signal": "u (output)", "type": plan.fmt.ctype, "format": plan.fmt.name, "lsb": f"{plan.u_lsb:.6g} V",
         "range": f"[{d.limits.u_min:g}, {d.limits.u_max:g}] V"}]
    return rows


# How generated files are proved (prove/): what the report promises, in its own words.
PROOF = {
    "render_check": "verify DIR first renders the files again from the header's config line and requires the "
                    "same text (--skip-render-check proves the files as they stand, with the vectors alone)",
    "vectors": "random over the whole input range, set-point steps, sinusoids, full-scale extremes with sign flips, "
               "long pushes against each limit held and unwound, a closed-loop trajectory, init again with u0 "
               "across the output range and beyond its limits; 20 000 at generation, 100 000 for verify DIR, "
               "2 000 on a simulated processor",
    "comparison": "every output and every state field after init and after every step, bit for bit against the "
                  "integer-only reference built from the same primitives as c_runtime/dsmc_fixed.h",
    "formal": "verify DIR --formal: Frama-C EVA proves that the step has no run-time error for every input and "
              "every state inside the invariant the header states in ACSL, and that the invariant holds again "
              "after init and after step",
}


def _program(plan: FixedPlan) -> str:
    return f"{plan.fmt.name} {plan.grouping}/acc{plan.acc_bits}"


def _wider(fmt_name: str, word: int) -> str:
    return {8: "--fixed q15", 16: "--fixed q31"}.get(word, "")


def accuracy_warning(plan: FixedPlan) -> str | None:
    """One line when the plan's per-step bound is above the bar (whether the program was
    forced or is the best the format has: the text depends on the plan only, so that
    verify DIR renders the same report again from the config line)."""
    if meets_bar(plan):
        return None
    b = predicted_step_error(plan)
    best = choose_program(plan.design, plan.fmt, None, plan.rounding)
    if meets_bar(best):
        hint = (f"--acc {best.acc_bits} --grouping {best.grouping} gives {bound_lsb(best):.2f} LSB (the default, "
                "without --acc and --grouping, picks the cheapest program within the bar)")
    else:
        wider = _wider(plan.fmt.name, plan.fmt.word)
        hint = (f"no program of {plan.fmt.name} is within the bar at this T (best {best.grouping}/acc"
                f"{best.acc_bits}, {bound_lsb(best):.2f} LSB)" + (f"; a wider word ({wider})" if wider else "")
                + "; a longer T shrinks the coefficients that grow as 1/T^2")
    return tag_warning("accuracy-above-bar", f"accuracy: {_program(plan)} has a per-step bound of "
                       f"{bound_lsb(plan):.3g} output LSB ({b:.3g} V); expected at most "
                       f"{bar_volts(plan) / plan.u_lsb:.3g} LSB ({bar_volts(plan):.3g} V). hint: {hint}")


def io_lines(plan: FixedPlan) -> list[str]:
    """With [io]: what the header's integer conversions are, and the full scales that make a
    multiply a plain shift."""
    io = plan.design.io
    if io is None:
        return []
    sc = plan.design.scaling
    conv = plan_converters(plan.fmt, sc.x_fullscale, sc.u_fullscale, io)
    out = []
    for name, c, fs, unit, key in (("ADC", conv.adc, sc.x_fullscale, "um", "adc_fullscale"),
                                   ("DAC", conv.dac, sc.u_fullscale, "V", "dac_fullscale")):
        how = {"shl": f"a left shift by {c.k}", "shr": f"a rounded right shift by {c.k}",
               "mul": f"a multiply by {c.m} and a rounded shift by {c.k}"}[c.kind]
        out.append(f"io: {name} conversion {how}" + ("" if c.kind != "mul" else
                   f"; {key} = {fs:g} {unit} times a power of two would make it a plain shift"))
    return out


def acc32_alternative(plan: FixedPlan) -> dict | None:
    """Where a 16-bit (or narrower) word runs a 64-bit accumulator: the best 32-bit program,
    its bound, and what the two cost on the AVR (the paper's q15 step, ``design.profiles``'s
    measurements), so that the trade-off the default made is on the page; else None."""
    if plan.acc_bits != 64 or plan.fmt.word > 16:
        return None
    try:
        alt = choose_program(plan.design, plan.fmt, 32, plan.rounding)
    except (DsmcError, ArithmeticError):
        return None
    m = MEASURED["avr"]
    return {"grouping": alt.grouping, "bound_lsb": float(f"{bound_lsb(alt):.6g}"), "meets_bar": meets_bar(alt),
            "avr_cycles_acc32": m[("q15", 32)], "avr_cycles_acc64": m[("q15", 64)], "measured_by": MEASURED_BY}


COEFFICIENT_MIN_BITS = 4  # a nonzero coefficient that keeps fewer significant bits is named in a warning


def coefficient_warning(plan: FixedPlan) -> str | None:
    """One line naming the nonzero coefficients that quantise to 0 or keep fewer than
    COEFFICIENT_MIN_BITS significant bits (``--T 4`` meant as 4 ms: c_m - c_b and -c_m vanish)."""
    lost = [q for q, _ in plan.sw_terms + plan.u_terms
            if q.real != 0.0 and (q.mantissa == 0 or q.significant_bits < COEFFICIENT_MIN_BITS)]
    if not lost:
        return None
    names = ", ".join(f"{q.name} = {q.unit_real:.3g} {q.unit} ({'0' if q.mantissa == 0 else q.significant_bits} bits)"
                      for q in lost)
    return tag_warning("quantisation-coefficient-lost",
                       f"quantisation: {len(lost)} coefficient{'s' if len(lost) > 1 else ''} of {_program(plan)} "
                       f"{'quantise' if len(lost) > 1 else 'quantises'} to 0 or keep{'' if len(lost) > 1 else 's'} "
                       f"fewer than {COEFFICIENT_MIN_BITS} significant bits: {names}; expected every term of the law "
                       "in the step. hint: check T (in seconds) and the model, or a wider word")


def qsd_warning(plan: FixedPlan, q: dict) -> str | None:
    fs = plan.design.scaling.x_fullscale
    band = q["qsd_quantised_um"]
    if band <= QSD_WARN_FRACTION * fs:
        return None
    wider = _wider(plan.fmt.name, plan.fmt.word)
    return tag_warning("quantisation-qsd-band",
                       f"quantisation: {plan.fmt.name}'s predicted quasi-sliding band is {band:.3g} um, "
                       f"{band / fs:.0%} of the {fs:g} um full scale; expected at most {QSD_WARN_FRACTION:.0%}. hint: "
                       + (f"a wider word ({wider})" if wider else "a larger lambda_s / kbar share of the band (eq. 26)"))


def implausible(plan: FixedPlan) -> str | None:
    """The one-line refusal of a design whose per-step bound is a sizeable part of the output
    range (``controllers.base.implausible_line``), or None."""
    b = predicted_step_error(plan)
    if plausible(b, plan.design):
        return None
    best = choose_program(plan.design, plan.fmt, None, plan.rounding)
    fix = (f"--acc {best.acc_bits} --grouping {best.grouping} ({bound_lsb(best):.2f} LSB), or "
           if plausible(predicted_step_error(best), plan.design) and best != plan else "")
    return implausible_line(_program(plan), b, bound_lsb(plan), plan.design, fix)


def _wide_rows(plan: FixedPlan) -> list[dict]:
    """wide: one row per signal, with the full mantissa M = H 2^S + L at 2^(lin_shift + S) and
    its two words; the products the C forms are H x and L x, so their bound is the larger."""
    xb, sh = 1 << (plan.fmt.word - 1), plan.wide_shift
    rows = []
    for m, (h, _), (lo, _) in zip(wide_mantissas(plan), plan.u_terms, plan.lo_terms):
        bound = max(abs(h.mantissa), abs(lo.mantissa)) * xb
        rows.append({"name": h.name[2:], "meaning": h.doc.rsplit(",", 1)[0], "real_value": h.unit_real,
                     "unit": h.unit, "K_real": h.real, "mantissa": m, "shift": sh, "K_stored": m / 2.0**sh,
                     "rel_error": abs(m / 2.0**sh - h.real) / abs(h.real) if h.real else 0.0,
                     "significant_bits": abs(m).bit_length(), "input_bound": xb, "product_bound": bound,
                     "product_headroom_bits": (plan.acc_bits - 1) - math.log2(max(bound, 1)),
                     "words": {h.name: h.mantissa, lo.name: lo.mantissa}})
    return rows


def report_dict(plan: FixedPlan, prefix: str, target=None) -> dict:
    """``target``: a profiles.TargetProfile, or None (no target named)."""
    coefs = [{"name": q.name, "meaning": q.doc, "real_value": q.unit_real, "unit": q.unit,
              "K_real": q.real, "mantissa": q.mantissa, "shift": q.shift, "K_stored": q.stored,
              "rel_error": q.rel_error, "significant_bits": q.significant_bits, "input_bound": q.input_bound,
              "product_bound": q.product_bound, "product_headroom_bits":
                  (plan.acc_bits - 1) - math.log2(max(q.product_bound, 1))}
             for q, _ in plan.sw_terms + plan.u_terms]
    if plan.wide:
        coefs[len(plan.sw_terms):] = _wide_rows(plan)
    W = plan.fmt.word
    signals = _signal_rows(plan)
    sat_ops = (["eps_i += K_SI e: held at +-EPS_I_MAX = K_SI E (anti-windup)",
                "switching term: clamped to [-c_s, c_s] (eq. 29 as clamp(c_s s/phi, -c_s, c_s))"]
               if plan.layout == "signals" else
               ["eps += e: held at +-EPS_MAX (anti-windup)", "sw: clamped to [-1, 1] (eq. 29)"])
    sat_ops += [
               "u: clamped to [u_min, u_max], and stored clamped",
               f"output: rounded to {plan.fmt.name} and saturated (only the top LSB can be cut)"]
    if plan.saturating:
        sat_ops.append("increment sum: saturating adds (range not provable)")
    qsd = qsd_analysis(plan)
    loop = closed_loop(plan.design)
    warnings = [w for w in (loop.warning("the DSMC with these gains", hint=lambda: stability_hint("dsmc", plan.design)),
                            accuracy_warning(plan), coefficient_warning(plan),
                            qsd_warning(plan, qsd)) if w]
    return {
        "warnings": warnings,
        "acc32_alternative": acc32_alternative(plan),
        **({"io": io_lines(plan)} if plan.design.io is not None else {}),
        "stability": {**loop.as_dict(), "lines": loop.lines()},
        "_generator": f"{MARKER} {__version__} -- do not edit; regenerate instead",
        "prefix": prefix, "format": plan.fmt.name, "word_bits": W, "acc_bits": plan.acc_bits,
        "rounding": plan.rounding, "grouping": plan.grouping, "signals": signals, "coefficients": coefs,
        "shifts": ({"switching_path": plan.sw_shift, "per_signal_sum": plan.lin_shift, "output": plan.out_shift}
                   if plan.layout == "signals" else
                   {"per_term": {q.name: q.shift for q, _ in plan.sw_terms + plan.u_terms},
                    "output": plan.out_shift}),
        "accumulator": {"bound": plan.acc_bound, "headroom_bits": (plan.acc_bits - 1) - math.log2(plan.acc_bound),
                        "guard_bits_below_output_lsb": plan.out_shift, "saturating_sum": plan.saturating},
        "saturating_operations": sat_ops, "sub_lsb_terms": sub_lsb_terms(plan),
        "per_step_error_bound_V": predicted_step_error(plan),
        "per_step_error_bound_without_output_rounding_V": predicted_step_error(plan, include_output=False),
        "alternatives_per_step_error_V": _alternatives(plan),
        "qsd": qsd, "suggested_min_word_bits": suggest_word_length(plan),
        "notes": list(plan.notes),
        "proof": PROOF,
        "target": ({"name": target.name, "description": target.description,
                    "advice": advice(target, plan.fmt.name, plan.acc_bits)} if target else None),
    }


def report_json(plan: FixedPlan, prefix: str, r: dict | None = None) -> str:
    """``r``: the plan's :func:`report_dict`, if the caller already has it."""
    return json.dumps(r or report_dict(plan, prefix), indent=2, sort_keys=True) + "\n"


def report_summary_lines(plan: FixedPlan, short: bool = False, r: dict | None = None) -> list[str]:
    r = r or report_dict(plan, "")
    q = r["qsd"]
    lines = [f"fixed point: {plan.fmt.name} I/O, {plan.acc_bits}-bit accumulator, u_prev in Q.{plan.f_u} "
             f"({plan.out_shift} guard bits), rounding {plan.rounding}, grouping {plan.grouping}",
             f"per-step |u_fixed - u_float| <= {r['per_step_error_bound_V']:.3g} V "
             f"({r['per_step_error_bound_V'] / plan.u_lsb:.2f} output LSB; "
             f"{r['per_step_error_bound_without_output_rounding_V']:.3g} V before output rounding)",
             f"QSD: {q['qsd_sampling_um']:.4g} um (eq. 26) + {q['widening_um']:.4g} um from quantisation = "
             f"{q['qsd_quantised_um']:.4g} um"]
    alt = r.get("acc32_alternative")
    if alt:
        lines.append(f"64-bit accumulator: {bound_lsb(plan):.2f} LSB; the 32-bit alternative, --acc 32 --grouping "
                     f"{alt['grouping']}, has {alt['bound_lsb']:.2f} LSB"
                     f"{'' if alt['meets_bar'] else ' (above the bar)'} and costs on an AVR about "
                     f"{alt['avr_cycles_acc32']} cycles a step against {alt['avr_cycles_acc64']} (the paper's q15 "
                     f"step; {alt['measured_by']})")
    lines += r.get("io", [])
    if r.get("target"):
        lines += [f"target {r['target']['name']}: {a}" for a in r["target"]["advice"]]
    if not short:
        worst = min(r["coefficients"], key=lambda c: c["significant_bits"])
        lines.append(f"coefficients: fewest bits {worst['significant_bits']} ({worst['name']}), largest rel. error "
                     f"{max(c['rel_error'] for c in r['coefficients']):.1e}")
        for t in r["sub_lsb_terms"]:
            lines.append(f"sub-LSB: {t['term']}: {t['max_V']:.3g} V = {t['lsb_fraction']:.2f} output LSB "
                         "(kept by u_prev's guard bits)")
        if r["suggested_min_word_bits"]:
            lines.append(f"smallest word keeping the quantisation part below the sampling part: "
                         f"~{r['suggested_min_word_bits']} bits")
    return lines


def _warning_block(warnings: list[str]) -> list[str]:
    return ["## Warnings", ""] + [f"- **{w}**" for w in warnings] + [""] if warnings else []


def report_markdown(plan: FixedPlan, prefix: str, r: dict | None = None) -> str:
    r = r or report_dict(plan, prefix)
    d = plan.design
    q = r["qsd"]
    out = [f"<!-- {r['_generator']} -->"]
    if r.get("inputs_digest"):  # set by render_fixed: which generation this report is of
        out.append(f"<!-- {DIGEST_TEXT.format(digest=r['inputs_digest'])} -->")
    out += [f"# Quantisation report: `{prefix}` in {plan.fmt.name}", "",
           f"{plan.fmt.word}-bit I/O, {plan.acc_bits}-bit accumulator, rounding **{plan.rounding}**, grouping "
           f"**{plan.grouping}** (`sig`: one product per input word, mantissas on a common scale summing to "
           "zero, c_s in the clamp -- seven W x W-bit products, three shifts; `ed`: c_e e + c_d (xd - x1); "
           "`di`: c_d (xd - xd_prev) - c_i e -- per-coefficient shifts" + (
               "; `wide`: sig with each per-signal mantissa in two 16-bit words, M = H 2^S + L, summed in two "
               "32-bit words with the carry of the low one, u_prev's fraction kept in the state (u_frac) so that "
               "the sum is never rounded -- twelve 16 x 16-bit products, four shifts"
               if plan.wide else "") + ").", "",
           *_warning_block(r["warnings"]),
           *(["## Integer I/O", "", *[f"- {md.text(line)}" for line in r["io"]], ""] if r.get("io") else []),
           "## Signals and states", "", "| signal | C type | format | LSB | range |", "|---|---|---|---|---|"]
    out += [md.row((s["signal"], f"`{s['type']}`", s["format"], s["lsb"], s["range"])) for s in r["signals"]]
    out += ["", "## Coefficients", "",
            "K is in output units per input unit (accumulator LSB per input LSB, or per sw LSB); stored as "
            "mantissa x 2^-shift, rounded once by the rule " +
            ("floor(v + 1/2)" if plan.rounding == "nearest" else "floor(v)") +
            ("; then the fewest per-signal mantissas (K_X*) are moved by one toward their values until they "
             "sum to exactly zero." if plan.layout == "signals" else "."), "",
            "| name | meaning | real value | K real | mantissa | shift | K stored | rel. error | bits | headroom |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for c in r["coefficients"]:
        out.append(md.row((c["name"], c["meaning"], f"{c['real_value']:.6g} {c['unit']}", f"{c['K_real']:.8g}",
                           c["mantissa"], c["shift"], f"{c['K_stored']:.8g}", f"{c['rel_error']:.2e}",
                           c["significant_bits"], f"{c['product_headroom_bits']:.2f} bits")))
    if plan.wide:
        out += ["", f"The per-signal mantissas are stored as two words, M = H 2^{plan.lo_shift} + L, the H and "
                "the L each summing to zero: " + ", ".join(
                    f"{k} = {v}" for c in r["coefficients"] if "words" in c for k, v in c["words"].items()) + "."]
    acc = r["accumulator"]
    out += ["", "## Range proof", "",
            f"Every product |M| x |input bound| and the sum |u_prev| + sum |terms| <= {plan.acc_bound} fit "
            f"the {plan.acc_bits}-bit accumulator with {acc['headroom_bits']:.2f} bits of headroom "
            "(interval arithmetic over the whole input range; repeated as static asserts in the C).", "",
            "Operations that saturate or clamp:", ""]
    out += [f"- {s}" for s in r["saturating_operations"]]
    out += ["", "## Terms below one output LSB", ""]
    if r["sub_lsb_terms"]:
        out += [f"- {t['term']}: {t['max_V']:.3g} V = **{t['lsb_fraction']:.3f} LSB**; u_prev keeps "
                f"{plan.out_shift} bits below the output LSB so it integrates instead of vanishing."
                for t in r["sub_lsb_terms"]]
    else:
        out.append("- none")
    out += ["", "## Error budget", "",
            f"- per step, from the same state: |u_fixed - u_float| <= **{r['per_step_error_bound_V']:.3g} V** "
            f"({r['per_step_error_bound_V'] / plan.u_lsb:.2f} output LSB), of which "
            f"{r['per_step_error_bound_without_output_rounding_V']:.3g} V before the output rounding "
            + ("(coefficient error x largest input, no rounding of the per-signal sum, whose dropped bits u_frac keeps, "
               "+ the sw error x c_s; from the same state means with u_frac);" if plan.wide else
               "(coefficient error x largest input + one rounding per term + the sw error x c_s);"),
            "- what the alternatives would give (before output rounding):"]
    for k, v in r["alternatives_per_step_error_V"].items():
        out.append(f"  - {k}: " + (f"{v:.3g} V" if isinstance(v, float) else f"not possible ({v})"))
    out += ["", "## Quasi-sliding band", "",
            "QSD_q = lambda_a lambda_s / kbar + (lambda_a / kbar) delta_p + (lambda_a / kbar) (|dbar| du + "
            "(|mbar| + |bbar| + |kbar|) q_x / 2)", "",
            f"- sampling part (eq. 26): {q['qsd_sampling_um']:.4g} um",
            f"- delta_p part: {q['qsd_delta_p_um']:.4g} um" + ("" if d.delta_p else " (no delta_p given)"),
            f"- quantisation part: {q['widening_um']:.4g} um (du = {q['du_per_step_V']:.3g} V, q_x = "
            f"{q['q_x_um']:.4g} um)",
            f"- total: **{q['qsd_quantised_um']:.4g} um**"]
    if r["suggested_min_word_bits"]:
        out.append(f"- smallest word whose quantisation part stays below the sampling part (LSB terms): "
                   f"~{r['suggested_min_word_bits']} bits")
    out += ["", "## Stability on the plant", "",
            "The loop linearised inside the boundary layer (no clamp) on the model (5) the law is built on and on "
            "the exact zero-order-hold model of (2) at the same T (u_k computed from x_k-1 and held over the next "
            "period), and a set-point step simulated through the output limits on the ZOH model with the float64 "
            "law (design/stability.py):", ""] + [f"- {line}" for line in r["stability"]["lines"]]
    if r.get("target"):
        t = r["target"]
        out += ["", f"## Target: {t['name']}", "", f"{t['description']}.", ""] + [f"- {a}" for a in t["advice"]]
    out += ["", "## How these files are proved", ""] + [f"- {k.replace('_', ' ')}: {v}." for k, v in
                                                       r["proof"].items()]
    if r["notes"]:
        out += ["", "## Notes", ""] + [f"- {n}" for n in r["notes"]]
    return "\n".join(out) + "\n"
