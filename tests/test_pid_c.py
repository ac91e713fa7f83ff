"""The PID baseline of eq. (31) generated as C (``--controller pid``), proven through cffi.

Float C against the float64 PidReference within the derived bound; fixed-point C against
the integer reference bit for bit; the anti-windup, the range proof, the CLI and the
simulation's use of the compiled PID.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from dsmc_codegen.sim import study as S
from dsmc_codegen.prove.build import build, check_strict
from dsmc_codegen.api import Options, emit
from dsmc_codegen.contract import CONFIG_TAG
from dsmc_codegen.errors import BuildError, DsmcError, RepresentationError, VerificationError
from dsmc_codegen.fixed.io import x_from_phys
from dsmc_codegen.fixed.formats import parse_fixed, parse_format
from dsmc_codegen.design.model import PID_PRESETS, Design, Limits, PidGains, Scaling
from dsmc_codegen.controllers.pid.fixed import PidFixedReference, plan_pid_fixed
from dsmc_codegen.sim.plants import DiscretePlant, run_closed_loop
from dsmc_codegen.sim.trajectories import sinusoid
from dsmc_codegen.prove.vectors import make_vectors
from dsmc_codegen.verify import verify

from conftest import have, run_cli, write

FIXED = [("q15", None, "nearest"), ("q15", 64, "nearest"), ("q15", None, "floor"), ("q31", None, "nearest"),
         ("Q0.7", None, "nearest"), ("Q1.14", None, "nearest"), ("Q3.28", None, "floor"), ("Q0.7", 64, "floor")]
CHECK = ("-DDSMC_FIXED_CHECK(c)=((c) ? (void)0 : __builtin_trap())",)


def pid_design(preset: str = "pid1", **kw) -> Design:
    return Design(pid=PID_PRESETS[preset], **kw)


@pytest.fixture
def gen(tmp_path):
    counter = iter(range(10_000))

    def _gen(design: Design | None = None, fmt: str = "f32", prefix: str = "pid", **options):
        files = emit(design or pid_design(), Options(parse_format(fmt), "pid", prefix, **options))
        return write(files, tmp_path / f"pid{next(counter)}")

    return _gen


def _tamper(d, old: str, new: str, name: str = "pid.c"):
    p = d / name
    text = p.read_text()
    assert old in text, old
    p.write_text(text.replace(old, new, 1))


# --- float -----------------------------------------------------------------------------

@pytest.mark.parametrize("fmt", ["f32", "f64"])
@pytest.mark.parametrize("preset", ["pid1", "pid2"])
def test_float_pid_within_derived_bound(gen, fmt, preset):
    res = verify(gen(pid_design(preset), fmt), n=100_000)
    assert res.exact and res.n_steps > 99_000 and res.worst_ratio <= 1.0  # bit-exact; the law per step
    if fmt == "f32":
        assert res.worst_error > 0.0 and res.worst_ratio > 1e-3  # f32 really rounds: the law check is not vacuous


@pytest.mark.parametrize("old, new", [
    ("#define PID_KP 0.017f", "#define PID_KP 0.0170017f"),  # Kp off by 1e-4 relative
    ("#define PID_KI_T 0.002136f", "#define PID_KI_T 0.0021362f"),
    ("#define PID_KD 0.0002f", "#define PID_KD 0.00020002f"),
    ("st->e_prev = e;", "st->e_prev = x_meas;"),
    ("st->xd_prev = x_ref;", "st->xd_prev = 0.5f * (x_ref + x_meas);"),
    ("if (!((u >= PID_U_MAX_Q && e > 0.0f) || (u <= PID_U_MIN_Q && e < 0.0f))) {", "if (1) {"),
])
def test_float_bound_catches_a_wrong_step(gen, old, new):
    d = gen(pid_design(), "f32")
    _tamper(d, old, new)
    with pytest.raises(VerificationError, match="differs from the reference"):
        verify(d, n=20_000, render_check=False)  # the vectors alone


designs = st.builds(
    Design,
    T=st.floats(1e-4, 1e-2),
    pid=st.builds(PidGains, kp=st.one_of(st.just(0.0), st.floats(1e-4, 0.5)),
                  ki=st.one_of(st.just(0.0), st.floats(0.05, 50)), kd=st.one_of(st.just(0.0), st.floats(1e-6, 0.05))),
    limits=st.tuples(st.floats(0.5, 10), st.floats(0.5, 10)).map(lambda t: Limits(-t[0], t[1])),
    scaling=st.builds(Scaling, x_fullscale=st.floats(8, 200), u_fullscale=st.floats(10, 40)),
)


@pytest.mark.slow
@settings(max_examples=10)
@given(design=designs, fmt=st.sampled_from(["f32", "f64"]), seed=st.integers(0, 2**16))
def test_float_random_designs(tmp_path_factory, design, fmt, seed):
    d = write(emit(design, Options(parse_format(fmt), "pid")), tmp_path_factory.mktemp("pf"))
    res = verify(d, n=5000, seed=seed)
    assert res.worst_ratio <= 1.0


# --- fixed point -------------------------------------------------------------------------

@pytest.mark.parametrize("preset", ["pid1", "pid2"])
@pytest.mark.parametrize("fmt, acc, rounding", FIXED)
def test_fixed_paper_gains_bit_exact(gen, preset, fmt, acc, rounding):
    res = verify(gen(pid_design(preset), fmt, acc_bits=acc, rounding=rounding), n=20_000)
    assert res.exact and res.n_steps > 19_000


@pytest.mark.slow  # a long run
@pytest.mark.parametrize("fmt, acc", [("q15", None), ("q15", 64), ("q31", None)])
def test_fixed_long_run_saturates_and_holds_the_integral(gen, fmt, acc):
    """1e5 steps with long pushes against the limits: C == integer reference at every
    step, the output saturates both ways, the integral is held (anti-windup) and stays
    within the proved bound (the reference asserts |S| <= S_MAX at every step)."""
    design = pid_design()
    f = parse_fixed(fmt)
    ctrl = build(gen(design, fmt, acc_bits=acc), "pid")
    vs = make_vectors(design, n=100_000, seed=11)
    xm, xr = x_from_phys(vs.x_meas, f, 64.0), x_from_phys(vs.x_ref, f, 64.0)
    plan = plan_pid_fixed(design, f, acc_bits=acc)
    ref = PidFixedReference(plan)
    ref.init(0, 0)
    want, held, s_abs = [], 0, 0
    for a, b in zip(xm.tolist(), xr.tolist()):
        want.append(ref.step(a, b))
        held += ref.held
        s_abs = max(s_abs, abs(ref.S))
    got = ctrl.run(xm, xr)
    np.testing.assert_array_equal(got, np.array(want))
    assert got.max() == f.max_int and got.min() == f.min_int  # saturated both ways (+-10 V is full scale)
    assert held > 1000  # the conditional integration acted
    assert plan.s_star // 2 < s_abs <= plan.s_max  # the integral went deep, but not past its bound


@pytest.mark.parametrize("fmt", ["q15", "q31", "f32"])
def test_anti_windup_leaves_the_limit_at_once(gen, fmt):
    """The error pushes beyond u_max for 5000 samples, then reverses: with the integral
    held at the limit the output leaves it at the first reversed sample and keeps falling
    (a plain integrator, 5000 x 10.5 um deep, would stay on the limit for thousands)."""
    design = pid_design()
    f = parse_format(fmt)
    ctrl = build(gen(design, fmt), "pid")
    um = (lambda v: int(x_from_phys([v], f, 64.0)[0])) if f.is_fixed else float
    top = f.max_int if f.is_fixed else 10.0
    n = 5000
    xm = np.array([um(-1.0)] * n + [um(20.0)] * 50)  # below the 9.5 um target, then above it
    xr = np.array([um(9.5)] * (n + 50))
    u = ctrl.run(xm, xr).astype(float)
    assert np.all(u[1000:n] >= top - (1 if f.is_fixed else 1e-6))  # on the limit during the push
    assert u[n] <= 0.99 * top  # left it at once
    assert np.all(np.diff(u[n:]) < 0) and u[-1] < 0.9 * top


@pytest.mark.parametrize("fmt", ["q15", "q31", "Q0.7", "f32", "f64"])
@pytest.mark.parametrize("preset", ["pid1", "pid2"])
def test_zero_at_rest_and_bumpless_start(gen, fmt, preset):
    """At rest on the target the output is exactly 0 after init(x0, 0) for any x0, and
    about u0 after init(x0, u0): the integral preset."""
    f = parse_format(fmt)
    ctrl = build(gen(pid_design(preset), fmt), "pid")
    xs = (0, 1, -1, f.max_int, f.min_int, f.max_int // 3) if f.is_fixed else (0.0, 1e-3, -17.25, 64.0, -64.0)
    for x in xs:
        u = ctrl.run(np.full(300, x), np.full(300, x), x0=x, u0=0)
        assert np.all(u == 0)
    u0 = (1234 if f.word > 8 else 12) if f.is_fixed else 2.5
    u = ctrl.run(np.full(300, xs[2]), np.full(300, xs[2]), x0=xs[2], u0=u0).astype(float)
    assert np.all(u == u[0]) and abs(u[0] - u0) <= (2 if f.is_fixed else 1e-5 * u0)


@pytest.mark.parametrize("old, new", [
    ("if (!((acc >= PID_U_MAX_ACC && e > 0) || (acc <= PID_U_MIN_ACC && e < 0))) {", "if (1) {"),
    (" || (acc <= PID_U_MIN_ACC && e < 0)", ""),  # anti-windup only at the upper limit
    ("#define PID_K_I ((int16_t)448)", "#define PID_K_I ((int16_t)449)"),
    ("#define PID_K_P ((int16_t)28521)", "#define PID_K_P ((int16_t)28522)"),
    ("#define PID_K_D_SH 8u", "#define PID_K_D_SH 9u"),
    ("st->e_prev = e;", "st->e_prev = 0;"),
])
def test_fixed_proof_catches_a_wrong_step(gen, old, new):
    d = gen(pid_design(), "q15")
    _tamper(d, old, new)
    with pytest.raises(VerificationError, match="differs from the integer reference"):
        verify(d, n=20_000, render_check=False)  # the vectors alone
    with pytest.raises(VerificationError, match="pid.c is not what its config line generates"):
        verify(d, n=20)


pid_gains = st.builds(PidGains, kp=st.one_of(st.just(0.0), st.floats(1e-3, 0.3)),
                      ki=st.one_of(st.just(0.0), st.floats(0.2, 20)), kd=st.one_of(st.just(0.0), st.floats(1e-5, 0.01)))
fixed_designs = st.builds(
    Design, T=st.floats(1e-3, 8e-3), pid=pid_gains,
    limits=st.floats(2, 10).map(lambda v: Limits(-v, v * 0.9)),
    scaling=st.builds(Scaling, x_fullscale=st.floats(16, 128), u_fullscale=st.floats(10, 40)),
)


@pytest.mark.slow
@settings(max_examples=12)
@given(design=fixed_designs, fmt=st.sampled_from(["q15", "q31", "Q2.13", "Q0.7"]),
       acc=st.sampled_from([None, 64]), rounding=st.sampled_from(["nearest", "floor"]), seed=st.integers(0, 1000))
def test_fixed_random_designs_bit_exact(tmp_path_factory, design, fmt, acc, rounding, seed):
    d = write(emit(design, Options(parse_fixed(fmt), "pid", acc_bits=acc, rounding=rounding)),
              tmp_path_factory.mktemp("px"))
    assert verify(d, n=4000, seed=seed).exact


@pytest.mark.slow  # the sanitizer builds
@pytest.mark.parametrize("fmt, acc", [("q15", None), ("q31", None), ("Q0.7", None), ("q15", 64)])
def test_ubsan_and_precondition_checks_stay_silent(gen, fmt, acc):
    """UBSan with -fno-wrapv and every primitive's precondition trapped at run time."""
    d = gen(pid_design("pid2"), fmt, acc_bits=acc)
    verify(d, controller=build(d, "pid", sanitize=True, extra_cflags=CHECK), n=20_000)


