"""Generated fixed-point C == the integer reference, bit for bit, every output of every step."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from dsmc_codegen.prove.build import build, check_strict
from dsmc_codegen.api import Options, emit
from dsmc_codegen.api import generate as generate_set
from dsmc_codegen.errors import DsmcError, RepresentationError, VerificationError
from dsmc_codegen.controllers.dsmc.integer import FixedReference
from dsmc_codegen.fixed.io import x_from_phys
from dsmc_codegen.fixed.formats import parse_fixed
from dsmc_codegen.design.model import GAIN_PRESETS, Design, Gains, Limits, Plant, Scaling
from dsmc_codegen.controllers.dsmc.plan import GROUPINGS, plan_fixed, predicted_step_error
from dsmc_codegen.controllers.dsmc.reference import DsmcReference
from dsmc_codegen.prove.vectors import make_vectors
from dsmc_codegen.verify import verify

from conftest import have, in_form, shape8_forms, write

FORMATS = [("q15", None, "nearest"), ("q15", 64, "nearest"), ("q15", None, "floor"), ("q31", None, "nearest"),
           ("Q0.7", None, "nearest"), ("Q1.14", None, "nearest"), ("Q3.28", None, "floor")]


@pytest.mark.parametrize("gains", ["dsmc1", "dsmc2"])
@pytest.mark.parametrize("fmt, acc, rounding", FORMATS)
def test_paper_configurations_bit_exact(generate, gains, fmt, acc, rounding):
    d = generate(Design(gains=GAIN_PRESETS[gains]), fmt, acc_bits=acc, rounding=rounding)
    res = verify(d, n=12_000)
    assert res.exact and res.n_steps > 11_000


@pytest.mark.parametrize("gains", ["dsmc1", "dsmc2"])
@pytest.mark.parametrize("grouping", [g for g in GROUPINGS if g != "sig"])
@pytest.mark.parametrize("fmt, acc, rounding", [("q15", None, "nearest"), ("q15", None, "floor"),
                                                ("q31", None, "nearest"), ("Q0.7", None, "nearest")])
def test_per_coefficient_groupings_bit_exact(generate, gains, grouping, fmt, acc, rounding):
    """The groupings with per-coefficient shifts stay available (--grouping ed|di) and proved."""
    d = generate(Design(gains=GAIN_PRESETS[gains]), fmt, acc_bits=acc, rounding=rounding, grouping=grouping)
    res = verify(d, n=6_000)
    assert res.exact and res.n_steps > 5_000


@pytest.mark.slow  # a long run
@pytest.mark.parametrize("gains", ["dsmc1", "dsmc2"])
def test_long_run_default_q15(generate, gains):
    """1e5 steps including long pushes against the limits (u and eps saturate)."""
    design = Design(gains=GAIN_PRESETS[gains])
    d = generate(design, "q15")
    ctrl = build(d)
    vs = make_vectors(design, n=100_000, seed=7)
    plan = plan_fixed(design, parse_fixed("q15"))
    xm = x_from_phys(vs.x_meas, plan.fmt, 64.0)
    xr = x_from_phys(vs.x_ref, plan.fmt, 64.0)
    ref = FixedReference(plan)
    ref.init(0, 0)
    want, hit = [], False
    for a, b in zip(xm.tolist(), xr.tolist()):  # one pass: the outputs, and whether eps reached its bound
        want.append(ref.step(a, b))
        hit |= abs(ref.eps) == plan.eps_state_bound
    got = ctrl.run(xm, xr)
    np.testing.assert_array_equal(got, want)
    assert got.max() == 32767 and got.min() == -32768  # u saturated both ways
    assert hit  # eps hit its anti-windup bound during the run


fixed_designs = st.builds(
    Design,
    plant=st.builds(Plant, b=st.floats(10, 1000), k=st.floats(1e4, 1e7), d=st.floats(1e7, 1e9)),
    T=st.floats(1e-3, 8e-3),
    gains=st.builds(Gains, lambda_p=st.floats(0.1, 50), lambda_i=st.floats(0.1, 5),
                    lambda_s=st.floats(1e3, 1e6), phi=st.floats(1, 200)),
    limits=st.floats(2, 10).map(lambda v: Limits(-v, v * 0.9)),
    scaling=st.builds(Scaling, x_fullscale=st.floats(16, 128), u_fullscale=st.floats(10, 40)),
)


@pytest.mark.slow
@settings(max_examples=10)
@given(design=fixed_designs, fmt=st.sampled_from(["q15", "q31", "Q2.13", "Q0.7"]),
       rounding=st.sampled_from(["nearest", "floor"]), seed=st.integers(0, 1000))
def test_random_designs_bit_exact(tmp_path_factory, design, fmt, rounding, seed):
    try:
        files = emit(design, Options(parse_fixed(fmt), rounding=rounding))
    except RepresentationError:
        return  # refused with a message (tested below); nothing to prove
    d = write(files, tmp_path_factory.mktemp("fx"))
    verify(d, design=design, n=4000, seed=seed)


@pytest.mark.slow
@pytest.mark.parametrize("fmt, acc, grouping", [("q15", None, None), ("q31", None, None), ("Q0.7", None, None),
                                                ("q15", 64, None), ("q15", None, "di"), ("q31", None, "sig")])
def test_ubsan_and_precondition_checks_stay_silent(generate, fmt, acc, grouping):
    """UBSan with -fno-wrapv, and every primitive's precondition checked at run time:
    the range proof holds on the vectors, extremes included."""
    d = generate(Design(), fmt, acc_bits=acc, grouping=grouping)
    ctrl = build(d, sanitize=True, extra_cflags=("-DDSMC_FIXED_CHECK(c)=((c) ? (void)0 : __builtin_trap())",))
    verify(d, controller=ctrl, n=20_000)


# ------------------------------------------- the 8-bit shape (DSMC_8BIT_SHAPE), proved on the host

CHECK_TRAP = "-DDSMC_FIXED_CHECK(c)=((c) ? (void)0 : __builtin_trap())"


def shape8_flags(words: str = "1", sat_first: str = "1") -> tuple[str, ...]:
    """The 8-bit shape as avr-gcc builds it (words 1, sat_first 1) or as sdcc does (sat_first 0)."""
    return ("-DDSMC_8BIT_SHAPE=1", f"-DDSMC_SHIFT_BY_WORDS={words}", f"-DDSMC_OB_SAT_FIRST={sat_first}")


@pytest.mark.parametrize("words, sat_first", [("1", "1"), ("1", "0"), ("0", "1")])
@pytest.mark.parametrize("gains", ["dsmc1", "dsmc2"])
def test_8bit_shape_bit_exact(generate, gains, words, sat_first):
    """The default q15 files carry both shapes; the 8-bit one, compiled on the host the way
    each 8-bit compiler takes it, gives the integer reference's outputs and state, every step."""
    d = generate(Design(gains=GAIN_PRESETS[gains]), "q15")
    assert "#if DSMC_8BIT_SHAPE" in (d / "dsmc.c").read_text()
    res = verify(d, controller=build(d, extra_cflags=shape8_flags(words, sat_first)), n=30_000)
    assert res.exact and res.n_steps > 29_000


