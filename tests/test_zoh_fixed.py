"""The ZOH law in fixed point (--law zoh --fixed FMT): the C bit for bit against its integer
reference, the reference over lanes equal to it run by run, the per-step bound against the
float64 law from the same state, exactly zero increment at rest, q15 tracking as f64 does on
the exact sampled plant, the refusals, and every constant nudged caught."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from dsmc_codegen.api import Design, Options, generate
from dsmc_codegen.controllers.base import run_traced, run_traced_runs
from dsmc_codegen.controllers.zoh.emulate import ZohFloatEmulation
from dsmc_codegen.controllers.zoh.fixed import ZohFixedReference, plan_zoh_fixed, step_error_bound
from dsmc_codegen.controllers.zoh.law import ZohLawReference
from dsmc_codegen.errors import BuildError, DsmcError, VerificationError
from dsmc_codegen.fixed.formats import parse_format
from dsmc_codegen.prove.build import check_strict
from dsmc_codegen.prove.vectors import proof_vectors
from dsmc_codegen.prove.verify import prove, to_words, verify
from dsmc_codegen.sim import law_runs as L

from conftest import have, mutants, write

REGIME_A, REGIME_B = 1e-4, 4e-3


def zoh(T: float, fmt: str = "q15", **kw):
    return generate(Design(T=T), Options(fmt, law="zoh", **kw))


@pytest.mark.parametrize("T, fmt", [(REGIME_B, "q15"), (REGIME_A, "q15"), (REGIME_A, "q31")])
def test_bit_exact_to_the_integer_reference(T, fmt):
    res = prove(zoh(T, fmt))
    # and one tail tag: tag in q15 (2 bytes of tail: 4 int32 and 5 int16; 2 int32 and 1 int16), tag32 in q31
    # (4 bytes: 4 int64 and 5 int32)
    assert res.worst_ratio == 0.0 and res.n_fields == (9 if T == REGIME_A else 3) + 1


@pytest.mark.slow
@pytest.mark.parametrize("T", [4e-3, 1e-3, 2e-4, 5e-5, 2e-5])
@pytest.mark.parametrize("fmt", ["q15", "q31", "q7", "Q3.12"])
def test_bit_exact_everywhere(T, fmt):
    """Every regime and format across T, each on 5000 vectors and the kind's probes (the three
    files above are proved on generate's 20 000)."""
    res = prove(zoh(T, fmt), n=5000)
    assert res.worst_ratio == 0.0


def test_one_plan_serves_the_same_inputs_and_the_files_are_the_same():
    """plan_zoh_fixed is memoised (verify plans twice): the same inputs get the same plan, and
    the files are byte-identical to those of a plan made afresh."""
    from dsmc_codegen.controllers.zoh import fixed
    d, q15 = Design(T=REGIME_A), parse_format("q15")
    assert plan_zoh_fixed(d, q15) is plan_zoh_fixed(Design(T=REGIME_A), q15)
    assert plan_zoh_fixed(d, q15) is not plan_zoh_fixed(d, q15, rounding="floor")
    cached = zoh(REGIME_A).files
    fixed._plan_zoh_fixed.cache_clear()
    assert zoh(REGIME_A).files == cached


@pytest.mark.parametrize("T", [REGIME_A, REGIME_B])
def test_lanes_are_the_reference(T):
    """Over lanes (every run side by side, preconditions checked on the whole trace) the
    reference gives, run by run, the outputs and every state field of one run at a time."""
    d = Design(T=T)
    plan = plan_zoh_fixed(d, parse_format("q15"))
    words = to_words(d, plan.fmt, proof_vectors(d, plan.fmt, n=3000))
    runs = [(words.x_meas[a:b], words.x_ref[a:b], x0, u0) for a, b, x0, u0 in words.segments()]
    together = run_traced_runs(ZohFixedReference(plan), runs)
    for (xm, xr, x0, u0), (out, states) in zip(runs, together):
        one = run_traced(ZohFixedReference(plan), list(map(int, xm)), list(map(int, xr)), int(x0), int(u0))
        assert list(map(int, one[0])) == out and {k: list(map(int, v)) for k, v in one[1].items()} == states