@pytest.mark.parametrize("fmt", ["q15", "q31", "Q0.7"])
def test_range_proof_holds_at_the_extremes(fmt):
    """The plan's bounds hold for the worst inputs: |pd| <= pd_bound for |e| = DB and
    |de| = 2 DB, and an integral at S_MAX - DB alone holds the output at a limit
    whatever pd is (the anti-windup argument), in the reference's own arithmetic."""
    plan = plan_pid_fixed(pid_design(), parse_fixed(fmt))
    ref = PidFixedReference(plan)
    f = ref._f
    for e, de in ((plan.dbound, 2 * plan.dbound), (-plan.dbound, -2 * plan.dbound)):
        pd = ref._term(f["mul_e"], e, plan.kp) + ref._term(f["mul_e"], de, plan.kd)
        assert abs(pd) <= plan.pd_bound
    s = plan.s_max - plan.dbound
    for sign in (1, -1):
        i = ref._term(f["mul_s"], sign * s, plan.ki)
        assert i - plan.pd_bound >= plan.u_max_acc if sign > 0 else i + plan.pd_bound <= plan.u_min_acc
    assert plan.acc_bound <= (1 << (plan.acc_bits - 1)) - 1


def test_static_asserts_are_the_proof(gen):
    """The range proof is compiled in: break one asserted fact and the build fails."""
    d = gen(pid_design(), "q15")
    text = (d / "pid.c").read_text()
    assert "DSMC_STATIC_ASSERT(" in text and "pid_integral_held" in text
    line = next(l for l in text.splitlines() if "pid_integral_held" in l)
    _tamper(d, line, line.replace(">=", "<"))
    with pytest.raises(BuildError):
        build(d, "pid")


