"""Grouping wide (issue 12): the q15 program with two-word per-signal mantissas that keeps
the per-step bound within about one output LSB at fast sampling with 16 x 16 -> 32-bit
products only. Its bound over the design space, its place among the default's programs,
the exactness of the two-word sum, the zero increment at rest, and the proof: host (cffi),
UBSan with every precondition checked, simulated AVR and Cortex-M0, mutants caught."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from dsmc_codegen.api import Design, Options, generate as gen
from dsmc_codegen.cli.main import main
from dsmc_codegen.controllers.dsmc.integer import FixedReference
from dsmc_codegen.controllers.dsmc.plan import (WIDE_SPLIT, bound_lsb, plan_fixed, predicted_step_error,
                                                 wide_mantissas)
from dsmc_codegen.design.model import Plant
from dsmc_codegen.errors import BuildError, DsmcError, RepresentationError, VerificationError
from dsmc_codegen.fixed import primitives as fp
from dsmc_codegen.fixed.formats import parse_format
from dsmc_codegen.prove.build import SHAPE8_CFLAGS, build
from dsmc_codegen.prove.formal import MACHDEPS, prove_formal
from dsmc_codegen.prove.pil import TARGETS
from dsmc_codegen.prove.on_target import verify_on_target
from dsmc_codegen.prove.verify import verify

from conftest import have, shape8_forms, write
from test_mutants import mutants

Q15 = parse_format("q15")
PAPER = Plant(b=126.8, k=5.943e6, d=1.141e8)
PLANTS = {"paper": PAPER, "k x10": Plant(b=PAPER.b, k=PAPER.k * 10, d=PAPER.d),
          "k /10": Plant(b=PAPER.b, k=PAPER.k / 10, d=PAPER.d), "d x10": Plant(b=PAPER.b, k=PAPER.k, d=PAPER.d * 10),
          "d /10": Plant(b=PAPER.b, k=PAPER.k, d=PAPER.d / 10)}
TS = (1e-2, 4e-3, 1e-3, 2e-4, 1e-4, 5e-5, 2e-5)
ISSUE_BAR_LSB = 1.1  # issue 12: <= 1.1 output LSB including the output's rounding
CHECK_TRAP = "-DDSMC_FIXED_CHECK(c)=((c) ? (void)0 : __builtin_trap())"


def wide(T: float, plant: Plant = PAPER):
    return plan_fixed(Design(T=T, plant=plant), Q15, grouping="wide")


@pytest.mark.parametrize("T", TS)
@pytest.mark.parametrize("pname", PLANTS)
def test_bound_within_the_issue_bar_across_the_design_space(T, pname):
    """Every T from 10 ms to 20 us, the paper's plant and k, d a decade either side, within
    1.1 LSB -- except d / 10 at 20 us, where c_d is 220 V/um and no 32-bit program keeps 4
    guard bits below the output LSB with a provable sum (refused, so the default takes
    --acc 64 there)."""
    if (T, pname) == (2e-5, "d /10"):
        with pytest.raises(RepresentationError, match=r"grouping wide cannot keep 4 guard bits"):
            wide(T, PLANTS[pname])
        return
    plan = wide(T, PLANTS[pname])
    assert bound_lsb(plan) <= ISSUE_BAR_LSB
    assert plan.out_shift >= 4 and plan.lin_shift >= 1


def test_bound_at_fast_sampling_beats_sig_by_orders_of_magnitude():
    for T, sig_at_least in ((1e-4, 20.0), (5e-5, 150.0), (2e-5, 1000.0)):
        sig = plan_fixed(Design(T=T), Q15, grouping="sig")
        assert bound_lsb(sig) > sig_at_least and bound_lsb(wide(T)) < 0.85


@pytest.mark.parametrize("T, grouping, acc", [(4e-3, "sig", 32), (1e-3, "wide", 32), (2e-4, "wide", 32),
                                              (1e-4, "wide", 32), (5e-5, "wide", 32), (2e-5, "wide", 32)])
def test_default_picks_sig_at_the_paper_point_and_wide_off_it(T, grouping, acc):
    plan = gen(Design(T=T), Options(Q15)).plan
    assert (plan.grouping, plan.acc_bits) == (grouping, acc)


def test_default_keeps_acc64_where_wide_cannot_be_planned():
    plan = gen(Design(T=2e-5, plant=PLANTS["d /10"]), Options(Q15)).plan
    assert plan.acc_bits == 64


def test_the_verilog_backend_never_gets_wide():
    plan = gen(Design(T=5e-5), Options(Q15, backend="verilog")).plan
    assert plan.grouping != "wide"
    with pytest.raises(DsmcError, match=r"--grouping: the Verilog backend has no wide datapath"):
        gen(Design(T=5e-5), Options(Q15, backend="verilog", grouping="wide"))


@pytest.mark.parametrize("fmt, acc", [("q7", None), ("q31", None), ("q15", 64)])
def test_wide_is_refused_outside_16_bit_words_with_32_bits(fmt, acc):
    with pytest.raises(DsmcError, match=r"grouping wide is the 16-bit-word program with a 32-bit accumulator"):
        gen(Design(), Options(parse_format(fmt), acc_bits=acc, grouping="wide"))


def test_cli_refuses_wide_for_q7_in_one_line(tmp_path, capsys):
    assert main(["generate", "--fixed", "q7", "--grouping", "wide", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grouping wide is the 16-bit-word program" in err[0] and "hint:" in err[0]
    assert not (tmp_path / "o").exists()


def test_mantissas_split_into_words_and_sum_to_zero():
    for T in (4e-3, 5e-5, 2e-5):
        p = wide(T)
        S = p.lo_shift
        assert S == WIDE_SPLIT
        assert all(abs(q.mantissa) <= 3 << (S - 1) for q, _ in p.lo_terms)
        assert all(abs(q.mantissa) <= 32767 for q, _ in p.u_terms)
        assert sum(wide_mantissas(p)) == 0
        assert sum(q.mantissa for q, _ in p.u_terms) == 0 == sum(q.mantissa for q, _ in p.lo_terms)
        assert [(h.mantissa << S) + lo.mantissa for (h, _), (lo, _) in zip(p.u_terms, p.lo_terms)] == \
            wide_mantissas(p)


def test_word_balancing_moves_are_exercised():
    """Somewhere on the design space the rounded high words do not sum to zero by themselves
    (else the balancing above would be untested): the low words then leave [-2^(S-1), 2^(S-1))."""
    moved = [(T, n) for T in TS for n, pl in PLANTS.items() if (T, n) != (2e-5, "d /10")
             if any(abs(q.mantissa) > 1 << (WIDE_SPLIT - 1) for q, _ in wide(T, pl).lo_terms)]
    assert moved


X = st.integers(-32768, 32767)


@pytest.mark.parametrize("T", (4e-3, 5e-5, 2e-5))
@settings(max_examples=300)
@given(xs=st.tuples(X, X, X, X, X))
@example(xs=(-32768,) * 5)
@example(xs=(32767, -32768, 32767, -32768, 32767))
def test_two_word_sum_is_the_exact_rounding_of_the_full_sum(T, xs):
    """hi + floor(lo / 2^S), rounded by lin_shift, is round(sum M_i x_i / 2^(lin_shift + S))
    exactly (what predicted_step_error counts: one rounding), for any inputs."""
    p = wide(T)
    hi = sum(q.mantissa * x for (q, _), x in zip(p.u_terms, xs))
    lo = sum(q.mantissa * x for (q, _), x in zip(p.lo_terms, xs))
    assert abs(lo) <= (1 << 31) - 1 and abs(hi + fp.dsmc_shr_floor_i32(lo, p.lo_shift)) <= p.hi_bound
    two_word = fp.dsmc_shr_nearest_i32(fp.dsmc_add_i32(hi, fp.dsmc_shr_floor_i32(lo, p.lo_shift)), p.lin_shift)
    full = sum(m * x for m, x in zip(wide_mantissas(p), xs))
    n = p.lin_shift + p.lo_shift
    assert two_word == (full + (1 << (n - 1))) >> n  # Python's >> floors: floor(v / 2^n + 1/2)


@pytest.mark.parametrize("x", (-32768, -12345, 0, 6000, 32767))
def test_increment_is_exactly_zero_at_rest(x):
    """All positions and the set-point equal: u never moves (the mantissas sum to zero)."""
    p = wide(5e-5)
    ref = FixedReference(p)
    ref.init(x, 1234)
    u0 = ref.u_prev
    for _ in range(50):
        ref.step(x, x)
        assert ref.u_prev == u0


def test_predicted_bound_reacts_to_a_nudged_mantissa():
    """The bound is computed from the stored words: one unit of a high word at 50 us costs
    2^S units of the full mantissa times a full-scale input, far beyond the bar."""
    p = wide(5e-5)
    (q, sig), *rest = p.u_terms
    nudged = dataclasses.replace(p, u_terms=((dataclasses.replace(q, mantissa=q.mantissa + 1), sig), *rest))
    assert predicted_step_error(nudged) > 10 * predicted_step_error(p)


@pytest.mark.parametrize("T", (4e-3, 1e-4, 5e-5, 2e-5))
def test_host_bit_exact_and_verify_dir_replans(generate, T):
    d = generate(Design(T=T), "q15", grouping="wide")
    assert '"grouping":"wide"' in (d / "dsmc.h").read_text()
    res = verify(d, n=20_000)
    assert res.exact


@pytest.mark.slow  # the sanitizer builds
@pytest.mark.parametrize("T, plant", [(5e-5, "paper"), (2e-5, "paper"), (1e-4, "d /10"), (4e-3, "k x10")])
def test_ubsan_and_precondition_checks_stay_silent(generate, T, plant):
    d = generate(Design(T=T, plant=PLANTS[plant]), "q15", grouping="wide")
    verify(d, controller=build(d, sanitize=True, extra_cflags=(CHECK_TRAP,)), n=20_000)


@pytest.mark.slow  # the sanitizer builds
@pytest.mark.parametrize("T, plant", [(5e-5, "paper"), (2e-5, "k /10"), (1e-4, "d /10"), (4e-3, "paper")])
def test_8bit_shape_on_the_host_under_ubsan(generate, T, plant):
    """The 8-bit shape (DSMC_8BIT_SHAPE, offset binary) built on the host as avr-gcc takes
    it, UBSan and every precondition checked: the same outputs and state as the reference."""
    d = generate(Design(T=T, plant=PLANTS[plant]), "q15", grouping="wide")
    assert "#if DSMC_8BIT_SHAPE" in (d / "dsmc.c").read_text()
    ctrl = build(d, sanitize=True, extra_cflags=(*SHAPE8_CFLAGS, CHECK_TRAP))
    verify(d, controller=ctrl, n=20_000)


def test_floor_rounding_has_no_8bit_shape(generate):
    d = generate(Design(T=5e-5), "q15", grouping="wide", rounding="floor")
    assert "DSMC_8BIT_SHAPE" not in (d / "dsmc.c").read_text() and verify(d, n=5000).exact


@pytest.mark.slow  # Frama-C
@pytest.mark.skipif(not have("frama-c"), reason="frama-c not on PATH")
@pytest.mark.parametrize("T", (5e-5, 2e-5))
def test_formal_proves_no_run_time_error_and_the_state_invariant(generate, T):
    """Frama-C EVA over every input and every state inside the header's ACSL invariant (the
    32-bit shape, as for sig), with 16- and 32-bit int."""
    res = prove_formal(generate(Design(T=T), "q15", grouping="wide"))
    assert res.alarms == 0 and res.machdeps == MACHDEPS
    assert "the state invariant, for all inputs and states" in res.proved and not res.not_proved


def _need(target):
    t = TARGETS[target]
    if not t.available():
        pytest.skip(f"{target} toolchain missing: {t.missing()} (bash .ci/install-pil-toolchains)")


# The cost goal: at most 2x the paper point's step. Measured with 600 vectors (medians with
# the call): AVR 823 and 831 cycles against 440.5 (1.87x, 1.89x; the word shifts of the
# runtime bought 118 cycles at 50 us, u_frac cost 48, x2's term first gave back 11); Cortex-M0 127 and 126
# instructions against 86 (1.48x, 1.47x).
RATIO = {("avr", 1e-4): 2.0, ("avr", 5e-5): 2.0, ("cortex-m0", 1e-4): 2.0, ("cortex-m0", 5e-5): 2.0}


@pytest.mark.parametrize("target", ["avr", "cortex-m0"])
@pytest.mark.parametrize("T", (1e-4, 5e-5))
def test_bit_exact_on_target(generate, target, T):
    """16-bit int and the 8-bit shape (AVR), and a 32-bit core: outputs and the 5 state
    fields, every step; and the cost against the paper point's step (median with the call,
    RATIO above)."""
    _need(target)
    res = verify_on_target(generate(Design(T=T), "q15"), target, n=600)  # the default: wide here
    assert res.exact and res.against == "the integer reference" and res.n_fields == 6 and res.n_steps >= 590
    paper = verify_on_target(generate(Design(), "q15"), target, n=600)
    assert res.count_median <= RATIO[target, T] * paper.count_median


MUTANT_T = 5e-5
_SOURCE = gen(Design(T=MUTANT_T), Options(Q15, grouping="wide")).files["dsmc.c"]
MUTANTS = mutants(_SOURCE, Q15)


def test_every_wide_constant_is_a_mutant():
    names = {n for n, _ in MUTANTS}
    words = {f"DSMC_{hl}_{s}" for hl in "HL" for s in ("XR", "XP", "X1", "X2", "X3")}
    assert words | {"DSMC_LO_SHIFT", "DSMC_LIN_SHIFT", "DSMC_SW_SHIFT", "DSMC_K_SP", "DSMC_K_SI"} <= names


@pytest.mark.slow  # a nudged-constant sweep: the whole suite runs it
@pytest.mark.parametrize("macro, text", [pytest.param(m, t, id=m) for m, t in MUTANTS])
def test_mutant_is_caught(tmp_path, macro, text):
    files = dict(gen(Design(T=MUTANT_T), Options(Q15, grouping="wide")).files)
    files["dsmc.c"] = text
    d = write(files, tmp_path / "m")
    with pytest.raises((VerificationError, BuildError)):
        verify(d, "dsmc", n=20_000, render_check=False)


# ------------------------------------------------------------ u_frac: no rounding integrates

def _replay(design: Design, ref) -> float:
    """The issue's open-loop replay (x_ref a 20 um step at 50 ms, then a 10 um 5 Hz sine about
    it from 100 ms, 0.5 s; x_meas = the previous x_ref) through the integer reference ``ref``
    and the float64 law on the same quantised inputs: max |u_q15 - u_f64|, output LSB."""
    from dsmc_codegen.controllers.dsmc.reference import DsmcReference
    from dsmc_codegen.fixed.io import x_from_phys
    p = ref.plan
    t = np.arange(round(0.5 / design.T)) * design.T
    x_ref = np.where(t >= 0.05, 20.0, 0.0) + np.where(t >= 0.1, 10.0 * np.sin(2 * np.pi * 5.0 * (t - 0.1)), 0.0)
    wr = x_from_phys(x_ref, Q15, design.scaling.x_fullscale)
    wm = np.concatenate([[0], wr[:-1]])
    fl = DsmcReference(design)
    ref.init(0, 0)
    fl.init(0.0, 0.0)
    worst = 0.0
    for m, r in zip(wm.tolist(), wr.tolist()):
        uq = ref.step(m, r) * p.u_lsb
        worst = max(worst, abs(uq - fl.step(m * p.x_lsb, r * p.x_lsb)))
    return worst / p.u_lsb


class _RoundedIncrement(FixedReference):
    """The program as it was before u_frac: the per-signal sum rounded into u_prev each step
    (and the switching term's fraction dropped)."""

    def _step_wide(self, x_meas, x_ref, signals, hi, sw_frac):
        self.u_frac = 0
        p = self.plan
        lo = sum(q.mantissa * signals[sig] for q, sig in p.lo_terms)
        hi = fp.dsmc_add_i32(hi, fp.dsmc_shr_floor_i32(lo, p.lo_shift))
        acc = self.u_prev + fp.dsmc_shr_nearest_i32(hi, p.lin_shift) + self.sw
        self.u_prev = min(max(acc, p.u_min_acc), p.u_max_acc)
        self.x3, self.x2, self.xd_prev = self.x2, x_meas, x_ref
        return fp.dsmc_shr_nearest_sat_i16(self.u_prev, p.out_shift)


@pytest.mark.parametrize("T, plant", [(5e-5, "paper"), (2e-5, "paper"), (5e-5, "d /10"), (2e-5, "k /10")])
def test_replay_stays_within_an_lsb_of_f64(T, plant):
    """u_frac keeps the bits the increment's shifts drop, so the replay does not drift: max
    1.0 LSB where rounding the increment each step let the random walk of its roundings reach
    9.0 (20 us), 6.7 (d / 10, 50 us) and 25.7 LSB (k / 10, 20 us); the rounded program is
    held to fail the same bar, so the check is not vacuous."""
    design = Design(T=T, plant=PLANTS[plant])
    plan = wide(T, PLANTS[plant])
    assert plan == plan_fixed(design, Q15)  # the default there
    assert _replay(design, FixedReference(plan)) <= 1.01
    if (T, plant) != (5e-5, "paper"):  # there the rounded program's walk stayed at 1.2 LSB
        assert _replay(design, _RoundedIncrement(plan)) > 1.5


@pytest.mark.parametrize("T", (1e-3, 5e-5, 2e-5))
def test_per_step_error_prediction_holds_with_the_fraction(T):
    """|u_fixed - u_float| from the same state (u_prev + u_frac 2^-(lin_shift + S) as the
    float's u_k-1) within the plan's per-step bound, over random inputs (the output's top
    LSB, which q15 cannot reach, aside); and not vacuous."""
    from dsmc_codegen.controllers.dsmc.reference import DsmcReference
    design = Design(T=T)
    plan = wide(T)
    bound = predicted_step_error(plan)
    fx, fl = FixedReference(plan), DsmcReference(design)
    rng = np.random.default_rng(5)
    xm = rng.integers(-32768, 32768, 3000).tolist()
    xr = np.clip(np.array(xm) + rng.integers(-300, 300, 3000), -32768, 32767).tolist()
    fx.init(0, 0)
    worst, scale = 0.0, 2.0 ** -(plan.lin_shift + plan.lo_shift)
    for a, b in zip(xm, xr):
        fl.init(0.0, 0.0)
        s = fl.state
        s.x2, s.x3, s.xd_prev = fx.x2 * plan.x_lsb, fx.x3 * plan.x_lsb, fx.xd_prev * plan.x_lsb
        s.u_prev, s.eps = (fx.u_prev + fx.u_frac * scale) * plan.acc_lsb, fx.eps_lsb * plan.x_lsb
        u_float = min(fl.step(a * plan.x_lsb, b * plan.x_lsb), Q15.max_int * plan.u_lsb)  # q15 has no +10 V
        worst = max(worst, abs(fx.step(a, b) * plan.u_lsb - u_float))
    assert worst <= bound and worst > 0.3 * bound


@pytest.mark.parametrize("shape", ["32-bit", "8-bit"])
@pytest.mark.slow  # a nudged-constant sweep: the whole suite runs it
@pytest.mark.parametrize("old, new", [
    ("    lo = (int32_t)st->u_frac + ", "    lo = "),  # 32-bit shape: the fraction dropped
    ("(int32_t)dsmc_lowbits_u16((uint32_t)dsmc_shr_floor_i32(sws, DSMC_SW_SHIFT - (DSMC_LIN_SHIFT + DSMC_LO_SHIFT)), "
     "DSMC_LIN_SHIFT + DSMC_LO_SHIFT);", "0;"),  # 32-bit shape: the switching term's fraction dropped
    ("if (u >= DSMC_U_MAX_ACC || u < DSMC_U_MIN_ACC) fr = 0u;", "if (u < DSMC_U_MIN_ACC) fr = 0u;"),  # kept at u_max
    ("    lo += st->u_frac;", "    lo += 0u;"),  # 8-bit shape: the fraction dropped
    ("    lo += (uint16_t)(dsmc_lowbits_u16(sw, DSMC_SW_SHIFT) >>", "    lo += 0u; (void)(dsmc_lowbits_u16(sw, DSMC_SW_SHIFT) >>"),
    # 8-bit shape: the switching term's fraction dropped
    ("st->u_frac = dsmc_frac_within_u16(fr, acc, dsmc_ob_from_i32(DSMC_U_MIN_ACC), dsmc_ob_from_i32(DSMC_U_MAX_ACC));",
     "st->u_frac = fr;"),  # kept at the limits
], ids=["32:dropped", "32:sw-fraction-dropped", "32:kept-at-max", "8:dropped", "8:sw-fraction-dropped",
        "8:kept-at-limits"])
def test_fraction_mutants_are_caught(tmp_path, shape, old, new):
    """Each statement of the fraction changed in the source: the shape that runs it differs
    from the reference (the state u_frac is compared every step); the other shape is not
    touched and still proves."""
    src = gen(Design(T=MUTANT_T), Options(Q15, grouping="wide")).files
    c = src["dsmc.c"]
    in_8bit = c.index(old) < c.index("#else")
    # the 8-bit shape's statements stand in both of its forms (avr-gcc's and sdcc's): each mutated alone
    spans = ([(a, b, flags) for flags, a, b in shape8_forms(c)] if in_8bit else [(c.index("#else"), len(c), SHAPE8_CFLAGS)])
    for a, b, flags in spans:
        assert c.count(old, a, b) == 1, old
        d = write(dict(src, **{"dsmc.c": c[:a] + c[a:b].replace(old, new) + c[b:]}), tmp_path / f"m{a}")
        ctrl = build(d, extra_cflags=flags if shape == "8-bit" else ())
        if in_8bit == (shape == "8-bit"):
            with pytest.raises(VerificationError):
                verify(d, "dsmc", controller=ctrl, n=20_000, render_check=False)
        else:
            assert verify(d, "dsmc", controller=ctrl, n=20_000, render_check=False).exact


def test_8bit_shape_without_the_fold_still_proves(tmp_path, monkeypatch):
    """Where hi with the switching term's whole part would not fit int32, avr-gcc's form of the
    8-bit shape keeps the old order (sw's whole part added last) and its static assert is not
    written; both forms are bit-exact."""
    import dsmc_codegen.controllers.dsmc.render as dsmc_render
    monkeypatch.setattr(dsmc_render, "_wide_fold_fits", lambda plan: False)
    src = gen(Design(T=MUTANT_T), Options(Q15, grouping="wide")).files
    assert "dsmc_hi_sw_fits" not in src["dsmc.c"] and "opens hi" not in src["dsmc.c"]
    assert "acc = dsmc_ob_add_shr_u32(acc, sw, DSMC_SW_SHIFT);" in src["dsmc.c"]
    d = write(src, tmp_path / "nofold")
    for _, a, b in shape8_forms(src["dsmc.c"]):
        assert src["dsmc.c"].count("acc = dsmc_ob_add_shr_u32(acc, sw, DSMC_SW_SHIFT);", a, b) == 1
    assert verify(d, "dsmc", n=20_000, render_check=False).exact  # the host's shape and both 8-bit forms