def _law_from_state(plan, before: dict, x_meas, x_ref) -> np.ndarray:
    """The regrouped law in float64 (the 64-bit emulation) started from each integer state in
    physical units, one step each."""
    emu = ZohFloatEmulation(plan.design, 64)
    out = []
    for j, (a, b) in enumerate(zip(x_meas, x_ref)):
        emu.xd_prev, emu.dc_prev = before["xd_prev"][j] * plan.x_lsb, before["dc_prev"][j] * plan.fine_lsb
        if plan.regime == "A":
            emu.x2, emu.x3 = before["x2"][j] * plan.x_lsb, before["x3"][j] * plan.x_lsb
            emu.u_prev, emu.u_prev2 = before["u_prev"][j] * plan.u_lsb, before["u_prev2"][j] * plan.u_lsb
            emu.psi, emu.iota = before["psi"][j] * plan.acc_lsb, before["iota"][j] * plan.fine_lsb
        else:
            emu.u_prev = before["u_acc"][j] * plan.acc_lsb
        out.append(float(emu.step(a * plan.x_lsb, b * plan.x_lsb)))
    return np.asarray(out)


@pytest.mark.parametrize("T", [REGIME_B, 2e-4, REGIME_A, 2e-5])
def test_the_per_step_bound_holds_and_is_not_vacuous(T):
    d = Design(T=T)
    plan = plan_zoh_fixed(d, parse_format("q15"))
    words = to_words(d, plan.fmt, proof_vectors(d, plan.fmt, n=6000))
    ref = ZohFixedReference(plan)
    bound = step_error_bound(plan)
    worst = 0.0
    for a, b, x0, u0 in words.segments():
        xm, xr = list(map(int, words.x_meas[a:b])), list(map(int, words.x_ref[a:b]))
        out, states = run_traced(ref, xm, xr, int(x0), int(u0))
        before = {k: v[:-1] for k, v in states.items()}
        err = np.abs(np.asarray(out, float) * plan.u_lsb - _law_from_state(plan, before, xm, xr))
        worst = max(worst, float(err.max()))
    assert worst <= bound, (worst, bound)
    assert worst >= 0.2 * bound  # half an output LSB of rounding is a good part of a 1.5 LSB bound


@pytest.mark.parametrize("T", [4e-3, 1e-3, 2e-4, REGIME_A, 2e-5])
@pytest.mark.parametrize("bits", [None, 16, 12])
def test_exactly_zero_increment_at_rest(T, bits):
    """At rest on the target (x_meas = x_ref = x0, the output held) the DAC code does not move
    in 3000 calls, with the planned coefficients and with every mantissa cut to 16 and to 12
    significant bits: the positions and outputs enter only as differences."""
    plan = plan_zoh_fixed(Design(T=T), parse_format("q15"))
    if bits is not None:
        def cut(q):
            drop = max(0, abs(q.mantissa).bit_length() - bits)
            return dataclasses.replace(q, mantissa=(abs(q.mantissa) >> drop << drop) * (1 if q.mantissa >= 0 else -1))
        plan = dataclasses.replace(plan, coefs={k: cut(q) for k, q in plan.coefs.items()})
    for x0, u0 in ((0, 0), (12345, 3000), (-20000, -7000)):
        ref = ZohFixedReference(plan)
        ref.init(x0, u0)
        out = {ref.step(x0, x0) for _ in range(3000)}
        assert out == {u0}, (T, bits, x0, u0, sorted(out)[:5])


class _Words:
    """The integer reference in physical units, for the closed loop (bit-exact to the C)."""

    def __init__(self, design: Design):
        self.p = plan_zoh_fixed(design, parse_format("q15"))
        self.r = ZohFixedReference(self.p)

    def _w(self, x: float) -> int:
        return max(self.p.fmt.min_int, min(self.p.fmt.max_int, round(x / self.p.x_lsb)))

    def init(self, x0, u0):
        self.r.init(self._w(x0), round(u0 / self.p.u_lsb))

    def step(self, x_meas, x_ref):
        return self.r.step(self._w(x_meas), self._w(x_ref)) * self.p.u_lsb


