"""The 8-bit shape's switching clamp where nothing bounds SW_SHIFT (lambda_i = 0, a weak
sliding gain): its offset-binary bounds stay in order, both shapes return the same and
leave the same state, at rest the output stays put, and a file whose bounds would wrap is
never written (not even with --no-verify)."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from dsmc_codegen.api import Options, emit
from dsmc_codegen.cli import main
from dsmc_codegen.controllers.dsmc import render as dsmc_render
from dsmc_codegen.controllers.generate import generate, plan
from dsmc_codegen.design.model import Design, Gains, Limits, Plant, Scaling
from dsmc_codegen.errors import DsmcError, RepresentationError, VerificationError
from dsmc_codegen.fixed import primitives as fp
from dsmc_codegen.fixed.formats import parse_fixed
from dsmc_codegen.prove.build import SHAPE8_CFLAGS, build, build_files
from dsmc_codegen.prove.formal import prove_formal
from dsmc_codegen.prove.on_target import verify_on_target
from dsmc_codegen.prove.pil.runner import TARGETS
from dsmc_codegen.prove.verify import prove
from dsmc_codegen.verify import verify

from conftest import shape8_forms, write

WEAK = Design().with_(gains=Gains(lambda_p=1.0, lambda_i=0.0, lambda_s=1e4, phi=20000.0))
# the random-design sweep's find (SW_SHIFT 23, Q0.15, limits not containing 0)
FOUND = Design(plant=Plant(b=130.30098520514517, k=17842.211441441123, d=12032000.391632715),
               T=0.0006235793870352997,
               gains=Gains(lambda_p=1.670658511506178, lambda_i=0.0, lambda_s=1388.5790722590893,
                           phi=245.00318578153238),
               limits=Limits(14.64635883641045, 19.758956971028674),
               scaling=Scaling(x_fullscale=2.0621749563114826, u_fullscale=25.879249166195383))
REPRODUCERS = {"lambda_i 0, phi 2e4": (WEAK, "q15"), "sweep's Q0.15 design": (FOUND, "Q0.15")}


def _opts(fmt: str, **kw) -> Options:
    return Options(parse_fixed(fmt), rounding="nearest", **kw)


@pytest.mark.parametrize("name", sorted(REPRODUCERS))
def test_reproducers_generate_and_prove_in_both_shapes(tmp_path, name):
    design, fmt = REPRODUCERS[name]
    p = plan(design, _opts(fmt))
    assert p.sw_clamp > 1 << (31 - p.sw_shift)  # the case: SW_CLAMP beyond what the shifted sum can reach
    gen = generate(design, _opts(fmt))
    c = gen.files["dsmc.c"]
    assert "#if DSMC_8BIT_SHAPE" in c and "dsmc_obn_from_i32(-DSMC_SW_REACH, DSMC_SW_SHIFT)" in c
    assert prove(gen, n=20_000).exact  # both shapes, on the host, outputs and state
    d = write(gen.files, tmp_path / "gen")
    assert verify(d, n=20_000).exact
    # at rest the output holds (at 0, or at the limit nearer 0), the same in both shapes: the
    # wrapped clamp drifted the 8-bit one by 862 LSB in 3000 steps
    held = []
    for flags in ((), SHAPE8_CFLAGS):
        u = build(d, extra_cflags=flags).run(np.zeros(3000, np.int16), np.zeros(3000, np.int16))
        assert np.all(u == u[0]), flags
        held.append(int(u[0]))
    assert held[0] == held[1]


def test_the_clamp_mutated_back_is_caught(tmp_path):
    """The old bounds (SW_CLAMP in offset binary at this shift) fail verify of the 8-bit
    shape, and leave the 32-bit shape passing: the check sees the 8-bit clamp's bounds."""
    d = write(generate(WEAK, _opts("q15")).files, tmp_path / "gen")
    c = (d / "dsmc.c").read_text()
    old = "dsmc_obn_from_i32(-DSMC_SW_REACH, DSMC_SW_SHIFT), dsmc_obn_from_i32(DSMC_SW_REACH, DSMC_SW_SHIFT)"
    for flags, a, b in shape8_forms(c):  # avr-gcc's form of the 8-bit shape, then sdcc's, each alone
        assert c.count(old, a, b) == 1
        (d / "dsmc.c").write_text(c[:a] + c[a:b].replace(old, old.replace("SW_REACH", "SW_CLAMP")) + c[b:])
        assert verify(d, render_check=False, controller=build(d), n=20_000).exact
        with pytest.raises(VerificationError, match="differs from the integer reference"):
            verify(d, render_check=False, controller=build(d, extra_cflags=flags), n=20_000)


def test_the_static_assert_refuses_wrapping_bounds(tmp_path):
    """The compiler re-derives the bound: SW_REACH one past 2^(31 - SW_SHIFT) does not compile."""
    gen = generate(WEAK, _opts("q15"))
    p = gen.plan
    reach = 1 << (31 - p.sw_shift)
    c = gen.files["dsmc.c"]
    lit = f"#define DSMC_SW_REACH ((int32_t)INT32_C({reach}))"
    assert c.count(lit) == 1
    files = {**gen.files, "dsmc.c": c.replace(lit, f"#define DSMC_SW_REACH ((int32_t)INT32_C({reach + 1}))")}
    with pytest.raises(Exception, match="sw_bounds_ordered"):
        build_files(files, "dsmc")


