"""The ZOH law rendered as C (``--law zoh``): float (``templates/zoh_float.c.j2``) and fixed
point (``templates/zoh_fixed.c.j2`` with the plan of :mod:`~dsmc_codegen.controllers.zoh.fixed`).

The same call convention, types, macros, banner and runtime headers as the paper's DSMC (the
header is the shared ``controller.h.j2`` with this law's state and docs), so firmware,
``build`` and ``verify`` treat both laws alike. The step is the regrouped form of
:class:`~dsmc_codegen.controllers.zoh.law.ZohCoefficients`, operation by operation what
:mod:`~dsmc_codegen.controllers.zoh.emulate` does.
"""

from __future__ import annotations

import math

from ...contract import FUNCTIONS, CFunction, carried_digest
from ...design.model import Design
from ...design.profiles import TargetProfile
from ...fixed import primitives as fp
from ...fixed.floats import bound_at_least, limits
from ...fixed.formats import FloatFormat, c_int_type
from ...render.c_text import (Description, StateField, abi_check, banner, c_float_literal, c_int_literal,
                              controller_header, environment, file_set, tail_tags, fixed_coefficient, float_coefficients,
                              rounding_doc)
from .emulate import constants
from .report import report_dict, report_json, report_markdown
from .fixed import MANT_BITS, TERM_BITS, WORD, TermProgram, limit_words, plan_summary_lines, zoh_ops
from .law import IOTA_FULLSCALES, PSI_LIMITS, REGIME_BOUNDARY, ZohModel, coefficients, gain_rule

DESCRIPTION = Description("ZOH-aware sliding-mode step", (
    "the sliding-mode law of Q. Xu, IET Control Theory Appl. 2013, designed on the exact",
    "zero-order-hold model of the plant (--law zoh), with its gain rule."))

FUNCTIONS_ZOH = (
    CFunction(FUNCTIONS[0].ret, "init", FUNCTIONS[0].params,
              "Reset the law at rest at x0 under u0: the last positions x0, the last outputs u0 (clamped), the "
              "perturbation estimate that holds x0 under u0, no integral, no reference motion."),
    FUNCTIONS[1],
)

NONFINITE_LINE = "non-finite x_meas or x_ref (NaN, +-inf): the state is left as it was, the last output returned"

_DOCS = {
    "R_V1": "velocity from D1 = x_k-1 - x_k-2, 1/s", "R_V2": "velocity from D2 = x_k-2 - x_k-3, 1/s",
    "R_V3": "velocity from du = u_k-1 - u_k-2, um/(V s)", "R_M1": "dmu from D1, V/um", "R_M2": "dmu from D2, V/um",
    "R_M3": "dmu from du", "INV_G0": "1/G0 = k/d, V/um", "GAMMA_F": "gamma_f, the perturbation low-pass",
    "LAMBDA_V": "lambda_v, s", "LAMBDA_V_T": "lambda_v / T", "LAMBDA_P": "lambda_p", "LAMBDA_I": "lambda_i",
    "LAMBDA_A": "lambda_p + lambda_i", "C_V": "(lambda_v (1 - Phi22) - lambda_A Phi12) / g, V s/um",
    "C_I": "lambda_i / g, V/um", "C_DV": "lambda_v / (g T), V/um", "C_F": "lambda_A / g, V/um",
    "C_S": "eta / g, V", "G": "g = d s_k / d u_k, um/V", "PHI": "phi, the boundary layer, um",
    "INV_PHI": "1/phi, 1/um", "KAPPA": "kappa, the largest change of the fed-forward step, um",
}


def design_summary(design: Design) -> list[str]:
    p, lim, sc = design.plant, design.limits, design.scaling
    return [
        f"plant:    b = {p.b!r} 1/s, k = {p.k!r} 1/s^2, d = {p.d!r} um/(V s^2)",
        f"sampling: T = {design.T!r} s",
        f"law:      zoh (gain rule, bandwidth = {design.bandwidth!r} Hz)",
        f"limits:   u_min = {lim.u_min!r} V, u_max = {lim.u_max!r} V",
        f"scaling:  x_fullscale = {sc.x_fullscale!r} um, u_fullscale = {sc.u_fullscale!r} V",
    ]