@pytest.mark.parametrize("T", [1e-4, 5e-5])
def test_q15_tracks_as_f64_does(T):
    """On the exact ZOH plant with 16-bit sensor and DAC: the 5 Hz sine's RMSE within 1.5x + 1 nm
    of the float64 law's, and the step's bars (overshoot <= 2 %, 2 % settling <= 10 ms)."""
    d = Design(T=T)
    f64, q15 = L.sine_rmse(ZohLawReference, d, d.plant, 5.0), L.sine_rmse(_Words, d, d.plant, 5.0)
    assert q15 <= 1.5 * f64 + 0.001, (q15, f64)
    r = L.step_response(_Words, d, d.plant, 0.05)
    assert r.overshoot_pct <= 2.0 and r.settling_s <= 0.010 and not r.limit_cycle, r


@pytest.mark.parametrize("kw, match", [
    ({"format": "q31", "acc_bits": 32}, "--acc: a 32-bit accumulator cannot hold the 33-bit differences of q31 inputs"),
    ({"acc_bits": 32, "backend": "verilog"}, "--acc: the Verilog backend builds regime A of the ZOH law with a 64-bit"),
    ({"grouping": "sig"}, "--grouping: a DSMC option; got 'sig' with --law zoh"),
])
def test_refusals(kw, match):
    with pytest.raises(DsmcError, match=match):
        zoh(REGIME_A, kw.pop("format", "q15"), **kw)


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_warning_free(tmp_path, cc):
    if not have(cc):
        pytest.skip(f"{cc} not installed (CI installs it)")
    for T in (REGIME_A, REGIME_B):
        for fmt in ("q15", "q31", "q7"):
            d = write(dict(zoh(T, fmt).files), tmp_path / f"{fmt}{T}")
            check_strict(d / "dsmc.c", d, cc=cc, extra=("-ffreestanding",))


def test_config_line_rebuilds_it(tmp_path):
    d = write(dict(zoh(REGIME_A).files), tmp_path / "z")
    assert verify(d, n=4000).n_fields == 10  # 9 and the tail tag


CASES = [pytest.param(T, name, text, id=f"{'A' if T == REGIME_A else 'B'}-{name}")
         for T in (REGIME_A, REGIME_B)
         for name, text in mutants(zoh(T).files["dsmc.c"], parse_format("q15"))]


def test_every_constant_is_a_mutant():
    names = {v.values[1] for v in CASES if v.values[0] == REGIME_A}
    assert {"DSMC_K_G_H", "DSMC_K_G_L", "DSMC_K_A1_H", "DSMC_K_A1_L", "DSMC_K_S_H", "DSMC_K_GI_L",
            "DSMC_K_SV_SH", "DSMC_PHI", "DSMC_KAPPA", "DSMC_P_MAX", "DSMC_I_MAX", "DSMC_U_MAX_ACC", "DSMC_OUT_SHIFT",
            "DSMC_FX", "DSMC_PHI_SH"} <= names


@pytest.mark.slow
@pytest.mark.parametrize("T, macro, text", CASES)
def test_mutant_is_caught_by_the_vectors_alone(tmp_path, T, macro, text):
    files = dict(zoh(T).files)
    files["dsmc.c"] = text
    d = write(files, tmp_path / "m")
    with pytest.raises((VerificationError, BuildError)):
        verify(d, n=20_000, render_check=False)


@pytest.mark.slow
@pytest.mark.parametrize("T", [REGIME_A, REGIME_B, 2e-5])
@pytest.mark.parametrize("fmt", ["q15", "q31", "q7"])
def test_formal_proof(tmp_path, T, fmt):
    """Frama-C EVA: no run-time error, the runtime's preconditions and the state invariant,
    for every input and every state, on 16- and 32-bit int."""
    from dsmc_codegen.prove.formal import prove_formal
    if not have("frama-c"):
        pytest.skip("frama-c not installed (CI installs it)")
    d = write(dict(zoh(T, fmt).files), tmp_path / "z")
    res = prove_formal(d)
    assert res.alarms == 0 and res.properties > 0


