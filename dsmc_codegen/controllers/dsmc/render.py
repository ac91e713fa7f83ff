"""The DSMC rendered as C: float (``templates/float.c.j2``) and fixed point
(``templates/fixed.c.j2``), with the report beside the fixed-point files.

All arithmetic on constants was done in the plan (``plan.py``); this module only formats
the plan's integers as C constants and picks the same primitives as the integer
reference (through :func:`~dsmc_codegen.controllers.dsmc.integer.step_ops`), so the C and
the reference cannot drift apart.
"""

from __future__ import annotations

from ...contract import carried_digest
from ...design.discretise import discretise, eps_max, law_coefficients, qsd_width
from ...design.model import Design
from ...design.profiles import TargetProfile, advice
from ...errors import RepresentationError
from ...fixed import primitives as fp
from ...fixed.floats import bound_at_least, limits
from ...fixed.formats import FloatFormat
from ...render.c_text import (Description, StateField, abi_check, banner, c_float_literal, c_int_literal,
                              controller_header, environment, file_set, tail_tags, fixed_coefficient, float_coefficients,
                              rounding_doc)
from .integer import step_ops
from .plan import FixedPlan, wide_mantissas
from .report import report_dict, report_json, report_markdown, report_summary_lines

DESCRIPTION = Description("DSMC step", (
    "discrete-time sliding mode controller of Q. Xu, IET Control Theory Appl. 2013,",
    "7(18):2153-2163, eqs. (12)-(14), (20), (29); call convention: section 3 of dsmc-codegen --doc law."))


# The float step's rule for NaN and +-inf (templates/float.c.j2), for the header comment.
NONFINITE_LINE = "non-finite x_meas or x_ref (NaN, +-inf): the state is left as it was, the last output returned"


def design_summary(design: Design) -> list[str]:
    """The inputs, one line each, for the header comment and the CLI summary."""
    p, g, lim, sc = design.plant, design.gains, design.limits, design.scaling
    lines = [
        f"plant:    b = {p.b!r} 1/s, k = {p.k!r} 1/s^2, d = {p.d!r} um/(V s^2)",
        f"sampling: T = {design.T!r} s",
        f"gains:    lambda_p = {g.lambda_p!r}, lambda_i = {g.lambda_i!r}, lambda_s = {g.lambda_s!r}, "
        f"phi = {g.phi!r} um",
        f"limits:   u_min = {lim.u_min!r} V, u_max = {lim.u_max!r} V",
        f"scaling:  x_fullscale = {sc.x_fullscale!r} um, u_fullscale = {sc.u_fullscale!r} V",
    ]
    if design.delta_p is not None:
        lines.append(f"delta_p:  {design.delta_p!r}")
    return lines


def derived_summary(design: Design) -> list[str]:
    dm = discretise(design)
    c = law_coefficients(design, dm)
    lines = [
        f"discrete (backward Euler, eq. 6): mbar = {dm.mbar:.7g}, bbar = {dm.bbar:.7g}, "
        f"kbar = {dm.kbar:.7g}, dbar = {dm.dbar:.7g}",
        f"law: lambda_a = lambda_p + lambda_i = {design.gains.lambda_a:.6g}, c_i = kbar lambda_i/(lambda_a dbar) = "
        f"{c.c_i:.6g} V/um,",
        f"     c_e = kbar lambda_p/(lambda_a dbar) = {c.c_e:.6g} V/um, c_d = kbar/dbar = {c.c_d:.6g} V/um,",
        f"     c_b = bbar/dbar = {c.c_b:.6g} V/um, c_m = mbar/dbar = {c.c_m:.6g} V/um, "
        f"c_s = lambda_s/dbar = {c.c_s:.6g} V",
        f"QSD width (eq. 26, perturbation-free part): {qsd_width(design, dm, 0.0):.6g} um",
    ]
    if design.delta_p:
        lines.append(f"QSD width with delta_p = {design.delta_p:g}: {qsd_width(design, dm):.6g} um")
    return lines


def target_lines(prof: TargetProfile | None, fmt_name: str) -> list[str]:
    return [f"target {prof.name}: {a}" for a in advice(prof, fmt_name, None)] if prof else []