def derived_summary(design: Design) -> list[str]:
    g, m = gain_rule(design), ZohModel.of(design)
    wt = m.omega_n * design.T
    where = (f"omega_n T = {wt:.4g} < {REGIME_BOUNDARY:g}: velocity in the sliding variable" if g.regime == "A" else
             f"omega_n T = {wt:.4g} >= {REGIME_BOUNDARY:g}: the resonance near or past Nyquist, DC-gain model")
    given = design.zoh.given()
    how = f"derived; given by hand: {', '.join(given)}" if given else "derived"
    lines = [f"regime {g.regime} ({where}); f1 = {g.f1:.6g} Hz",
             f"gains ({how}): lambda_v = {g.lambda_v:.6g} s, lambda_p = {g.lambda_p:.6g}, lambda_i = "
             f"{g.lambda_i:.6g}, sigma = {g.sigma:.6g}, gamma_f = {g.gamma_f:.6g},",
             f"     eta = {g.eta:.6g} um, phi = {g.phi:.6g} um, kappa = {g.kappa:.6g} um, g = {g.g:.6g} um/V; "
             f"ZOH zero -b2/b1 = {-m.b2 / m.b1:.6g} (kept a zero of the loop)"]
    if g.regime == "A":
        c = coefficients(design)
        lines.append(f"anti-windup: bumpless; iota = lambda_i eps held within +-{IOTA_FULLSCALES:g} x_fullscale "
                     f"= {c.iota_max:.7g} um, psi = x/G0 - f_hat within +-{PSI_LIMITS:g} |u|max = {c.psi_max:.7g} V")
    return lines


def target_lines(prof: TargetProfile | None, fmt_name: str) -> list[str]:
    """What this format means on the target (the cycle counts the tool quotes are the paper
    law's, so none is quoted here)."""
    if prof is None:
        return []
    out = []
    if fmt_name not in prof.fpu:
        out.append(f"{prof.name} has no {fmt_name} hardware: every operation is a software-float library call")
    if fmt_name == "f64" and prof.int_bits == 16:
        out.append("avr-gcc's double is 32 bits; f64 there is f32")
    return [f"target {prof.name}: {a}" for a in out]


def state_fields(prefix: str, fmt, regime: str) -> list[StateField]:
    x, u, c = f"{prefix}_x_t", f"{prefix}_u_t", fmt.ctype
    fields = [StateField(x, "xd_prev", "xd_k-1, um"),
              StateField(c, "dc_prev", "the last fed-forward reference step, um"),
              StateField(u, "u_prev", "u_k-1 as clamped, V")]
    if regime == "A":
        fields = ([StateField(x, "x2", "x_k-2, um"), StateField(x, "x3", "x_k-3, um")] + fields
                  + [StateField(u, "u_prev2", "u_k-2, V"),
                     StateField(c, "psi", "x/G0 - f_hat: the position's DC input less the perturbation estimate, V"),
                     StateField(c, "iota", "lambda_i eps: the integral of the error, um")])
    return fields


def render_float(design: Design, fmt: FloatFormat, prefix: str, output: dict,
                 prof: TargetProfile | None) -> dict[str, str]:
    c = coefficients(design)
    text = banner(design, output, DESCRIPTION, design_summary(design),
                  derived_summary(design) + [NONFINITE_LINE] + target_lines(prof, fmt.name))
    fields = state_fields(prefix, fmt, c.regime)
    header = controller_header(design, fmt, prefix, fields, text, FUNCTIONS_ZOH)
    lo, hi = (float(v) for v in limits(design.limits.u_min, design.limits.u_max, fmt.bits))  # rounded inward
    rows = [(name, v, _DOCS[name]) for name, v in constants(c).items()]
    rows += [("U_MIN_Q", lo, "u_min, V"), ("U_MAX_Q", hi, "u_max, V")]
    if c.regime == "A":
        rows.append(("IOTA_MAX", float(bound_at_least(c.iota_max, fmt.bits)), "the bound of iota, um"))
        rows.append(("PSI_MAX", float(bound_at_least(c.psi_max, fmt.bits)), "the bound of psi, V"))
    assert all(math.isfinite(v) for _, v, _ in rows)  # the design's ranges keep every coefficient finite
    body = environment().get_template("zoh_float.c.j2").render(
        banner=text, P=prefix, PU=prefix.upper(), abi_check=abi_check(prefix, text), fmt=fmt.name, ctype=fmt.ctype,
        zero=c_float_literal(0.0, fmt), one=c_float_literal(1.0, fmt), regime=c.regime,
        coefficients=float_coefficients(prefix, fmt, rows), tags=tail_tags(fields, prefix, fmt))
    return file_set(prefix, fmt, header, body)