def test_generate_proves_both_shapes(monkeypatch):
    """generate's own proof builds the host's shape and the 8-bit shape of the default q15
    files (what 8/16-bit cores run), and only the host's where the .c has one shape."""
    import importlib

    pv = importlib.import_module("dsmc_codegen.prove.verify")

    seen = []
    real = pv.build_files
    monkeypatch.setattr(pv, "build_files", lambda *a, **kw: seen.append(kw.get("extra_cflags")) or real(*a, **kw))
    from dsmc_codegen.api import generate as api_generate, prove
    from dsmc_codegen.prove.build import SHAPE8_CFLAGS, SHAPE8_SDCC_CFLAGS

    assert prove(api_generate(Design(), format="q15")).exact
    assert seen == [(), SHAPE8_CFLAGS, SHAPE8_SDCC_CFLAGS]  # the 8-bit shape as avr-gcc and as sdcc take it
    seen.clear()
    assert prove(api_generate(Design(), format="q31")).exact
    assert seen == [()]


@pytest.mark.slow
@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("gains", ["dsmc1", "dsmc2"])
def test_8bit_shape_under_ubsan(generate, monkeypatch, cc, gains):
    """UBSan (gcc; clang in trap mode, with its implicit-conversion checks) and every
    precondition checked, on the 8-bit shape: silent over the proof vectors."""
    if not have(cc):
        pytest.skip(f"{cc} not installed (CI installs it)")
    monkeypatch.setenv("CC", cc)
    extra = (CHECK_TRAP, *shape8_flags())
    if cc == "clang":
        extra += ("-fsanitize=implicit-conversion", "-fsanitize-trap=all")
    d = generate(Design(gains=GAIN_PRESETS[gains]), "q15")
    verify(d, controller=build(d, sanitize=True, extra_cflags=extra), n=20_000)