def render_float(design: Design, fmt: FloatFormat, prefix: str, output: dict,
                 prof: TargetProfile | None) -> dict[str, str]:
    """``prof``: the target's profile; the header then says what this format costs there."""
    c = law_coefficients(design)
    g = design.gains
    eps_lit = bound_at_least(eps_max(design), fmt.bits)
    anti_windup = [f"anti-windup: eps held within +-eps_max = (phi + lambda_p 2 x_fullscale) / lambda_i = "
                   f"{eps_max(design):.7g} um (the fixed-point bound), as {fmt.ctype} {float(eps_lit)!r}",
                   NONFINITE_LINE]
    text = banner(design, output, DESCRIPTION, design_summary(design),
                  derived_summary(design) + anti_windup + target_lines(prof, fmt.name))
    fields = [StateField(f"{prefix}_x_t", "x2", "x_k-2, um"),
              StateField(f"{prefix}_x_t", "x3", "x_k-3, um"),
              StateField(f"{prefix}_x_t", "xd_prev", "xd_k-1, um"),
              StateField(f"{prefix}_u_t", "u_prev", "u_k-1 as clamped, V"),
              StateField(fmt.ctype, "eps", "eps: sum of position errors, um")]
    header = controller_header(design, fmt, prefix, fields, text)
    lo, hi = (float(v) for v in limits(design.limits.u_min, design.limits.u_max, fmt.bits))  # rounded inward
    coefficients = [
        ("LAMBDA_P", g.lambda_p, "lambda_p"),
        ("LAMBDA_I", g.lambda_i, "lambda_i"),
        ("PHI", g.phi, "phi, um"),
        ("INV_PHI", c.inv_phi, "1/phi, 1/um"),
        ("C_E", c.c_e, "kbar lambda_p / (lambda_a dbar), V/um"),
        ("C_D", c.c_d, "kbar / dbar, V/um"),
        ("C_B", c.c_b, "bbar / dbar, V/um"),
        ("C_M", c.c_m, "mbar / dbar, V/um"),
        ("C_S", c.c_s, "lambda_s / dbar, V"),
        ("U_MIN_Q", lo, "u_min, V"),
        ("U_MAX_Q", hi, "u_max, V"),
        # the fixed plan's bound (design.discretise.eps_max), rounded up to a binary32
        ("EPS_MAX", float(eps_lit),
         "anti-windup bound of eps, (phi + 2 lambda_p x_fullscale) / lambda_i, um"),
    ]
    body = environment().get_template("float.c.j2").render(
        banner=text, P=prefix, PU=prefix.upper(), abi_check=abi_check(prefix, text), fmt=fmt.name, ctype=fmt.ctype,
        zero=c_float_literal(0.0, fmt), one=c_float_literal(1.0, fmt),
        coefficients=float_coefficients(prefix, fmt, coefficients), tags=tail_tags(fields, prefix, fmt))
    return file_set(prefix, fmt, header, body)


_SIGNALS = {  # name: (a, b, doc) of name = a - b
    "e": ("x_meas", "st->xd_prev", "e_k-1 = x_k-1 - xd_k-1"),
    "d_ref": ("x_ref", "x_meas", "xd_k - x_k-1"),
    "d_refp": ("x_ref", "st->xd_prev", "xd_k - xd_k-1"),
    "d_x2": ("st->x2", "x_meas", "x_k-2 - x_k-1"),
    "d_x3": ("st->x3", "st->x2", "x_k-3 - x_k-2"),
}
_C_SIGNAL = {"eps": "st->eps", "sw": "sw"}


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