def fixed_asserts(plan, prefix: str) -> list[dict]:
    """The range proof as C constant expressions that cannot themselves overflow: each
    product within its term (the two-word program: each partial product within int32), and
    the proved bounds of the sums and the state within the accumulator."""
    C = f"INT{plan.acc_bits}_C"
    if plan.two_word:
        top, out = "INT32_MAX", []
        for pr in plan.programs.values():
            q = plan.coefs[pr.name]
            vb, vhb, vlb = q.input_bound, (q.input_bound >> WORD) + 1, (1 << WORD) - 1
            factors = {"v M": (pr.hi, vb), "v H": (pr.hi, vb), "v L": (pr.lo, vb), "vh M": (pr.hi, vhb),
                       "vl M": (pr.lo, vlb), "vh L": (pr.lo, vhb), "vl L": (pr.lo, vlb)}
            for what, bound in pr.bounds.items():
                if what in factors:
                    w, b = factors[what]
                    cond = f"INT32_C({abs(w)}) <= INT32_MAX / INT32_C({b})"
                else:
                    cond = f"INT32_C({bound}) <= INT32_MAX"
                out.append({"cond": cond, "name": f"{q.name.lower()}_{_c_name(what)}_fits"})
    else:
        top = f"{C}({(1 << (TERM_BITS[plan.acc_bits] - 1)) - 1})"
        out = [{"cond": f"{C}({abs(q.mantissa)}) <= {top} / {C}({q.input_bound})",
                "name": f"{q.name.lower()}_fits"} for q in plan.coefficients() if q.mantissa]
    sums = {"un_fits": plan.un_bound, "dc_fits": 2 * plan.dc_bound + plan.kappa}
    if plan.regime == "A":
        sums.update({"psi_fits": plan.psi_sum_bound, "s_fits": plan.s_bound, "iota_fits": plan.iota_sum_bound})
    out += [{"cond": f"{C}({v}) <= {top}", "name": name} for name, v in sums.items()]
    # the fed-forward step's hold never acts (|dc| <= max(|dc_prev|, |jump << FX|) by induction); it is
    # there so that an interval analysis proves the bound too: its value is the proof's, pinned here
    out.append({"cond": f"{prefix.upper()}_DC_MAX == {C}({plan.dbound}) * {C}({1 << plan.fx})",
                "name": "dc_max_is_the_bound"})
    return out


PAIR_MAX = 65535  # |v| <= this: the 8-bit shape's word pair (P_word_pair) holds v


def eight_bit_shape(plan) -> bool:
    """Whether regime B's step gets its 8-bit shape (DSMC_8BIT_SHAPE) beside the 32-bit one:
    q15 words, the 32-bit accumulator, rounding to nearest (the shape's output primitive), and
    both terms' inputs within a 16-bit pair (|dc| <= DC_MAX, |sc| <= PHI) whose product with
    the half of its rounding fits an offset-binary word (``shape8_asserts``)."""
    if not (plan.regime == "B" and plan.acc_bits == 32 and plan.fmt.word == 16 and plan.rounding == "nearest"):
        return False
    return all(abs(q.mantissa) * q.input_bound + ((1 << q.shift) >> 1) <= fp.INT32_MAX
               and q.input_bound <= PAIR_MAX for q in (plan.coefs["K_F"], plan.coefs["K_S"]))