def test_refusals_are_one_line_errors():
    with pytest.raises(DsmcError, match="--acc: a 32-bit accumulator cannot hold"):
        plan_pid_fixed(pid_design(), parse_fixed("q31"), acc_bits=32)
    with pytest.raises(RepresentationError, match="PID integral needs"):  # tiny ki: the integral outgrows 32 bits
        plan_pid_fixed(Design(pid=PidGains(0.017, 1e-6, 0.0002)), parse_fixed("q15"))
    with pytest.raises(DsmcError, match="--controller: unknown controller; got 'lqr'"):
        emit(pid_design(), Options(parse_format("q15"), "lqr"))


# --- the C as firmware sees it -------------------------------------------------------------

@pytest.mark.parametrize("fmt", ["q15", "f32"])
def test_same_interface_as_the_dsmc(gen, fmt):
    h = (gen(pid_design(), fmt, prefix="ctl") / "ctl.h").read_text()
    dsmc = emit(Design(), Options(parse_format(fmt), prefix="ctl"))["ctl.h"]
    for token in ("typedef", "ctl_x_t;", "ctl_u_t;", "ctl_state_t;", "CTL_T_S", "CTL_X_FULLSCALE", "CTL_U_FULLSCALE",
                  "CTL_U_MIN", "CTL_U_MAX", "CTL_X_FROM_PHYS(v)", "CTL_U_TO_PHYS(q)",
                  "void ctl_init(ctl_state_t *st, ctl_x_t x0, ctl_u_t u0);",
                  "ctl_u_t ctl_step(ctl_state_t *st, ctl_x_t x_meas, ctl_x_t x_ref);"):
        assert token in h and token in dsmc
    for name in ("X_FROM_PHYS", "U_TO_PHYS"):  # the same conversions
        assert [l for l in h.splitlines() if f"#define CTL_{name}" in l] == \
            [l for l in dsmc.splitlines() if f"#define CTL_{name}" in l]
    cfg = json.loads(next(l for l in h.splitlines() if l.startswith(CONFIG_TAG))[len(CONFIG_TAG):])
    assert cfg["output"]["controller"] == "pid" and cfg["pid"] == {"kp": 0.017, "ki": 0.534, "kd": 0.0002}
    dcfg = json.loads(next(l for l in dsmc.splitlines() if l.startswith(CONFIG_TAG))[len(CONFIG_TAG):])
    assert "controller" not in dcfg["output"]  # DSMC files are unchanged by the PID