def _wide_asserts(plan: FixedPlan, prefix: str) -> list[dict]:
    """Grouping wide: the sliding path's bounds as sig's, then the two-word sum's: the low
    words' sum (opened with u_frac), the high words' sum with
    the carry, the zero sums of the high and of the low words, and u_prev plus the
    increment, each from the mantissas so that the compiler re-derives it."""
    out = [a for a in _signals_asserts(plan, prefix) if a["name"] in ("k_sp_fits", "eps_i_fits", "s_fits")]
    PU, S, xb = prefix.upper(), plan.lo_shift, 1 << (plan.fmt.word - 1)
    hs = " + ".join(f"{abs(q.mantissa)}L" for q, _ in plan.u_terms)
    ls = " + ".join(f"{abs(q.mantissa)}L" for q, _ in plan.lo_terms)
    lo = f"({ls}) * {xb}L + 2L * {(1 << plan.wide_shift) - 1}L"  # lo opens with u_frac and sw's fraction
    out.append({"cond": f"{lo} <= INT32_MAX", "name": "lo_fits"})
    hi = f"({hs}) * {xb}L + (({lo}) >> {S}) + 1"
    out.append({"cond": f"{hi} <= INT32_MAX", "name": "hi_fits"})
    for which, terms in (("hi", plan.u_terms), ("lo", plan.lo_terms)):  # then so does every M = H 2^S + L
        zero = " + ".join(f"(long){PU}_{q.name}" for q, _ in terms)
        out.append({"cond": f"{zero} == 0", "name": f"{which}_words_sum_to_zero"})
    out.append({"cond": f"{max(abs(plan.u_min_acc), abs(plan.u_max_acc))}L + (({hi}) >> {plan.lin_shift}) + 1 + "
                        f"({PU}_SW_CLAMP >> {PU}_SW_SHIFT) + 1 <= INT32_MAX", "name": "sum_fits"})
    return out


def _wide_coefficients(plan: FixedPlan, prefix: str) -> list[dict]:
    """The two words of each per-signal mantissa, the pair documented on the high word."""
    rows = []
    scale = 2.0 ** plan.wide_shift
    for m, (h, _), (lo, _) in zip(wide_mantissas(plan), plan.u_terms, plan.lo_terms):
        err = abs(m / scale - h.real) / abs(h.real) if h.real else 0.0
        rows.append({"macro": f"{prefix.upper()}_{h.name}", "literal": c_int_literal(h.mantissa, plan.mant_ctype),
                     "doc": f"{h.doc} = {h.unit_real:.6g} V/um; M = H 2^{plan.lo_shift} + L = {m}, K = "
                            f"{m / scale:.10g}, rel err {err:.1e}, {abs(m).bit_length()} bits"})
        rows.append({"macro": f"{prefix.upper()}_{lo.name}", "literal": c_int_literal(lo.mantissa, plan.mant_ctype),
                     "doc": lo.doc})
    return rows


def fixed_asserts(plan: FixedPlan, prefix: str = "dsmc") -> list[dict]:
    if plan.wide:
        return _wide_asserts(plan, prefix)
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


def eight_bit_shape(plan: FixedPlan) -> bool:
    """Whether the step gets its 8-bit shape (DSMC_8BIT_SHAPE) beside the 32-bit one: the
    per-signal grouping in 16-bit words with a 32-bit accumulator, rounding to nearest,
    and a proved (not saturating) sum -- the default q15 files. The shape's primitives
    (dsmc_ob_*) take int16 words and offset-binary uint32 sums; the static asserts of
    the per-signal grouping bound every word it stores or compares."""
    return (plan.grouping in ("sig", "wide") and plan.fmt.word == 16 and plan.acc_bits == 32
            and plan.rounding == "nearest" and not plan.saturating
            and (plan.wide or _shape8_lin_bound(plan) <= (1 << 31) - 1))


def _shape8_lin_bound(plan: FixedPlan) -> int:
    """The largest |true value| the 8-bit shape's linear sum takes, with the switching term
    and the rounding constant folded in (DSMC_LIN_BASE): sum K_i x_i (the mantissas sum to
    zero, so it is sum K_i (x_i - x_k-1)) plus 2^LIN_SHIFT c_s plus half of 2^LIN_SHIFT."""
    xbound = 1 << (plan.fmt.word - 1)
    return (sum(abs(q.mantissa) for q, _ in plan.u_terms) * xbound + (plan.sw_clamp << plan.lin_shift)
            + ((1 << plan.lin_shift) >> 1))