@pytest.mark.slow
@pytest.mark.parametrize("clamp", ["iota", "psi"])
def test_formal_proof_sees_a_missing_clamp(tmp_path, clamp):
    """Not vacuous: without the clamp that holds iota (or psi) the invariant is not proved."""
    from dsmc_codegen.prove.formal import prove_formal
    if not have("frama-c"):
        pytest.skip("frama-c not installed (CI installs it)")
    files = dict(zoh(REGIME_A).files)
    text = files["dsmc.c"]
    old = {"iota": "st->iota = dsmc_clamp_i32(iota, -DSMC_I_MAX, DSMC_I_MAX);",
           "psi": "return dsmc_clamp_i32(psi, -DSMC_P_MAX, DSMC_P_MAX);"}[clamp]
    assert old in text
    files["dsmc.c"] = text.replace(old, "st->iota = iota;" if clamp == "iota" else "return psi;")
    d = write(files, tmp_path / "z")
    with pytest.raises(VerificationError):
        prove_formal(d)


@pytest.mark.slow
@pytest.mark.parametrize("target", ["avr", "cortex-m0", "cortex-m4", "rv32"])
@pytest.mark.parametrize("T", [REGIME_A, REGIME_B])
def test_bit_exact_on_target(tmp_path, target, T):
    from dsmc_codegen.prove.on_target import verify_on_target
    from dsmc_codegen.prove.pil import TARGETS
    if not TARGETS[target].available():
        pytest.skip(f"{target} toolchain missing (CI installs it)")
    d = write(dict(zoh(T).files), tmp_path / "z")
    res = verify_on_target(d, target, n=600)
    assert res.exact and res.against == "the integer reference" and res.n_fields == (10 if T == REGIME_A else 4)  # tag
    if target == "avr" and T == REGIME_A:  # the runtime's shifts inlined by their constants (10 191 out of line)
        assert res.count_median <= 4400, res.count_median


def test_a_32_bit_accumulator_on_16_bit_words():
    """On 8/16-bit words neither regime takes a 64-bit type: regime B's two terms fit 32 bits
    (within 4.1 output LSB of the float64 law per step), regime A's terms are formed from 32-bit
    partial products, within 2.7 output LSB (the 64-bit program: 1.8). A 64-bit accumulator may
    still be asked for; 32-bit words and the Verilog backend's regime A keep 64."""
    assert zoh(REGIME_B).plan.acc_bits == 32 and zoh(REGIME_B, acc_bits=64).plan.acc_bits == 64
    assert zoh(REGIME_A).plan.acc_bits == 32 and zoh(REGIME_A, acc_bits=64).plan.acc_bits == 64
    assert zoh(REGIME_B, "q31").plan.acc_bits == 64 and zoh(REGIME_A, "q31").plan.acc_bits == 64
    assert zoh(REGIME_A, backend="verilog").plan.acc_bits == 64
    for T in (4e-3, 1e-3):
        plan = zoh(T).plan
        assert step_error_bound(plan) / plan.u_lsb <= 4.1
    for T in (2e-4, 1e-4, 5e-5, 2e-5):
        plan, wide = zoh(T).plan, zoh(T, acc_bits=64).plan
        assert plan.two_word and step_error_bound(plan) / plan.u_lsb <= 2.7
        assert step_error_bound(wide) / wide.u_lsb <= 1.8
        assert "int64_t" not in zoh(T).files["dsmc.c"] + zoh(T).files["dsmc.h"]