def test_deterministic(gen):
    a, b = gen(pid_design(), "q15"), gen(pid_design(), "q15")
    for p in a.iterdir():
        assert p.read_text() == (b / p.name).read_text()


@pytest.mark.parametrize("cc, extra", [("gcc", ()), ("clang", ()), ("avr-gcc", ("-mmcu=atmega328p",)),
                                       ("arm-none-eabi-gcc", ("-mcpu=cortex-m0", "-mthumb"))])
@pytest.mark.parametrize("fmt, acc", [("q15", None), ("q15", 64), ("q31", None), ("Q0.7", None), ("f32", None)])
def test_warning_free_under_strict_flags(gen, cc, extra, fmt, acc):
    """gcc, clang, and 16-bit-int avr-gcc / Cortex-M0 gcc with -Werror."""
    if not have(cc):
        pytest.skip(f"{cc} not installed")
    d = gen(pid_design(), fmt, acc_bits=acc) if fmt != "f32" else gen(pid_design(), fmt)
    check_strict(d / "pid.c", d, cc=cc, extra=("-O2", *extra))


# --- the command line ------------------------------------------------------------------------

run = run_cli  # the command in this process (conftest)


@pytest.mark.parametrize("fmt", [["--fixed", "q15"], ["--float", "f32"], ["--fixed", "q31"]])
def test_cli_generate_and_verify(tmp_path, fmt):
    r = run("--controller", "pid", "--pid", "pid2", *fmt, "--out", str(tmp_path), "--vectors", "3000")
    assert r.returncode == 0, r.stderr
    assert {"pid.h", "pid.c", "dsmc_runtime.h"} <= {p.name for p in tmp_path.iterdir()}
    assert "PID step (eq. 31)" in r.stdout and "proof:" in r.stdout and "kp = 0.032" in r.stdout
    # PID #2 at 4 ms is unstable on the ZOH model of (30) (pole -1.81): that one warning, nothing else
    assert r.stderr.startswith("dsmc-codegen: warning: stability: the PID") and r.stderr.count("\n") == 1
    v = run("verify", str(tmp_path), "--vectors", "5000")
    assert v.returncode == 0, v.stderr
    assert "bit-exact" in v.stdout