def _shape8_asserts(plan: FixedPlan, prefix: str) -> list[dict]:
    """sig's 8-bit shape: its folded linear sum fits its offset-binary word and its switching
    term's clamp bounds do not wrap, re-derived by the compiler from the mantissas and the
    macros (wide clamps before the shift, on int32 bounds: nothing to assert)."""
    PU = prefix.upper()
    if plan.wide:  # clamped before its shift, on int32 bounds: nothing can wrap; hi with sw's whole part
        if not _wide_fold_fits(plan):
            return []
        hs = " + ".join(f"{abs(q.mantissa)}L" for q, _ in plan.u_terms)
        ls = " + ".join(f"{abs(q.mantissa)}L" for q, _ in plan.lo_terms)
        lo = f"({ls}) * {1 << (plan.fmt.word - 1)}L + 2L * {(1 << plan.wide_shift) - 1}L"
        return [{"cond": f"({hs}) * {1 << (plan.fmt.word - 1)}L + (({lo}) >> {plan.lo_shift}) + 1 + "
                         f"((({PU}_SW_CLAMP >> {PU}_SW_SHIFT) + 1) << {PU}_LIN_SHIFT) <= INT32_MAX",
                 "name": "hi_sw_fits"}]
    reach = [{"cond": f"(unsigned long){PU}_{_shape8_sw_name(plan)} <= (1UL << (31u - {PU}_SW_SHIFT))",
              "name": "sw_bounds_ordered"}]
    mags = " + ".join(f"{abs(q.mantissa)}L" for q, _ in plan.u_terms)
    return [{"cond": f"({mags}) * {1 << (plan.fmt.word - 1)}L + ((long){PU}_SW_CLAMP << {PU}_LIN_SHIFT) + "
                     f"((1L << {PU}_LIN_SHIFT) >> 1) <= INT32_MAX", "name": "lin_sw_fits"}, *reach]


def shape8_sw_bound(plan: FixedPlan) -> int:
    """The 8-bit shape's clamp bound of the switching term: SW_CLAMP, or 2^(31 - SW_SHIFT)
    where that is smaller. An int32 sum shifted right by SW_SHIFT (rounded) lies within
    +-2^(31 - SW_SHIFT), so a larger SW_CLAMP never binds, in either shape, and the two
    clamps agree; the offset-binary bounds, 2^(31 - SW_SHIFT) -+ the bound, then lie in
    [0, 2^(32 - SW_SHIFT)], so they cannot wrap past each other (dsmc_clamp_u32 requires
    lo <= hi). With lambda_i = 0 and a weak sliding gain nothing else bounds SW_SHIFT."""
    if plan.sw_shift > 31:  # a 64-bit accumulator: no 8-bit shape
        return plan.sw_clamp
    return min(plan.sw_clamp, 1 << (31 - plan.sw_shift))


def _shape8_sw_name(plan: FixedPlan) -> str:
    return "SW_CLAMP" if shape8_sw_bound(plan) == plan.sw_clamp else "SW_REACH"


def _wide_sw_fraction(plan: FixedPlan, PU: str, v: str, shape8: bool) -> str:
    """wide: the C of the bits floor(v / 2^SW_SHIFT) drops, on lo's scale 2^-(LIN_SHIFT +
    LO_SHIFT), a uint16_t (``FixedReference._sw_fraction``). In the 8-bit shape v is offset
    binary: its low bits are the signed value's, and a floor shift by d adds 2^(31 - d), whose
    bit lies above them (d + LIN_SHIFT + LO_SHIFT <= 31)."""
    d = plan.sw_shift - plan.wide_shift
    n_w = f"{PU}_LIN_SHIFT + {PU}_LO_SHIFT"
    if d >= 0 and shape8 and d + plan.wide_shift <= 16:  # bits d .. d + n_w - 1 of the low half: a 16-bit shift
        return f"(uint16_t)(dsmc_lowbits_u16({v}, {PU}_SW_SHIFT) >> ({PU}_SW_SHIFT - ({n_w})))"
    if d >= 0 and shape8 and d % 8 == 0:  # a shift by whole bytes, which avr-gcc makes moves
        return f"dsmc_lowbits_u16({v} >> ({PU}_SW_SHIFT - ({n_w})), {n_w})"
    if d >= 0:
        shifted = (f"dsmc_ob_add_shr_u32(UINT32_C(0), {v}, {PU}_SW_SHIFT - ({n_w}))" if shape8 else
                   f"(uint32_t)dsmc_shr_floor_i32({v}, {PU}_SW_SHIFT - ({n_w}))")
        return f"dsmc_lowbits_u16({shifted}, {n_w})"
    if plan.sw_shift == 0:
        return "0u"
    word = v if shape8 else f"(uint32_t){v}"
    return f"(uint16_t)(dsmc_lowbits_u16({word}, {PU}_SW_SHIFT) << ({n_w} - {PU}_SW_SHIFT))"