def test_regime_b_has_an_8_bit_shape_where_it_pays():
    """Regime B's q15 step has an 8-bit shape (DSMC_8BIT_SHAPE: each term's product from a
    16-bit word pair through dsmc_ob_mac_i16, summed in offset binary) with its static bounds;
    regime A, the other formats and floor rounding keep the one shape."""
    for T in (REGIME_B, 1e-3):
        c = zoh(T).files["dsmc.c"]
        assert c.count("#if DSMC_8BIT_SHAPE && !defined(__SDCC)") == 2  # sdcc: the 32-bit shape, within 2 %
        assert c.count("dsmc_ob_mac_i16(UINT32_C(0x80000000)") == 2
        sdcc_uses = re.findall(r"^#define DSMC_USE_(\w+) 1$", c, re.M)  # nothing of the shape's in its flash
        assert sdcc_uses and not {"dsmc_ob_mac_i16", "dsmc_ob_add_shr_u32", "dsmc_clamp_u32"} & set(sdcc_uses)
        for name in ("dc_pair_fits", "sc_pair_fits", "k_f_ob_fits", "k_s_ob_fits"):
            assert f"dsmc_{name});" in c
    for T, fmt, kw in [(REGIME_A, "q15", {}), (REGIME_B, "q31", {}), (REGIME_B, "q7", {}),
                       (REGIME_B, "q15", {"rounding": "floor"}), (REGIME_B, "q15", {"acc_bits": 64})]:
        assert "DSMC_8BIT_SHAPE" not in zoh(T, fmt, **kw).files["dsmc.c"], (T, fmt, kw)


def test_the_8_bit_shape_refuses_what_its_pair_cannot_hold():
    """No 8-bit shape where a term's input passes its 16-bit pair (|v| <= 65535) or its
    product with the half of its rounding passes +-2^31 (the offset-binary word)."""
    from dsmc_codegen.controllers.zoh.render import eight_bit_shape
    plan = zoh(REGIME_B).plan
    assert eight_bit_shape(plan)

    def with_coef(name, **kw):
        return dataclasses.replace(plan, coefs={**plan.coefs, name: dataclasses.replace(plan.coefs[name], **kw)})
    assert eight_bit_shape(with_coef("K_S", input_bound=65535))
    assert not eight_bit_shape(with_coef("K_S", input_bound=65536))
    assert not eight_bit_shape(with_coef("K_F", input_bound=65536))
    assert eight_bit_shape(with_coef("K_F", mantissa=-32768, shift=0, input_bound=65535))
    assert not eight_bit_shape(with_coef("K_F", mantissa=-32768, shift=17, input_bound=65535))


@pytest.mark.parametrize("old, new", [
    ("*a = (int16_t)(v + 32767);", "*a = (int16_t)(v + 32766);"),
    ("*a = (int16_t)(v - 32768);", "*a = (int16_t)(v - 32767);"),
    ("UINT32_C(0x80000000) + ((UINT32_C(1) << DSMC_K_S_SH) >> 1)", "UINT32_C(0x80000000)"),
    ("dsmc_ob_add_shr_u32(acc, ", "dsmc_ob_add_obn_u32(acc, "),
])
def test_the_8_bit_shape_is_proved_on_the_host(tmp_path, old, new):
    """verify builds the 8-bit shape on the host too (DSMC_8BIT_SHAPE=1, the portable C) and
    holds it to the reference: a constant or a step of the shape alone changed is caught."""
    from dsmc_codegen.prove.build import SHAPE8_CFLAGS, shape_cflags
    files = dict(zoh(REGIME_B).files)
    assert shape_cflags(files["dsmc.c"]) == [(), SHAPE8_CFLAGS]
    assert files["dsmc.c"].count(old) == 1
    files["dsmc.c"] = files["dsmc.c"].replace(old, new)
    d = write(files, tmp_path / "m")
    with pytest.raises(VerificationError, match="differs from the integer reference"):
        verify(d, n=20_000, render_check=False)


@pytest.mark.slow
@pytest.mark.parametrize("target, bar", [("avr", 400), ("stm8", 1500)])
def test_regime_b_on_8_bit_cores(tmp_path, target, bar):
    """Bit-exact on the 8-bit cores, in the 8-bit shape, and no dearer there than the paper's
    q15 step was (AVR 439 cycles, 407 in avr-gcc's form of its 8-bit shape in portable C, 335
    with its MUL asm; STM8 1111, bench/pil_table.py): the 32-bit accumulator. AVR 389 cycles at
    4 ms (434 in the 32-bit shape, libgcc's 32 x 16 multiplies); sdcc compiles the 32-bit shape,
    STM8 1 415 (1 394 in the 8-bit shape, which cost 1.3 KB of flash more)."""
    from dsmc_codegen.prove.on_target import verify_on_target
    from dsmc_codegen.prove.pil import TARGETS
    if not TARGETS[target].available():
        pytest.skip(f"{target} toolchain missing (CI installs it)")
    d = write(dict(zoh(REGIME_B).files), tmp_path / "z")
    res = verify_on_target(d, target, n=600)
    assert res.exact and res.count_kind == "cycles" and res.count_median <= bar, res.count_median