@pytest.mark.slow
@settings(max_examples=40)
@given(design=fixed_designs, seed=st.integers(0, 1000))
def test_8bit_shape_random_designs(tmp_path_factory, design, seed):
    """Random plants, gains and scalings: wherever q15 plans the per-signal grouping, the
    8-bit shape is emitted and bit-exact."""
    try:
        gen = generate_set(design, Options(parse_fixed("q15")))
    except RepresentationError:
        return
    files, plan = gen.files, gen.plan
    d = write(files, tmp_path_factory.mktemp("fx8"))
    if "#if DSMC_8BIT_SHAPE" not in files["dsmc.c"]:
        # only where the plan is one the shape does not take: another grouping, a 64-bit
        # accumulator, a saturating sum, or a linear sum the shape's uint32 cannot hold
        lin = (sum(abs(q.mantissa) for q, _ in plan.u_terms) << 15) + (plan.sw_clamp << plan.lin_shift)
        assert (plan.grouping not in ("sig", "wide") or plan.acc_bits == 64 or plan.saturating
                or (not plan.wide and lin + ((1 << plan.lin_shift) >> 1) > (1 << 31) - 1)), plan
        return
    verify(d, design=design, controller=build(d, extra_cflags=shape8_flags()), n=4000, seed=seed)


SHAPE8_MUTANTS = {  # a one-token change of the 8-bit shape -> the proof must fail
    "K_SP's operands swapped": ("dsmc_ob_mac_i16(acc, x_meas, st->xd_prev, DSMC_K_SP)",
                                "dsmc_ob_mac_i16(acc, st->xd_prev, x_meas, DSMC_K_SP)"),
    "x2's difference taken from x_ref": ("dsmc_ob_mac_i16(lin, st->x2, x_meas, DSMC_K_X2)",
                                         "dsmc_ob_mac_i16(lin, st->x2, x_ref, DSMC_K_X2)"),
    "the switching clamp one unit wide": ("dsmc_obn_from_i32(DSMC_SW_CLAMP, DSMC_SW_SHIFT))",
                                          "dsmc_obn_from_i32(DSMC_SW_CLAMP + 1, DSMC_SW_SHIFT))"),
    "the switching clamp one unit wide where it opens the sum": (
        "dsmc_obn_from_i32(DSMC_SW_CLAMP, DSMC_SW_SHIFT), UINT32_C(1)",
        "dsmc_obn_from_i32(DSMC_SW_CLAMP + 1, DSMC_SW_SHIFT), UINT32_C(1)"),
    "the switching term at twice its scale where it opens the sum": (
        "UINT32_C(1) << DSMC_LIN_SHIFT, DSMC_LIN_BASE", "UINT32_C(2) << DSMC_LIN_SHIFT, DSMC_LIN_BASE"),
    "u's lower bound off by one": ("dsmc_clamp_u32(acc, dsmc_ob_from_i32(DSMC_U_MIN_ACC)",
                                   "dsmc_clamp_u32(acc, dsmc_ob_from_i32(DSMC_U_MIN_ACC + 1)"),
    "the linear sum's rounding constant": ("#define DSMC_LIN_BASE UINT32_C(0x7F000001)",
                                           "#define DSMC_LIN_BASE UINT32_C(0x7F000000)"),
    "the linear sum's offset": ("#define DSMC_LIN_BASE UINT32_C(0x7F000001)",
                                "#define DSMC_LIN_BASE UINT32_C(0x7F000003)"),
    "xd_prev's term on e's difference, sign kept": ("x_meas, st->xd_prev, ((int16_t)21477));",
                                                    "x_meas, st->xd_prev, ((int16_t)(-21477)));"),
    "the output told an input bound below the clamp's": (
        "dsmc_ob_from_i32(DSMC_U_MAX_ACC), DSMC_OUT_SHIFT);", "dsmc_ob_from_i32(DSMC_U_MAX_ACC - 65536), DSMC_OUT_SHIFT);"),
    "eps_i's bound": ("dsmc_ob_from_i32(DSMC_EPS_I_MAX))", "dsmc_ob_from_i32(DSMC_EPS_I_MAX - 1))"),
}