def _check_shape8_bounds(plan: FixedPlan) -> None:
    """Every clamp of the 8-bit shape gets lo <= hi (its precondition) in offset binary: the
    bounds computed by the twins, so that no file whose 8-bit shape would break it is
    written, with or without a proof."""
    c, n = shape8_sw_bound(plan), plan.sw_shift
    sw = ((fp.dsmc_ob_from_i32(-plan.sw_clamp_fine), fp.dsmc_ob_from_i32(plan.sw_clamp_fine)) if plan.wide else
          (fp.dsmc_obn_from_i32(-c, n), fp.dsmc_obn_from_i32(c, n)))
    pairs = [(*sw, "SW"),
             (fp.dsmc_ob_from_i32(plan.u_min_acc), fp.dsmc_ob_from_i32(plan.u_max_acc), "U")]
    if any(sig == "eps_i" for _, sig in plan.sw_terms):
        pairs.append((fp.dsmc_ob_from_i32(-plan.eps_i_bound), fp.dsmc_ob_from_i32(plan.eps_i_bound), "EPS_I"))
    for lo, hi, what in pairs:
        if lo > hi:
            raise RepresentationError(f"8-bit shape: the {what} clamp's offset-binary bounds are out of order; got "
                                      f"lo {lo:#x} > hi {hi:#x}; expected lo <= hi. hint: --grouping di (no 8-bit "
                                      "shape), and report this design")


def _wide_hi_sw_bound(plan: FixedPlan) -> int:
    """wide, avr-gcc's form of the 8-bit shape: |hi| with the switching term's whole part,
    floor(C / 2^SW_SHIFT) within -(SW_CLAMP >> SW_SHIFT) - 1 .. SW_CLAMP >> SW_SHIFT, folded into
    it at its scale (2^LIN_SHIFT of u_prev's LSB; a whole multiple of what hi's shift drops)."""
    return plan.hi_bound + (((plan.sw_clamp_fine >> plan.sw_shift) + 1) << plan.lin_shift)


def _wide_fold_fits(plan: FixedPlan) -> bool:
    """wide: the switching term's whole part opens hi where the sum with it still fits int32.
    With the low and high words summed side by side (_WIDE_PAIRS_ORDER), on the ATmega328P
    (300 proof vectors, the paper's plant), with the fold / without it: 10 ms 716.5 / 706
    cycles, 1 ms 744 / 837, 200 us 736 / 830, 100 us 694.5 / 680, 50 us 722 / 715, 20 us
    766 / 755 (avr-gcc's allocation of the same text moves with the constants; the fold holds
    at every T). First made for the words summed one after the other: 50 us 850 -> 846, 20 us
    900 -> 891, 100 us 829 -> 822, 10 ms 861 -> 851, 1 ms 882 -> 887, 200 us 878 -> 883."""
    return plan.sw_shift <= 31 and _wide_hi_sw_bound(plan) <= (1 << 31) - 1


def _wide_fold_base(plan: FixedPlan) -> str:
    """The constant that turns sw shifted by SW_SHIFT (floor(C / 2^SW_SHIFT) + 2^(31 - SW_SHIFT))
    and then by LIN_SHIFT into hi's offset binary: 2^31 - 2^(31 - SW_SHIFT + LIN_SHIFT), mod 2^32."""
    return f"UINT32_C(0x{((1 << 31) - ((1 << (31 - plan.sw_shift)) << plan.lin_shift)) % (1 << 32):08X})"


def _k_si_u8(plan: FixedPlan) -> bool:
    """The 8-bit shape's first product, K_SI e, as two 8 x 8 products (dsmc_ob_mac_u8_i16)
    where |K_SI| has at most 8 bits: 5 cycles fewer on the ATmega328P at the paper's point
    than the library's 16 x 16 multiply (the later products are where avr-gcc has no
    registers to spare for it: x3's 8-bit mantissa so cost 40 more)."""
    return any(sig == "eps_i" and abs(q.mantissa) <= 255 for q, sig in plan.sw_terms)


def _lin_base(plan: FixedPlan) -> str:
    """DSMC_LIN_BASE of sig's 8-bit shape: the offset of the linear sum less the offset that
    sw (offset binary at the sliding path's scale) brings when shifted onto the sum's, plus
    the rounding constant of the sum's shift."""
    half = (1 << plan.lin_shift) >> 1
    base = ((1 << 31) - (1 << (31 - plan.sw_shift + plan.lin_shift)) + half) % (1 << 32)
    return f"UINT32_C(0x{base:08X})"