@pytest.mark.slow
def test_regime_a_on_stm8(tmp_path):
    """sdcc compiles regime A's 32-bit program (15 s: the step's long sums are functions of
    their own, since sdcc's common-subexpression pass takes 3 min over the step as one) and
    it is bit-exact on the STM8; 12 979 cycles at 100 us (verify --target stm8)."""
    from dsmc_codegen.prove.on_target import verify_on_target
    from dsmc_codegen.prove.pil import TARGETS
    if not TARGETS["stm8"].available():
        pytest.skip("stm8 toolchain missing (CI installs it)")
    d = write(dict(zoh(REGIME_A).files), tmp_path / "z")
    res = verify_on_target(d, "stm8", n=600)
    assert res.exact and res.n_fields == 10 and res.count_kind == "cycles" and res.count_median <= 13500, \
        res.count_median

@pytest.mark.slow  # co-simulation
@pytest.mark.parametrize("T", [REGIME_A, REGIME_B])
def test_verilog_cosimulation_is_bit_exact(T):
    """--backend verilog: the same integer program as one module around a shared multiplier,
    co-simulated (Icarus Verilog) against the integer reference, outputs and state registers."""
    from conftest import have
    if not (have("iverilog") and have("vvp")):
        pytest.skip("Icarus Verilog not installed (CI installs it)")
    gen = zoh(T, backend="verilog")
    res = prove(gen, n=2000)
    assert res.via.startswith("Icarus Verilog co-simulation") and res.n_fields == (9 if T == REGIME_A else 3)


@pytest.mark.slow
@pytest.mark.parametrize("T", [REGIME_A, REGIME_B])
def test_verilog_lint_clean_and_every_constant_caught(tmp_path, T):
    import subprocess
    from test_verilog import verilog_mutants
    if not (have("iverilog") and have("verilator")):
        pytest.skip("Icarus Verilog and Verilator not installed (CI installs them)")
    gen = zoh(T, backend="verilog")
    d = write(dict(gen.files), tmp_path / "ok")
    lint = subprocess.run(["verilator", "--lint-only", "-Wall", "dsmc.v"], cwd=d, capture_output=True, text=True)
    assert lint.returncode == 0 and not lint.stderr.strip(), lint.stderr
    missed = []
    for name, text in verilog_mutants(gen.files["dsmc.v"]):
        m = write({**gen.files, "dsmc.v": text}, tmp_path / name)
        for n in (500, 4000):  # most differ within a few hundred steps; the rest get the whole set
            try:
                verify(m, n=n, render_check=False)
            except VerificationError:
                break
        else:
            missed.append(name)
    assert not missed, f"mutants not caught: {missed}"


@pytest.mark.parametrize("T", [REGIME_A, REGIME_B])
def test_the_report(T):
    """The fixed-point files carry a report: the derived gains and regime, the loop on the ZOH
    model and at the corners, the coefficients, the state invariant and the per-step bound."""
    import json
    gen = zoh(T)
    r = json.loads(gen.files["dsmc_report.json"])
    assert r["law"] == "zoh" and r["gains"]["regime"] == ("A" if T == REGIME_A else "B")
    assert any("worst of the 8 corners" in line for line in r["stability"]["lines"])
    assert {c["name"] for c in r["coefficients"]} == set(gen.plan.coefs)
    assert r["state_invariant"] == {k: list(v) for k, v in gen.kind.state_bounds(gen.plan).items()}
    assert r["per_step_error_bound_V"] == pytest.approx(step_error_bound(gen.plan))
    text = gen.files["dsmc_report.md"]
    assert "## Gains" in text and "## Per-step bound" in text and "overshoot 1.6e-13" not in text