def test_cli_controller_from_toml_and_gain_flags(tmp_path):
    cfg = tmp_path / "p.toml"
    cfg.write_text('[pid]\npreset = "pid2"\n[output]\ncontroller = "pid"\nformat = "f64"\nprefix = "base"\n')
    r = run("--config", str(cfg), "--kd", "0.001", "--out", str(tmp_path / "o"), "--vectors", "2000")
    assert r.returncode == 0, r.stderr
    h = (tmp_path / "o" / "base.h").read_text()
    assert "PID step" in h and "kp = 0.032" in h and "kd = 0.001 V/um" in h and "typedef double base_x_t;" in h
    assert run("verify", str(tmp_path / "o")).returncode == 0


def test_cli_tampered_pid_fails_verify(tmp_path):
    assert run("--controller", "pid", "--out", str(tmp_path), "--no-verify").returncode == 0
    c = tmp_path / "pid.c"
    c.write_text(c.read_text().replace("st->e_prev = e;", "st->e_prev = 0;"))
    v = run("verify", str(tmp_path), "--vectors", "2000", "--skip-render-check")
    assert v.returncode == 1 and "differs from the integer reference" in v.stderr
    v = run("verify", str(tmp_path), "--vectors", "2000")
    assert v.returncode == 1 and "pid.c is not what its config line generates: line" in v.stderr