# avr-gcc's register allocation decides the 8-bit step's cost more than its instructions
# do: of the 24 orders of the linear terms, these signals first gave 440 cycles on the
# ATmega328P (the plan's order 442, x3 first 552; bench/pil_table.py), xd_prev's term,
# which reuses e's difference, after x2's. In avr-gcc's form (xd_prev read once, x_ref
# stored in its place first: 431) the orders with x_ref first or e's term first stay best
# (431; x2 first 439, x3 first 525-555).
_SHAPE8_ORDER = ("x_ref", "x2", "xd_prev", "x3")
# The same for wide's high words: x2's first gave 831 and 880 cycles at 50 and 20 us (842 and
# 891 in the plan's order), 2 more at 10 ms .. 100 us (bench/design_space.py --cycles).
_WIDE_SHAPE8_ORDER = ("x2", "x_ref", "xd_prev", "x3")
# avr-gcc's form of wide's 8-bit shape takes each signal's difference once, for its low and
# then its high word, the two sums side by side: with the words summed one after the other,
# avr-gcc kept every difference for the second sum and spilled them, and the state pointer,
# to a stack frame. ATmega328P, 300 proof vectors, paper's plant, fold (sw's whole part opens
# hi) / no fold: 10 ms 842.5 -> 716.5 / 854 -> 706, 1 ms 879 -> 744 / 872 -> 837, 200 us
# 873 -> 736 / 868 -> 830, 100 us 814 -> 694.5 / 823.5 -> 680, 50 us 847.5 -> 722 / 852 -> 715,
# 20 us 890.5 -> 766 / 894.5 -> 755. Of the orders tried, those with x2's or x3's pair last
# held at every T (x2's first, or the high word first, lost most of the gain at some T).
_WIDE_PAIRS_ORDER = ("x_ref", "st->xd_prev", "st->x3", "st->x2")