def shape8_asserts(plan, prefix: str) -> list[dict]:
    """The 8-bit shape's bounds, re-derived by the compiler: each term's input within its
    word pair, and its product plus the half of its rounding within +-2^31 (so that it plus
    2^31 is a uint32 word); the sums are the 32-bit shape's (un_fits)."""
    PU = prefix.upper()
    out = [{"cond": f"{PU}_DC_MAX <= INT32_C({PAIR_MAX})", "name": "dc_pair_fits"},
           {"cond": f"INT32_C({plan.coefs['K_S'].input_bound}) <= INT32_C({PAIR_MAX})", "name": "sc_pair_fits"}]
    for q in (plan.coefs["K_F"], plan.coefs["K_S"]):
        out.append({"cond": f"INT32_C({abs(q.mantissa)}) <= (INT32_MAX - INT32_C({(1 << q.shift) >> 1})) / "
                            f"INT32_C({q.input_bound})", "name": f"{q.name.lower()}_ob_fits"})
    return out


def _c_name(what: str) -> str:
    """A partial product's name in an assert's name: "v H + vh L" -> "vh_plus_vhl"."""
    words = {"v M": "vm", "v H": "vh", "v L": "vl", "vh M": "vhm", "vl M": "vlm", "vh L": "vhl", "vl L": "vll",
             "v H + vh L": "x", "X + floor(Y / 2^15)": "xy", "X + shr(Y, 15)": "xy", "X << (15 - SH)": "xs",
             "(X << (15 - SH)) + shr(Y, SH)": "xy"}
    return words[what]


# The two-word program's term macros, by (form, comb): X and Y of TermProgram, then the combination.
_X = {"m2": "{mul}((v), K##_H)", "v2": "{mul}({PU}_VH(v), K)",
      "mv2": "{add}({mul}((v), K##_H), {mul}({PU}_VH(v), K##_L))"}
_Y = {"m2": "{mul}((v), K##_L)", "v2": "{mul}({PU}_VL(v), K)", "mv2": "{mul}({PU}_VL(v), K##_L)"}
_COMB = {"hi": "{shr}({add}({x}, {shr_floor}({y}, {w}u)), K##_SH - {w}u)",
         "mid": "{add}({x}, {shr}({y}, K##_SH))",  # SH = WORD: the shift named, so that it is the constant's
         "lo": "{add}({shl}({x}, {w}u - K##_SH), {shr}({y}, K##_SH))"}
_FORM_DOC = {"m2": "M in two words", "v2": "v in two words", "mv2": "M and v in two words"}
_COMB_DOC = {"hi": f"SH > {WORD}", "mid": f"SH = {WORD}", "lo": f"SH < {WORD}"}


def _term_macro(PU: str, ops, form: str, comb: str) -> dict:
    names = {"mul": ops.mul, "add": ops.add, "shr": ops.shr, "shl": ops.shl, "shr_floor": ops.shr_floor, "PU": PU}
    x, y = _X[form].format(**names), _Y[form].format(**names)
    return {"name": f"{PU}_T_{form.upper()}_{comb.upper()}", "body": _COMB[comb].format(x=x, y=y, w=WORD, **names),
            "doc": f"{_FORM_DOC[form]}, {_COMB_DOC[comb]}"}


def term_text(plan, PU: str):
    """``T(name, v)``: the C of T_K(v) (a macro call; none for a zero mantissa is never asked)."""
    def T(name: str, v: str) -> str:
        pr: TermProgram | None = plan.programs.get(name)
        if pr is None or pr.form == "one":
            return f"{PU}_T({v}, {PU}_{name})"
        return f"{PU}_T_{pr.form.upper()}_{pr.comb.upper()}({v}, {PU}_{name})"
    return T