SDCC_BUILD_IGNORES = {SHAPE8_MUTANTS["the output told an input bound below the clamp's"][0]}


@pytest.mark.slow  # a nudged-constant sweep: the whole suite runs it
@pytest.mark.parametrize("old, new", list(SHAPE8_MUTANTS.values()), ids=list(SHAPE8_MUTANTS))
def test_8bit_shape_mutants_are_caught(generate, old, new):
    """The 8-bit proof is not vacuous: each small change of one form of that shape (avr-gcc's
    or sdcc's, each where it occurs) alone fails it at generate's 20 000 vectors (the 32-bit
    shape, untouched, still passes), and verify, which builds every shape the .c holds, fails too."""
    d = generate(Design(), "q15")
    c = (d / "dsmc.c").read_text()
    mutated = 0
    forms = shape8_forms(c)
    if all(in_form(old, c, a, b) is None for _, a, b in forms):  # a macro both forms use: mutated once, fails both
        assert c.count(old) == 1, old
        forms = [(flags, 0, len(c)) for flags, _, _ in forms]
    for flags, a, b in forms:
        t = in_form(old, c, a, b)
        if t is None:
            continue
        mutated += 1
        (d / "dsmc.c").write_text(c[:a] + c[a:b].replace(t, new if t == old else new.replace("st->xd_prev", "xd_prev"))
                                  + c[b:])
        assert verify(d, render_check=False, controller=build(d), n=20_000).exact
        with pytest.raises(VerificationError):
            verify(d, render_check=False, controller=build(d, extra_cflags=flags), n=20_000)
        if "-DDSMC_OB_GCC_FORM=0" in flags and old in SDCC_BUILD_IGNORES:
            continue  # sdcc's build rounds first (DSMC_OB_SAT_FIRST 0): the input bounds are not read there
        with pytest.raises(VerificationError):
            verify(d, render_check=False, n=20_000)
    assert mutated, old


@pytest.mark.parametrize("fmt, grouping", [("q15", None), ("q31", None), ("Q0.7", None), ("q15", "di"),
                                           ("q31", "sig"), ("q15", "ed")])
