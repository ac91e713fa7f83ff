"""Float C (f32, f64) against the float64 reference of eq. (20), through cffi."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from dsmc_codegen.prove.build import STRICT_CFLAGS, build, check_strict
from dsmc_codegen.errors import VerificationError
from dsmc_codegen.design.model import GAIN_PRESETS, Design, Gains, Limits, Plant, Scaling
from dsmc_codegen.controllers.dsmc.reference import DsmcReference
from dsmc_codegen.prove.vectors import VectorSet, make_vectors
from dsmc_codegen.verify import verify

from conftest import have

designs = st.builds(
    Design,
    plant=st.builds(Plant, b=st.floats(1, 2000), k=st.floats(1e3, 1e8), d=st.floats(1e5, 1e10)),
    T=st.floats(1e-4, 1e-2),
    gains=st.builds(Gains, lambda_p=st.just(0.0) | st.floats(1e-12, 100), lambda_i=st.floats(0.01, 10),
                    lambda_s=st.just(0.0) | st.floats(1e-12, 1e6), phi=st.floats(0.1, 1000)),
    limits=st.floats(1, 100).map(lambda v: Limits(-v, v)),
    scaling=st.builds(Scaling, x_fullscale=st.floats(1, 500), u_fullscale=st.floats(1, 200)),
)


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["f32", "f64"])
@pytest.mark.parametrize("gains", ["dsmc1", "dsmc2"])
def test_paper_gains_long_run(generate, fmt, gains):
    d = generate(Design(gains=GAIN_PRESETS[gains]), fmt)
    res = verify(d, n=200_000)
    assert res.n_steps > 199_000 and res.worst_ratio <= 1.0


@pytest.mark.slow
@settings(max_examples=12)
@given(design=designs, fmt=st.sampled_from(["f32", "f64"]), seed=st.integers(0, 2**16))
def test_random_designs_open_loop(tmp_path_factory, design, fmt, seed):
    from conftest import write
    from dsmc_codegen.api import Options, emit
    from dsmc_codegen.fixed.formats import parse_format

    d = write(emit(design, Options(parse_format(fmt))), tmp_path_factory.mktemp("h"))
    verify(d, design=design, n=5000, seed=seed)


@pytest.mark.parametrize("fmt", ["f32", "f64"])
def test_closed_loop_on_discrete_plant_with_perturbation(generate, fmt):
    """The C drives plant (5) with a perturbation; the inputs it saw are then replayed
    through the reference and every output compared within the derived bound."""
    design = Design()
    from dsmc_codegen.design.discretise import discretise

    dm = discretise(design)
    ctrl = build(generate(design, fmt))
    st_ = ctrl.new_state()
    ctrl.init(st_, 0.0, 0.0)
    n = 3000
    k = np.arange(n)
    ref = 20 + 10 * np.sin(2 * np.pi * 1.25 * k * design.T)
    p = 2e5 * np.sin(2 * np.pi * 3 * k * design.T) + np.where(k > 1500, 5e5, 0.0)
    x = [0.0, 0.0]
    seen = []
    out = []
    for i in range(n):
        seen.append(x[-1])
        u = ctrl.step(st_, x[-1], ref[i])
        out.append(u)
        x.append((dm.dbar * u + p[i] - dm.mbar * x[-2] - dm.bbar * x[-1]) / dm.kbar)
    err = np.abs(np.array(x[2:]) - ref)
    assert err[-500:].max() < 1.0  # it does control the plant
    vs = VectorSet(np.array(seen), ref)
    res = verify(generate(design, fmt), vectors=vs)
    assert res.n_steps == n
    np.testing.assert_array_equal(ctrl.run(np.array(seen, dtype=ctrl.x_dtype), ref.astype(ctrl.x_dtype)),
                                  np.array(out, dtype=ctrl.u_dtype))


@pytest.mark.parametrize("fmt", ["f32", "f64"])
def test_at_rest_the_increment_is_exactly_zero(generate, fmt):
    ctrl = build(generate(Design(gains=Gains(30, 1, 0.0, 100)), fmt))
    for x in (0.0, 12.345678, -63.9, 1e-3):
        u = ctrl.run(np.full(100, x), np.full(100, x), x0=x, u0=1.25)
        assert np.all(u == ctrl.u_dtype(1.25))


def test_verify_catches_a_wrong_coefficient(generate):
    d = generate(Design(), "f64")
    c = (d / "dsmc.c").read_text()
    (d / "dsmc.c").write_text(c.replace("#define DSMC_C_D 0.05291148115687993",
                                        "#define DSMC_C_D 0.05291148115688993"))
    with pytest.raises(VerificationError, match=r"differs from the reference \(the emulation of its float operations\) at step \d+"):
        verify(d, n=2000, render_check=False)


def test_output_clamped_and_stored_clamped(generate):
    ctrl = build(generate(Design(), "f64"))
    u = ctrl.run(np.zeros(200), np.full(200, 60.0))
    assert u.max() == 10.0 and u.min() >= -10.0
    assert np.all(u[-50:] == 10.0)  # stays at the limit: the stored value is the clamped one
    ref = DsmcReference(Design())
    np.testing.assert_allclose(u, ref.run(np.zeros(200), np.full(200, 60.0)), rtol=0, atol=1e-12)


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("fmt", ["f32", "f64"])
def test_warning_free_under_strict_flags(generate, cc, fmt):
    if not have(cc):
        pytest.skip(f"{cc} not installed (CI installs it)")
    d = generate(Design(), fmt)
    check_strict(d / "dsmc.c", d, cc=cc, extra=("-ffreestanding",))


def test_only_prefixed_symbols_are_exported(generate):
    d = generate(Design(), "f32", prefix="piezo_x")
    obj = d / "piezo_x.o"
    subprocess.run(["cc", *STRICT_CFLAGS, "-ffreestanding", "-c", str(d / "piezo_x.c"), "-o", str(obj)], check=True)
    syms = subprocess.run(["nm", "-g", "--defined-only", str(obj)], capture_output=True, text=True, check=True)
    names = [line.split()[-1] for line in syms.stdout.splitlines() if line.strip()]
    assert sorted(names) == ["piezo_x_init", "piezo_x_step"]


def test_default_vector_set_covers_the_extremes():
    vs = make_vectors(Design(), n=6000)
    assert vs.x_meas.max() == 64.0 and vs.x_meas.min() == -64.0
    assert len(vs) >= 5994