def render_fixed(design: Design, plan, prefix: str, output: dict, prof: TargetProfile | None,
                 state_bounds: dict[str, tuple[int, int]], warnings: list[str]) -> dict[str, str]:
    """``{P.h, P.c, runtime headers, P_report.md, P_report.json}``; ``warnings``: the kind's, for the
    report's top block."""
    fmt = plan.fmt
    ops = zoh_ops(plan)
    PU = prefix.upper()
    text = banner(design, output, DESCRIPTION, design_summary(design),
                  derived_summary(design) + plan_summary_lines(plan) + target_lines(prof, fmt.name))
    x, u = f"{prefix}_x_t", f"{prefix}_u_t"
    a = f"int{plan.acc_bits}_t"
    docs = {"x2": (x, "x_k-2, input LSB"), "x3": (x, "x_k-3, input LSB"), "xd_prev": (x, "xd_k-1, input LSB"),
            "u_prev": (u, "u_k-1, the last output word"), "u_prev2": (u, "u_k-2, output word"),
            "dc_prev": (a, f"the last fed-forward step, 1/2^{plan.fx} input LSB"),
            "psi": (a, f"x/G0 - f_hat, Q.{plan.f_u} of u_fullscale"),
            "iota": (a, f"lambda_i eps, 1/2^{plan.fx} input LSB"),
            "u_acc": (a, f"u_k-1, Q.{plan.f_u} of u_fullscale"),
            "s": (a, f"the last sliding variable, 1/2^{plan.fx} input LSB (for telemetry: |s| <= phi is the "
                             "boundary layer)")}
    fields = [StateField(docs[name][0], name, docs[name][1]) for name in state_bounds]
    header = controller_header(design, fmt, prefix, fields, text, FUNCTIONS_ZOH, state_bounds=state_bounds)
    coefs = []
    for q in plan.coefficients():
        pr = plan.programs.get(q.name)
        two = pr is not None and pr.form in ("m2", "mv2")
        row = fixed_coefficient(prefix, q, "int16_t" if plan.two_word else f"int{MANT_BITS[plan.acc_bits]}_t")
        row["words"] = (c_int_literal(pr.hi, "int16_t"), c_int_literal(pr.lo, "int16_t")) if two else None
        coefs.append(row)
    used = sorted({(p.form, p.comb) for p in plan.programs.values() if p.form != "one"})
    c64 = a
    ut = c_int_type(fmt.word)
    lo, hi = limit_words(plan)
    shape8 = eight_bit_shape(plan)
    if shape8 and not plan.u_min_acc <= plan.u_max_acc:  # its clamp's precondition in offset binary
        raise AssertionError("zoh 8-bit shape: the output limits out of order")
    body = environment().get_template("zoh_fixed.c.j2").render(
        banner=text, P=prefix, PU=PU, abi_check=abi_check(prefix, text), fmt=fmt.name, regime=plan.regime,
        coefficients=coefs, ops=ops, f_u=plan.f_u, fx=plan.fx, out_shift=plan.out_shift,
        kappa=c_int_literal(plan.kappa, c64), phi=c_int_literal(plan.phi, c64), phi_shift=plan.phi_shift,
        sat_clamps=plan.sat_clamps, dc_max=c_int_literal(plan.dc_bound, c64),
        sat_a=(f"{ops.clamp}({ops.shr}(s, {PU}_PHI_SH), -{PU}_PHI, {PU}_PHI)" if plan.sat_clamps
               else f"{ops.shr}(s, {PU}_PHI_SH)"),
        u_min_acc=c_int_literal(plan.u_min_acc, c64), u_max_acc=c_int_literal(plan.u_max_acc, c64),
        p_max=c_int_literal(plan.p_max, c64), i_max=c_int_literal(plan.i_max, c64),
        u_min_word=c_int_literal(lo, ut), u_max_word=c_int_literal(hi, ut),
        clamp_lo=lo > fmt.min_int, clamp_hi=hi < fmt.max_int,
        asserts=fixed_asserts(plan, prefix) + (shape8_asserts(plan, prefix) if shape8 else []), shape8=shape8,
        xfs=f"{design.scaling.x_fullscale:g}", x_lsb=f"{plan.x_lsb:.6g}",
        ufs=f"{design.scaling.u_fullscale:g}", rounding=rounding_doc(plan.rounding), acc_t=a, acc_bits=plan.acc_bits,
        two_word=plan.two_word, word=WORD, T=term_text(plan, PU), term_macros=[_term_macro(PU, ops, f, c) for f, c in used],
        tags=tail_tags(fields, prefix, fmt))
    files = file_set(prefix, fmt, header, body)
    r = report_dict(plan, prefix, warnings)
    r["inputs_digest"] = carried_digest(text)  # the report is of this generation too
    files[f"{prefix}_report.json"] = report_json(r)
    files[f"{prefix}_report.md"] = report_markdown(r, plan)
    return files
