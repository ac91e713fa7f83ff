"""What the proof rests on, pinned: the rounding rule's ties, the float law check's bound
(real, per step, and not vacuous), the state comparison, the probes and the render check."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from dsmc_codegen.api import Design, Options, generate, prove
from dsmc_codegen.controllers.base import run_traced
from dsmc_codegen.controllers.dsmc.probes import float_probes
from dsmc_codegen.controllers.pid.probes import threshold_probes
from dsmc_codegen.errors import VerificationError
from dsmc_codegen.fixed.floats import number
from dsmc_codegen.fixed.quantise import round_rule
from dsmc_codegen.prove.verify import as_seen, verify
from dsmc_codegen.prove.vectors import proof_vectors

from conftest import write


@pytest.mark.parametrize("value, nearest, floor", [
    (Fraction(5, 2), 3, 2), (Fraction(-5, 2), -2, -3), (Fraction(1, 2), 1, 0), (Fraction(-1, 2), 0, -1),
    (Fraction(7, 4), 2, 1), (Fraction(-7, 4), -2, -2), (Fraction(3), 3, 3), (Fraction(-3), -3, -3),
])
def test_round_rule_ties_go_up(value, nearest, floor):
    """nearest = floor(v + 1/2): a tie goes toward plus infinity, as the C shifts do."""
    assert round_rule(value, "nearest") == nearest
    assert round_rule(value, "floor") == floor


def test_float_literal_rounds_once_from_the_decimal():
    """A literal becomes the nearest binary32 of the decimal itself, not of its binary64."""
    assert number("0.1", 32) == np.float32(0.1) and number("0.1", 64) == 0.1
    # 1 + 2^-24 + 2^-60: binary64 rounds it to 1 + 2^-24 (a binary32 midpoint, tie to even: 1.0);
    # rounded once it is above the midpoint, so 1 + 2^-23
    tricky = Fraction(1) + Fraction(1, 2**24) + Fraction(1, 2**60)
    assert np.float32(float(tricky)) == np.float32(1.0)
    assert number(tricky, 32) == np.nextafter(np.float32(1.0), np.float32(2.0))


@pytest.mark.parametrize("fmt", ["f32", "f64"])
def test_law_check_is_per_step_and_not_vacuous(fmt):
    """The emulation is within the law's per-step bound, the error is a real part of it,
    the bound does not grow with the run, and a known slip exceeds it: c_d off by 1e-4 in
    binary32, c_s (the smallest term, 8.8e-5 V) off by 0.4 % in binary64."""
    d = Design()
    gen = generate(d, Options(fmt))
    kind, bits = gen.kind, 32 if fmt == "f32" else 64
    for n in (2000, 50_000):
        vs = as_seen(proof_vectors(d, gen.options.format, n=n), np.float32 if bits == 32 else np.float64,
                     np.float32 if bits == 32 else np.float64)
        emu = kind.float_emulation(d, bits)
        u, states = run_traced(emu, vs.x_meas.tolist(), vs.x_ref.tolist(), 0.0, 0.0)
        before = {k: np.asarray(v[:-1], float) for k, v in states.items()}
        law, bound = kind.law_check(d, gen.options.format.unit_roundoff, vs.x_meas, vs.x_ref, before)
        err = np.abs(np.asarray(u, float) - law)
        assert np.all(err <= bound)
        assert bound.max() < 1e-3 if bits == 32 else bound.max() < 1e-11  # per step: no growth with n
        if bits == 32:
            live = bound > 0  # the held steps (a non-finite input) are exact: bound 0
            assert (err[live] / bound[live]).max() > 1e-2 and np.all(err[~live] == 0)
    bad = kind.float_emulation(d, bits)
    slip = ("c_d", 1.0001) if bits == 32 else ("c_s", 1.004)
    bad.k = dict(bad.k, **{slip[0]: bad.k[slip[0]] * bad.t(slip[1])})
    u, states = run_traced(bad, vs.x_meas.tolist(), vs.x_ref.tolist(), 0.0, 0.0)
    before = {k: np.asarray(v[:-1], float) for k, v in states.items()}
    law, bound = kind.law_check(d, gen.options.format.unit_roundoff, vs.x_meas, vs.x_ref, before)
    assert np.any(np.abs(np.asarray(u, float) - law) > bound)


def test_state_is_compared_every_step(tmp_path):
    """The anti-windup bound one LSB wide shows only in the state: the message names it."""
    gen = generate(Design(), Options())
    files = dict(gen.files)
    files["dsmc.c"] = files["dsmc.c"].replace("#define DSMC_EPS_I_MAX ((int32_t)INT32_C(94812160))",
                                              "#define DSMC_EPS_I_MAX ((int32_t)INT32_C(94812161))")
    assert files["dsmc.c"] != gen.files["dsmc.c"]
    with pytest.raises(VerificationError, match=r"differs from the integer reference at step \d+.*state eps_i"):
        verify(write(files, tmp_path / "m"), render_check=False)


def test_probes_are_found_for_the_paper_design():
    assert len(float_probes(Design(), 32)) == 5 and len(float_probes(Design(), 64)) >= 4
    assert len(threshold_probes(generate(Design(), Options(controller="pid")).plan)) == 4


def test_render_check_and_its_opt_out(tmp_path):
    gen = generate(Design(), Options())
    d = write(gen.files, tmp_path / "g")
    assert verify(d, n=500).exact
    h = d / "dsmc.h"
    h.write_text(h.read_text().replace("x_k-2, input LSB", "x_k-2, in LSB"))  # a comment: the C is the same
    with pytest.raises(VerificationError, match=r"dsmc.h is not what its config line generates: line \d+"):
        verify(d, n=500)
    assert verify(d, n=500, render_check=False).exact


def test_summary_says_what_was_compared():
    s = prove(generate(Design(), Options()), n=3000).summary()
    assert "inits" in s and "6 state fields bit-exact against the integer reference" in s  # 5 and the tail tag
    s = prove(generate(Design(), Options("f32")), n=3000).summary()
    assert "bit-exact against the emulation" in s and "per-step bound of the float64 law" in s


def test_a_kept_reference_trace_still_catches_an_edit(tmp_path):
    """verify keeps the reference's trace of the last designs it proved: the same design's files,
    edited, are still compared with it (and fail), and another design gets its own."""
    from conftest import write

    files = dict(generate(Design(), Options("q15")).files)
    good = write(files, tmp_path / "good")
    verify(good, n=3000)
    text = files["dsmc.c"]
    edited = text.replace("#define DSMC_OUT_SHIFT ", "#define DSMC_OUT_SHIFT 1 + ", 1)
    assert edited != text
    bad = write({**files, "dsmc.c": edited}, tmp_path / "bad")
    with pytest.raises(VerificationError, match="differs from the integer reference"):
        verify(bad, n=3000, render_check=False)
    other = write(dict(generate(Design(T=1e-3), Options("q15")).files), tmp_path / "other")
    assert verify(other, n=3000).n_steps == 3000


def test_the_library_s_state_layout_is_held_to_cffi_s(tmp_path, monkeypatch):
    """cffi loads the proof's library in ABI mode, laying out P_state_t itself from the header's
    fields; the library reports the compiler's sizeof and offsets, and a difference (here cffi
    told the fields in another order) is a one-line build error, never a proof over misread state."""
    from dsmc_codegen.errors import BuildError
    from dsmc_codegen.prove import build as b
    monkeypatch.setenv("DSMC_CODEGEN_CACHE", str(tmp_path / "cache"))
    files = dict(generate(Design(T=3e-3), Options("q15")).files)
    ok = b.build_files(files)
    x = np.zeros(50, dtype=ok.x_dtype)
    assert ok.run(x + 100, x).shape == (50,)
    real = b._cdef
    monkeypatch.setattr(b, "_cdef", lambda p, xt, ut, fields: real(p, xt, ut, tuple(reversed(fields))))
    monkeypatch.setattr(b, "_LOADED", {})
    with pytest.raises(BuildError, match=r"dsmc_state_t as compiled \(sizeof 16, offsets \[0, 4, 8, 10, 12, 14\]\) "
                                         r"is not as cffi lays out its fields \(sizeof 16, offsets \[12, 8, 6, 4, 2, 0\]"):
        b.build_files(files)


@pytest.mark.parametrize("fmt", ["q15", "f32"])
def test_a_state_field_the_reference_does_not_model_fails_the_proof(monkeypatch, fmt):
    """The C's state fields and the reference's must be the same set: with the reference
    told of no tail tags (q15's state has one), or the C's fields renamed, the proof says so in
    words instead of comparing fewer fields or failing with a KeyError."""
    import dsmc_codegen.prove.verify as v
    gen = generate(Design(), Options(fmt))
    assert prove(gen, n=500).exact
    if fmt == "q15":
        monkeypatch.setattr(v, "state_tags_of", lambda files, prefix: {})
        with pytest.raises(VerificationError, match=r"its state has the fields \[.*'tag'\].*expected the same fields"):
            prove(gen, n=500)
    else:
        with pytest.raises(VerificationError, match="expected the same fields"):
            v.check_state_fields("dsmc.c", "the reference", ["x2", "x3"], [([0.0], {"x2": [], "eps": []})])