def render_fixed(design: Design, plan: FixedPlan, prefix: str, output: dict,
                 prof: TargetProfile | None,
                 state_bounds: dict[str, tuple[int, int]] | None = None) -> dict[str, str]:
    """``prof``: the target's profile; the report then says what the format costs there,
    and a core without a barrel shifter gets the word-shift runtime path."""
    fmt = plan.fmt
    ops = step_ops(plan)
    PU = prefix.upper()
    r = report_dict(plan, prefix, target=prof)  # re-plans the alternatives: compute it once
    text = banner(design, output, DESCRIPTION, design_summary(design),
                  derived_summary(design) + report_summary_lines(plan, short=True, r=r))
    fields = [StateField(f"{prefix}_x_t", "x2", "x_k-2, input LSB"),
              StateField(f"{prefix}_x_t", "x3", "x_k-3, input LSB"),
              StateField(f"{prefix}_x_t", "xd_prev", "xd_k-1, input LSB"),
              StateField(plan.acc_ctype, "u_prev", f"u_k-1 as clamped, Q.{plan.f_u} of u_fullscale"),
              (StateField(plan.acc_ctype, "eps_i", f"K_SI eps (the integral part of the switching "
                          f"term), |eps_i| <= {plan.eps_i_bound}")
               if plan.layout == "signals" else
               StateField(plan.diff_ctype, "eps", f"eps, input LSB, |eps| <= {plan.eps_bound}")),
              *([StateField("uint16_t", "u_frac",
                            f"u_prev's fraction below its LSB, in 2^-{plan.wide_shift} of it (0 at a limit)")]
                if plan.wide else [])]
    header = controller_header(design, fmt, prefix, fields, text, state_bounds=state_bounds)

    coefs = [fixed_coefficient(prefix, q, plan.mant_ctype) for q, _ in plan.sw_terms + plan.u_terms]
    if plan.wide:
        coefs = coefs[:len(plan.sw_terms)] + _wide_coefficients(plan, prefix)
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
    sig_terms, lo_terms = [], []
    if plan.layout == "signals":
        sig_terms = [{"signal": {"x_ref": "x_ref", "xd_prev": "st->xd_prev", "x_meas": "x_meas", "x2": "st->x2",
                                 "x3": "st->x3"}[sig], "macro": f"{PU}_{q.name}", "doc": q.doc}
                     for q, sig in plan.u_terms]
        if plan.wide:
            sig_terms += [{"signal": t["signal"], "macro": f"{PU}_{q.name}", "doc": q.doc}
                          for t, (q, _) in zip(sig_terms, plan.lo_terms)]
        w = max(len(t["signal"]) + len(t["macro"]) for t in sig_terms)
        for t in sig_terms:
            t["pad"] = w + 1 - len(t["signal"]) - len(t["macro"])
        if plan.wide:  # the low words, padded with the high ones
            lo_terms, sig_terms = sig_terms[len(plan.u_terms):], sig_terms[:len(plan.u_terms)]
    shape8, shape8_terms, shape8_lo, lin_base = eight_bit_shape(plan), [], [], ""
    shape8_groups, shape8_terms_gcc = [], []
    if shape8:
        _check_shape8_bounds(plan)

    def shape8_rows(rows, terms, order=()):  # sum K_i x_i = sum K_i (x_i - x_k-1) where the K_i sum to zero
        pairs = [(t, sig) for t, (_, sig) in zip(rows, terms) if sig != "x_meas"]
        pairs.sort(key=lambda p: order.index(p[1]) if p[1] in order else len(order))
        out = [{"signal": t["signal"], "macro": t["macro"], "doc": f"{t['doc'].split(':')[0]}: "
                f"{t['signal'].replace('st->', '')} - x_meas"} for t, _ in pairs]
        w = max(len(t["signal"]) + len(t["macro"]) for t in out)
        for t in out:
            t["pad"] = w + 1 - len(t["signal"]) - len(t["macro"])
        return out

    if shape8 and plan.wide:  # the mantissas sum to zero, x_k-1's term drops out (each word's do)
        shape8_terms = shape8_rows(sig_terms, plan.u_terms, _WIDE_SHAPE8_ORDER)
        shape8_lo = shape8_rows(lo_terms, plan.lo_terms)
        lo_of, hi_of = {t["signal"]: t for t in shape8_lo}, {t["signal"]: t for t in shape8_terms}
        order = [s for s in _WIDE_PAIRS_ORDER if s in hi_of or s in lo_of]
        order += [s for s in {**lo_of, **hi_of} if s not in order]
        # a signal with both words is one dsmc_impl_ob_mac2_i16 in avr-gcc's form: one difference, one sign test
        shape8_groups = [[(w, rows[s]) for w, rows in (("lo", lo_of), ("hi", hi_of)) if s in rows] for s in order]
        pw = max((len(g[0][1]["signal"]) + len(g[0][1]["macro"]) + len(g[-1][1]["macro"]) for g in shape8_groups), default=0)
        for g in shape8_groups:
            if len(g) == 2:
                g[0][1]["pad2"] = pw + 1 - len(g[0][1]["signal"]) - len(g[0][1]["macro"]) - len(g[1][1]["macro"])
    elif shape8:  # sum K_i x_i = sum K_i (x_i - x_k-1): the mantissas sum to zero, x_k-1's term drops out
        for q, sig in sorted(((q, sig) for q, sig in plan.u_terms if sig != "x_meas"),
                             key=lambda t: _SHAPE8_ORDER.index(t[1]) if t[1] in _SHAPE8_ORDER else len(_SHAPE8_ORDER)):
            what = q.doc.split(":")[0]
            a = {"x_ref": "x_ref", "xd_prev": "st->xd_prev", "x2": "st->x2", "x3": "st->x3"}[sig]
            own = {"a": a, "b": "x_meas", "k": f"{PU}_{q.name}", "doc": f"{what}: {sig} - x_meas"}
            # avr-gcc's form takes xd_prev's term on its own difference too, K (xd_k-1 - x_k-1): e is
            # not kept across the multiplies for it (a register pair fewer to save; 426 -> 420 cycles)
            shape8_terms_gcc.append(own)
            if sig == "xd_prev" and q.mantissa != -(1 << 15):  # K (xd_k-1 - x_k-1) = -K e
                shape8_terms.append({"a": "x_meas", "b": "st->xd_prev", "k": c_int_literal(-q.mantissa, "int16_t"),
                                     "doc": f"{what}: -{PU}_{q.name} (x_meas - xd_prev), e's difference"})
            else:
                shape8_terms.append(dict(own))
        for rows in (shape8_terms, shape8_terms_gcc):
            w = max(len(t["a"]) + len(t["b"]) + len(t["k"]) for t in rows)
            for t in rows:
                t["pad"] = w + 1 - len(t["a"]) - len(t["b"]) - len(t["k"])
        lin_base = _lin_base(plan)
    law = {"di": "u = u_prev + c_d (xd - xd_prev) - c_i e - c_b (x2 - x1) - c_m (x3 - x2) - c_s sat(s)",
           "ed": "u = u_prev + c_e e + c_d (xd - x1) - c_b (x2 - x1) - c_m (x3 - x2) - c_s sat(s)",
           "sig": "u = u_prev + c_d xd + (c_i - c_d) xd_prev + (c_b - c_i) x1 + (c_m - c_b) x2 - c_m x3\n"
                  " *       + clamp(-(c_s / phi) (lambda_p e + lambda_i eps), -c_s, c_s)"}
    law["wide"] = law["sig"]
    law = law[plan.grouping]
    body = environment().get_template("fixed_wide.c.j2" if plan.wide else "fixed.c.j2").render(
        banner=text, P=prefix, PU=PU, abi_check=abi_check(prefix, text), fmt=fmt.name, acc_bits=plan.acc_bits,
        coefficients=coefs, eps_max=c_int_literal(plan.eps_bound, plan.diff_ctype),
        eps_doc=f"{plan.eps_bound * plan.x_lsb:.6g} um", sw_one=c_int_literal(1 << plan.swf, ct), swf=plan.swf,
        u_min_acc=c_int_literal(plan.u_min_acc, ct), u_max_acc=c_int_literal(plan.u_max_acc, ct), f_u=plan.f_u,
        out_shift=plan.out_shift, asserts=fixed_asserts(plan, prefix) + (_shape8_asserts(plan, prefix) if shape8 else []),
        ops=ops, layout=plan.layout,
        lin_shift=plan.lin_shift, sw_shift=plan.sw_shift,
        sw_clamp=c_int_literal(plan.sw_clamp_fine if plan.wide else plan.sw_clamp, ct),
        sw_reach=(c_int_literal(shape8_sw_bound(plan), ct) if shape8 and not plan.wide
                  and _shape8_sw_name(plan) == "SW_REACH" else ""),
        sw_frac32=_wide_sw_fraction(plan, PU, "sws", shape8=False) if plan.wide else "",
        sw_frac8=_wide_sw_fraction(plan, PU, "sw", shape8=True) if plan.wide and shape8 else "",
        sw_bound8=_shape8_sw_name(plan),
        eps_i_max=c_int_literal(plan.eps_i_bound, ct), sig_terms=sig_terms,
        shift_by_words=(prof is not None and not prof.barrel_shifter), target=prof.name if prof else "",
        has_eps_i=any(sig == "eps_i" for _, sig in plan.sw_terms), xfs=f"{design.scaling.x_fullscale:g}",
        x_lsb=f"{plan.x_lsb:.6g}", ufs=f"{design.scaling.u_fullscale:g}", acc_lsb=f"{plan.acc_lsb:.3g}",
        guard=plan.out_shift,
        sum_doc=("the increment sum saturates (its range could not be proved);" if plan.saturating else ""),
        rounding=rounding_doc(plan.rounding), law_doc=law, signals=signals, diff_ctype=plan.diff_ctype, acc_ctype=ct,
        sw_terms=term_list(plan.sw_terms), u_terms=term_list(plan.u_terms), shape8=shape8,
        shape8_terms=shape8_terms, lo_terms=lo_terms, lo_shift=plan.lo_shift, shape8_lo=shape8_lo,
        shape8_groups=shape8_groups,
        shape8_terms_gcc=shape8_terms_gcc,
        lin_base=lin_base, k_si_u8=_k_si_u8(plan), wide_fold=plan.wide and _wide_fold_fits(plan),
        wide_fold_base=_wide_fold_base(plan) if plan.wide else "", tags=tail_tags(fields, prefix, fmt))
    files = file_set(prefix, fmt, header, body)
    r["inputs_digest"] = carried_digest(text)  # the reports are of this generation too
    files[f"{prefix}_report.md"] = report_markdown(plan, prefix, r)
    files[f"{prefix}_report.json"] = report_json(plan, prefix, r)
    return files
