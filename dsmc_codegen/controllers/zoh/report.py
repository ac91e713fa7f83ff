"""The report beside the ZOH law's fixed-point files (``P_report.md``, ``P_report.json``): the
derived gains and the regime, the loop on the ZOH model and at the corners of the plant's
uncertainty, the plan (scales, coefficients, the state invariant) and the per-step bound."""

from __future__ import annotations

import json

from ...contract import DIGEST_TEXT, MARKER
from ...render import markdown as md
from ...version import __version__
from .fixed import ZohFixedPlan, state_bounds, step_error_terms
from .law import gain_rule
from .loop import closed_loop, corner_line


def report_dict(plan: ZohFixedPlan, prefix: str, warnings: list[str]) -> dict:
    g = gain_rule(plan.design)
    loop = closed_loop(plan.design)
    terms = step_error_terms(plan)
    return {
        "_generator": f"{MARKER} {__version__} -- do not edit; regenerate instead", "prefix": prefix,
        "law": "zoh", "format": plan.fmt.name, "acc_bits": plan.acc_bits, "rounding": plan.rounding,
        "warnings": warnings,
        "gains": {"regime": g.regime, "f1_hz": g.f1, "lambda_v_s": g.lambda_v, "lambda_p": g.lambda_p,
                  "lambda_i": g.lambda_i, "sigma": g.sigma, "gamma_f": g.gamma_f, "g_um_per_V": g.g, "eta_um": g.eta,
                  "phi_um": g.phi, "kappa_um": g.kappa, "given_by_hand": sorted(plan.design.zoh.given())},
        "stability": {**loop.as_dict(), "lines": loop.lines() + [corner_line(plan.design)]},
        "scales": {"u_fraction_bits": plan.f_u, "guard_bits": plan.out_shift, "fine_bits": plan.fx,
                   "kappa_fine": plan.kappa, "phi": plan.phi, "phi_shift": plan.phi_shift,
                   "sat_clamps": plan.sat_clamps},
        "coefficients": [{"name": q.name, "meaning": q.doc.split(":")[0], "real_value": q.unit_real, "unit": q.unit,
                          "mantissa": q.mantissa, "shift": q.shift, "rel_error": q.rel_error,
                          "significant_bits": q.significant_bits, "input_bound": q.input_bound}
                         for q in plan.coefficients()],
        "state_invariant": {k: list(v) for k, v in state_bounds(plan).items()},
        "per_step_error_bound_V": sum(terms.values()), "per_step_error_terms_V": terms,
    }


def report_json(r: dict) -> str:
    return json.dumps(r, indent=2, sort_keys=True) + "\n"


def report_markdown(r: dict, plan: ZohFixedPlan) -> str:
    g = r["gains"]
    out = [f"<!-- {r['_generator']} -->"]
    if r.get("inputs_digest"):
        out.append(f"<!-- {DIGEST_TEXT.format(digest=r['inputs_digest'])} -->")
    out += [f"# The ZOH law in {plan.fmt.name}: `{r['prefix']}`", ""]
    if r["warnings"]:
        out += ["## Warnings", "", *[f"- **{md.text(w)}**" for w in r["warnings"]], ""]
    given = f" (given by hand: {', '.join(g['given_by_hand'])})" if g["given_by_hand"] else ""
    out += ["## Gains", "", f"Regime {g['regime']}, f1 = {g['f1_hz']:.6g} Hz{given}.", "",
            "| lambda_v s | lambda_p | lambda_i | sigma | gamma_f | g um/V | eta um | phi um | kappa um |",
            "|---|---|---|---|---|---|---|---|---|",
            md.row([f"{g[k]:.6g}" for k in ("lambda_v_s", "lambda_p", "lambda_i", "sigma", "gamma_f", "g_um_per_V",
                                            "eta_um", "phi_um", "kappa_um")]), "",
            "## Stability on the plant", "", *[f"- {md.text(line)}" for line in r["stability"]["lines"]], "",
            "## Fixed point", "",
            f"{plan.acc_bits}-bit accumulator, u in Q.{plan.f_u} of u_fullscale ({plan.out_shift} bits below the "
            f"output LSB), the sliding variable, the fed-forward step and the integral in 1/2^{plan.fx} input LSB; "
            f"rounding {plan.rounding}. Each term is (mantissa x signal) >> shift, exact and within the accumulator "
            "for every input word and every state of the invariant.", "",
            "| name | meaning | real value | mantissa | shift | rel. error | bits | input bound |",
            "|---|---|---|---|---|---|---|---|"]
    for c in r["coefficients"]:
        out.append(md.row((c["name"], c["meaning"], f"{c['real_value']:.6g} {c['unit']}".strip(), c["mantissa"],
                           c["shift"], f"{c['rel_error']:.2e}", c["significant_bits"], c["input_bound"])))
    out += ["", "## State invariant", "", "| field | min | max |", "|---|---|---|"]
    out += [md.row((k, lo, hi)) for k, (lo, hi) in r["state_invariant"].items()]
    bound = r["per_step_error_bound_V"]
    out += ["", "## Per-step bound", "",
            f"|u_fixed - u_law| <= {bound:.3g} V ({bound / plan.u_lsb:.2f} output LSB) for one step from the same "
            "state, the law in float64:", "", "| part | V | output LSB |", "|---|---|---|"]
    out += [md.row((k, f"{v:.3g}", f"{v / plan.u_lsb:.3f}")) for k, v in r["per_step_error_terms_V"].items()]
    return "\n".join(out) + "\n"