@pytest.mark.parametrize("args, toml, match", [
    (["--controller", "lqr"], None, "--controller: unknown controller; got 'lqr'; expected dsmc or pid"),
    ([], '[output]\ncontroller = "PID2"\n', "--controller: unknown controller; got 'PID2'; expected dsmc or pid"),
    (["--controller", "pid", "--grouping", "ed"], None, "--grouping: a DSMC option"),
    (["--controller", "pid", "--kp", "-1"], None, "pid.kp: must not be negative; got -1"),
    (["--controller", "pid", "--fixed", "q31", "--acc", "32"], None, "--acc: a 32-bit accumulator cannot hold"),
])
def test_cli_bad_input_one_line_exit_2(tmp_path, args, toml, match):
    extra = []
    if toml:
        (tmp_path / "c.toml").write_text(toml)
        extra = ["--config", str(tmp_path / "c.toml")]
    r = run("--out", str(tmp_path / "out"), *extra, *args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], r.stderr
    assert not (tmp_path / "out").exists()


# --- simulation: the table's PID is the compiled C ---------------------------------------------

def test_table1_pid_is_the_generated_c():
    controllers: dict = {}
    res = S.run_experiment("setpoint", "discrete", "f32", controllers=controllers)
    pids = [c for c in controllers.values() if getattr(c, "controller", None) == "pid"]
    assert len(pids) == 1 and pids[0].fmt_name == "f32"
    assert res.pid.s is None and res.dsmc.s is not None  # the PID has no sliding function


@pytest.mark.parametrize("fmt, tol", [("f64", 1e-12), ("f32", 1e-4), ("q31", 1e-6), ("q15", 5e-3)])
def test_c_pid_tracks_float_reference_in_closed_loop(fmt, tol):
    """The compiled PID in the loop on plant (5), the float64 PidReference stepped beside
    it on the same inputs: the format's cost, per format."""
    design = S.design_for("dsmc2")
    ctl = S.CController(design, fmt, controller="pid", reference=True)
    tr = run_closed_loop(ctl, DiscretePlant(design), sinusoid(design.T, duration=1.6))
    diff = np.max(np.abs(tr.u_cmd - np.array(ctl.u_reference)))
    assert diff < tol
    assert np.max(np.abs(tr.u_cmd)) > 0.1  # it really drove the plant


# --- processor in the loop -------------------------------------------------------------------

@pytest.mark.parametrize("target", ["avr", "cortex-m0"])
@pytest.mark.parametrize("fmt", ["q15", "f32"])
def test_pid_on_target(gen, target, fmt):
    """The PID directory runs on the simulated processors like the DSMC's: fixed point bit
    for bit against the integer reference (16-bit int on AVR), float within 1e-3 FS."""
    from dsmc_codegen.prove.pil import TARGETS
    from dsmc_codegen.prove.on_target import verify_on_target

    t = TARGETS[target]
    if not t.available():
        if os.environ.get("CI"):
            pytest.fail(f"{target} toolchain missing in CI: {t.missing()}")
        pytest.skip(f"{target} toolchain missing: {t.missing()} (bash .ci/install-pil-toolchains)")
    res = verify_on_target(gen(pid_design("pid2"), fmt), target, n=600)
    assert res.n_steps >= 590 and res.exact  # bit-exact: the integer reference, or the float emulation
    assert fmt == "q15" or 0.0 < res.worst_error <= 1e-2  # and the float64 law, per step