@pytest.mark.parametrize("gains", ["dsmc1", "dsmc2"])
def test_at_rest_the_increment_is_exactly_zero(generate, fmt, grouping, gains):
    d = generate(Design(gains=GAIN_PRESETS[gains]), fmt, grouping=grouping)
    ctrl = build(d)
    f = parse_fixed(fmt)
    for x in (0, 1, -1, f.max_int, f.min_int, f.max_int // 3):
        for u0 in (0, 1234 if f.word > 8 else 12, -(f.max_int // 2)):
            u = ctrl.run(np.full(200, x), np.full(200, x), x0=x, u0=u0)
            assert np.all(u == u0)


@pytest.mark.parametrize("grouping", GROUPINGS)
def test_per_step_error_prediction_holds(grouping):
    """|u_fixed - u_float| from the same state stays within the report's per-step bound."""
    for gains in ("dsmc1", "dsmc2"):
        design = Design(gains=GAIN_PRESETS[gains])
        plan = plan_fixed(design, parse_fixed("q15"), grouping=grouping)
        bound = predicted_step_error(plan)
        fx = FixedReference(plan)
        fl = DsmcReference(design)
        rng = np.random.default_rng(3)
        xm = rng.integers(-32768, 32768, 3000).tolist()
        xr = np.clip(np.array(xm) + rng.integers(-3000, 3000, 3000), -32768, 32767).tolist()
        fx.init(0, 0)
        worst = 0.0
        for a, b in zip(xm, xr):
            fl.init(0.0, 0.0)
            s = fl.state
            s.x2, s.x3, s.xd_prev = fx.x2 * plan.x_lsb, fx.x3 * plan.x_lsb, fx.xd_prev * plan.x_lsb
            s.u_prev, s.eps = fx.u_prev * plan.acc_lsb, fx.eps_lsb * plan.x_lsb
            u_float = fl.step(a * plan.x_lsb, b * plan.x_lsb)
            u_fixed = fx.step(a, b) * plan.u_lsb
            worst = max(worst, abs(u_fixed - u_float))
        assert worst <= bound, (gains, worst, bound)
        assert worst > 0.3 * bound  # and the bound is not vacuous


def test_default_q15_numbers():
    plan = plan_fixed(Design(), parse_fixed("q15"))
    assert plan.acc_bits == 32 and plan.out_shift >= 14 and plan.grouping == "sig"
    # the switching term survives: well below one output LSB, yet represented to 13+ bits
    assert plan.sw_clamp * plan.acc_lsb < plan.u_lsb and plan.sw_clamp >= 1 << 13
    # the sliding path's shift is byte-aligned (free on 8-bit cores) and its gains held to 2^-9
    assert plan.sw_shift % 8 == 0 and all(q.rel_error <= 2**-9 for q, _ in plan.sw_terms)
    assert sum(q.mantissa for q, _ in plan.u_terms) == 0  # exact zero at rest, by construction
    assert predicted_step_error(plan, include_output=False) < 0.6 * plan.u_lsb
    # the per-coefficient-shift grouping keeps more bits, for 2-3x the cycles on 8-bit cores
    di = plan_fixed(Design(), parse_fixed("q15"), grouping="di")
    k_s = next(q for q, s in di.u_terms if s == "sw")
    assert abs(k_s.stored) * 2**di.swf * di.acc_lsb < di.u_lsb
    assert k_s.significant_bits >= 15
    assert predicted_step_error(di, include_output=False) < 0.4 * di.u_lsb


def test_acc64_default_is_the_most_exact_grouping():
    plans = {g: plan_fixed(Design(), parse_fixed("q31"), grouping=g) for g in GROUPINGS}
    best = min(plans.values(), key=predicted_step_error)
    assert plan_fixed(Design(), parse_fixed("q31")).grouping == best.grouping


@pytest.mark.parametrize("fmt, kwargs, match", [
    ("Q7.0", {"grouping": "di"}, r"coefficient K_P .* too large for this format"),
    ("q15", {"grouping": "xy"}, r"--grouping: unknown grouping; got 'xy'; expected one of sig, ed, di"),
    ("q31", {"acc_bits": 32}, r"--acc: a 32-bit accumulator cannot hold the 33-bit differences"),
    ("q15", {"rounding": "up"}, r"--rounding: unknown mode; got 'up'"),
])
def test_refusals_say_what_to_do(fmt, kwargs, match):
    with pytest.raises(DsmcError, match=match):
        plan_fixed(Design(), parse_fixed(fmt), **kwargs)


def test_limits_outside_the_format_are_refused():
    with pytest.raises(RepresentationError, match=r"limits.u_max: 30 V is outside what q15 can carry.*raise --u-fullscale"):
        plan_fixed(Design(limits=Limits(-5, 30)), parse_fixed("q15"))


def test_tiny_coefficient_refused_with_the_fix():
    with pytest.raises(RepresentationError, match=r"K_I .* keeps 1 significant bits.*hint: use --acc 64"):
        plan_fixed(Design(gains=Gains(100, 0.001, 1e4, 1)), parse_fixed("q15"), acc_bits=32)
    plan_fixed(Design(gains=Gains(100, 0.001, 1e4, 1)), parse_fixed("q15"), acc_bits=64)  # the fix works
    # ... and the default, which goes on to the 64-bit programs when no 32-bit one can be planned
    assert plan_fixed(Design(gains=Gains(100, 0.001, 1e4, 1)), parse_fixed("q15")).acc_bits == 64


def test_report_reads_like_one(generate):
    d = generate(Design(), "q15")
    md = (d / "dsmc_report.md").read_text()
    for section in ("## Signals and states", "## Coefficients", "## Range proof", "## Terms below one output LSB",
                    "## Error budget", "## Quasi-sliding band"):
        assert section in md
    assert "c_s sat(s) (switching term)" in md and "0.287 LSB" in md
    data = json.loads((d / "dsmc_report.json").read_text())
    assert data["format"] == "q15" and data["acc_bits"] == 32
    assert {c["name"] for c in data["coefficients"]} == {"K_SP", "K_SI", "K_XR", "K_XP", "K_X1", "K_X2", "K_X3"}
    assert data["grouping"] == "sig" and data["shifts"]["output"] == 15
    q = data["qsd"]
    assert q["qsd_quantised_um"] > q["qsd_sampling_um"] > 0
    assert data["suggested_min_word_bits"] in range(8, 33)
    assert set(data["alternatives_per_step_error_V"]) == {"grouping sig", "grouping ed", "grouping di", "acc 64"}
    d2 = generate(Design(), "q15", grouping="di")
    data = json.loads((d2 / "dsmc_report.json").read_text())
    assert {c["name"] for c in data["coefficients"]} >= {"K_P", "K_I", "K_D", "K_B", "K_M", "K_S"}


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("fmt, acc, grouping", [("q15", None, None), ("q15", 64, None), ("q31", None, None),
                                                ("Q0.7", None, None), ("Q2.13", None, None), ("q15", None, "di"),
                                                ("q31", None, "sig")])
@pytest.mark.parametrize("words", ["0", "1"])
def test_warning_free_under_strict_flags(generate, cc, fmt, acc, grouping, words):
    """Both shift paths of the runtime (DSMC_SHIFT_BY_WORDS, chosen per target) and both
    shapes of the step (DSMC_8BIT_SHAPE, chosen with it on 8-bit cores) compile clean."""
    if not have(cc):
        pytest.skip(f"{cc} not installed (CI installs it)")
    d = generate(Design(gains=GAIN_PRESETS["dsmc2"]), fmt, acc_bits=acc, grouping=grouping)
    check_strict(d / "dsmc.c", d, cc=cc, extra=("-ffreestanding", f"-DDSMC_SHIFT_BY_WORDS={words}",
                                                f"-DDSMC_8BIT_SHAPE={words}"))


@settings(max_examples=200)
@given(vals=st.lists(st.fractions(min_value=-40000, max_value=40000, max_denominator=997), min_size=1,
                     max_size=5), rounding=st.sampled_from(["nearest", "floor"]))
def test_sig_mantissas_sum_to_zero_at_least_cost(vals, rounding):
    """The per-signal mantissas: integers summing to exactly zero, each within 1 of its
    value, and no zero-sum integer vector is closer in sum |m - v| (brute force)."""
    import itertools

    from dsmc_codegen.controllers.dsmc.plan import _sum_to_zero

    reals = list(vals) + [-sum(vals)]  # the per-signal coefficients sum to zero exactly
    m = _sum_to_zero(reals, rounding)
    assert sum(m) == 0 and all(abs(a - v) < 1 for a, v in zip(m, reals))
    cost = sum(abs(a - v) for a, v in zip(m, reals))
    floors = [math.floor(v) for v in reals]
    for bits in itertools.product((0, 1), repeat=len(reals)):
        cand = [f + b for f, b in zip(floors, bits)]
        if sum(cand) == 0:
            assert cost <= sum(abs(a - v) for a, v in zip(cand, reals))


def test_default_falls_back_when_sig_cannot_be_planned(generate):
    """lambda_p / lambda_i = 200: sig's K_SI keeps 7 bits (refused), di's K_I 8 -- the
    default then plans di, says so in the config, and the C is still proved."""
    design = Design(gains=Gains(40, 0.2, 1e4, 100))
    with pytest.raises(RepresentationError, match=r"K_SI .* keeps 7 significant bits"):
        plan_fixed(design, parse_fixed("q15"), grouping="sig")
    assert plan_fixed(design, parse_fixed("q15")).grouping == "di"
    d = generate(design, "q15")
    assert '"grouping":"di"' in (d / "dsmc.h").read_text() and verify(d, n=3000).exact