def test_wrapping_bounds_are_never_written(tmp_path, monkeypatch, capsys):
    """Were the bound SW_CLAMP again (the bug), rendering refuses in one line and --no-verify
    writes nothing: the bounds are checked with the twins before any file exists."""
    monkeypatch.setattr(dsmc_render, "shape8_sw_bound", lambda p: p.sw_clamp)
    with pytest.raises(RepresentationError, match="8-bit shape: the SW clamp's offset-binary bounds are out of order"):
        emit(WEAK, _opts("q15"))
    out = tmp_path / "out"
    rc = main(["--lambda-i", "0", "--lambda-p", "1", "--phi", "20000", "-q", "--no-verify", "--out", str(out)])
    assert rc == 2 and not out.exists()
    assert "out of order" in capsys.readouterr().err


def test_shape8_bound_is_the_reach_or_the_clamp():
    for design, fmt in REPRODUCERS.values():
        p = plan(design, _opts(fmt))
        c = dsmc_render.shape8_sw_bound(p)
        lo, hi = fp.dsmc_obn_from_i32(-c, p.sw_shift), fp.dsmc_obn_from_i32(c, p.sw_shift)
        assert c == 1 << (31 - p.sw_shift) and 0 <= lo <= hi <= 1 << (32 - p.sw_shift)
    p = plan(Design(), _opts("q15"))
    assert dsmc_render.shape8_sw_bound(p) == p.sw_clamp  # the paper's point: unchanged


# lambda_i = 0 (and small), weak sliding gains, small full scales, limits not containing 0,
# every 16-bit Q format, both groupings with an 8-bit shape
weak_designs = st.fixed_dictionaries(dict(
    plant=st.tuples(st.floats(10, 1000), st.floats(1e4, 1e7), st.floats(1e6, 1e9)),
    T=st.sampled_from([5e-5, 2e-4, 6.2e-4, 1e-3, 4e-3]),
    gains=st.tuples(st.floats(0.05, 50), st.sampled_from([0.0, 0.0, 0.0, 0.01, 1.0]), st.floats(10, 1e5),
                    st.floats(1, 5e4)),
    limits=st.one_of(st.floats(2, 10).map(lambda v: (-v, v * 0.9)),
                     st.tuples(st.floats(0.5, 15), st.floats(0.5, 10)).map(lambda t: (t[0], t[0] + t[1])),
                     st.tuples(st.floats(0.5, 15), st.floats(0.5, 10)).map(lambda t: (-t[0] - t[1], -t[0]))),
    scaling=st.tuples(st.floats(1, 128), st.floats(10, 40)),
))
DRAWS = int(os.environ.get("DSMC_SHAPE8_DRAWS", "40"))


def _design(v: dict) -> Design:
    (b, k, d), gains, (x_fs, u_fs) = v["plant"], v["gains"], v["scaling"]
    return Design(plant=Plant(b=b, k=k, d=d), T=v["T"], gains=Gains(*gains), limits=Limits(*v["limits"]),
                  scaling=Scaling(x_fullscale=x_fs, u_fullscale=u_fs))


@pytest.mark.slow
@settings(max_examples=DRAWS)
@given(v=weak_designs, fmt=st.sampled_from(["q15", "Q1.14", "Q2.13", "Q3.12", "Q7.8"]),
       grouping=st.sampled_from(["sig", "wide"]), seed=st.integers(0, 1000))
def test_weak_designs_both_shapes_equal_the_reference(v, fmt, grouping, seed):
    """Every design planned with an 8-bit shape proves it, with the 32-bit shape, against the
    integer reference (a design refused in one line is fine; a mismatch is not).
    ``DSMC_SHAPE8_DRAWS=2000`` is the issue's search (bench-length; CI draws 40)."""
    try:
        gen = generate(_design(v), _opts(fmt, grouping=grouping, accept_inaccurate=True))
    except DsmcError:  # refused in one line (a representation, the limits, the model)
        return
    if "#if DSMC_8BIT_SHAPE" not in gen.files["dsmc.c"]:
        return
    assert prove(gen, n=2000, seed=seed).exact


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(REPRODUCERS))
def test_reproducers_on_simavr_and_under_eva(tmp_path, name):
    """On the ATmega328P (the 8-bit shape, avr-gcc's word shifts) and under Frama-C EVA."""
    design, fmt = REPRODUCERS[name]
    d = write(generate(design, _opts(fmt)).files, tmp_path / "gen")
    if not TARGETS["avr"].available():
        pytest.skip(f"avr toolchain missing: {TARGETS['avr'].missing()} (bash .ci/install-pil-toolchains)")
    res = verify_on_target(d, "avr")
    assert "bit-exact against the integer reference" in res.summary()
    if shutil.which("frama-c") is None:
        pytest.skip("frama-c not on PATH (apt-get install frama-c-base)")
    assert prove_formal(d).alarms == 0


def test_a_64_bit_plan_with_a_long_sliding_shift_renders(tmp_path):
    """A sliding shift past 31 (a 64-bit accumulator: phi 1e9 with DSMC #2's gains, found by
    the CLI walker) has no 8-bit shape, and its bound is never formed as 2^(31 - SW_SHIFT)."""
    rc = main(["generate", "--no-verify", "-q", "--out", str(tmp_path / "out"), "--phi=1000000000.0", "--b", "63.4",
               "--gains", "dsmc2"])
    assert rc == 0 and (tmp_path / "out" / "dsmc.c").is_file()
