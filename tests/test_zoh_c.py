"""The ZOH law as generated float C (--law zoh): its regrouped form against the note's form of
the law, the files proved through cffi bit for bit against their emulation and within the
per-step bound of the float64 law, the paper's files untouched, the options and their refusals,
and every constant nudged caught."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dsmc_codegen.api import Design, Options, generate
from dsmc_codegen.controllers.zoh import emulate as zoh_emulate
from dsmc_codegen.controllers.zoh import render as zoh_render
from dsmc_codegen.controllers.zoh.emulate import ZohFloatEmulation
from dsmc_codegen.controllers.zoh.law import ZohLawReference, gain_rule
from dsmc_codegen.errors import BuildError, DsmcError, VerificationError
from dsmc_codegen.prove.build import check_strict
from dsmc_codegen.prove.verify import prove, verify
from dsmc_codegen.sim import law_runs as L

from conftest import have, mutants, run_cli, write

REGIME_A, REGIME_B = 1e-4, 4e-3  # the paper's plant: omega_n T = 0.24 and 9.75


def zoh(T: float, fmt: str = "f32", **kw):
    return generate(Design(T=T), Options(fmt, law="zoh", **kw))


@pytest.mark.parametrize("T", [4e-3, 1e-3, 2e-4, 5e-5, 2e-5])
def test_the_regrouped_law_is_the_notes_law(T):
    """The step as the C computes it (psi form, every position as a difference), in float64,
    equals the law as the note writes it (R, the state prediction, the reaching law solved
    for u) to rounding, on the closed loop of a step and a sine on the exact ZOH plant."""
    d = Design(T=T)
    for reference in (lambda t: np.where(t >= L.STEP_AT, L.STEP_UM, 0.0), lambda t: 3.0 * np.sin(2 * np.pi * 20 * t)):
        seen = []

        class Recorded(ZohLawReference):  # the law's own inputs and outputs (before the DAC)
            def step(self, x_meas, x_ref):
                u = super().step(x_meas, x_ref)
                seen.append((x_meas, x_ref, u))
                return u

        L._run(Recorded, d, d.plant, 0.05, reference)
        emu = ZohFloatEmulation(d, 64)
        emu.init(0.0, 0.0)
        got = np.array([float(emu.step(a, b)) for a, b, _ in seen])
        assert len(seen) > 10 and np.max(np.abs(got - [u for _, _, u in seen])) <= 1e-9, T  # V; the note: 4.5e-14


@pytest.mark.parametrize("T", [REGIME_B, 1e-3, REGIME_A, 2e-5])
@pytest.mark.parametrize("fmt", ["f32", "f64"])
def test_generated_float_is_proved(T, fmt):
    res = prove(zoh(T, fmt))
    assert res.n_fields == (8 if gain_rule(Design(T=T)).regime == "A" else 3)
    assert 0.0 < res.worst_error and res.worst_ratio <= 1.0
    if fmt == "f32":  # the bound is not vacuous: the C's own rounding uses a good part of it
        assert res.worst_ratio >= 0.05, res


def test_the_law_check_sees_a_wrong_law(monkeypatch):
    """A coefficient wrong in the files and in their emulation alike (a bug of the regrouping)
    passes the bit-exact comparison but not the law's: C_S 0.1 % high."""
    real = zoh_emulate.constants

    def skewed(c):
        out = dict(real(c))
        out["C_S"] *= 1.001
        return out

    monkeypatch.setattr(zoh_emulate, "constants", skewed)
    monkeypatch.setattr(zoh_render, "constants", skewed)
    with pytest.raises(VerificationError, match="exceeds the derived bound"):
        prove(zoh(REGIME_A))


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("T", [REGIME_A, REGIME_B])
def test_warning_free(tmp_path, cc, T):
    if not have(cc):
        pytest.skip(f"{cc} not installed (CI installs it)")
    for fmt in ("f32", "f64"):
        d = write(dict(zoh(T, fmt).files), tmp_path / f"{fmt}")
        check_strict(d / "dsmc.c", d, cc=cc, extra=("-ffreestanding",))


def test_same_c_api_and_the_papers_files_untouched():
    paper, same = generate(Design(), Options("f32")), generate(Design(), Options("f32", law="paper"))
    assert paper.files == same.files
    z = zoh(REGIME_A)
    assert set(z.files) == set(paper.files) and z.options.prefix == "dsmc"
    for fn in ("void dsmc_init(dsmc_state_t *st, dsmc_x_t x0, dsmc_u_t u0);",
               "dsmc_u_t dsmc_step(dsmc_state_t *st, dsmc_x_t x_meas, dsmc_x_t x_ref);"):
        assert fn in z.files["dsmc.h"] and fn in paper.files["dsmc.h"]
    assert '"law":"zoh"' in z.files["dsmc.h"]


def test_the_config_line_rebuilds_it(tmp_path):
    d = write(dict(generate(Design(T=REGIME_A, bandwidth=100.0), Options("f32", law="zoh")).files), tmp_path / "z")
    line = next(s for s in (d / "dsmc.h").read_text().splitlines() if "config:" in s)
    data = json.loads(line.split("config:", 1)[1].strip())
    assert data["output"]["law"] == "zoh" and data["gains"]["bandwidth"] == 100.0
    res = verify(d, n=5000)  # the render check regenerates the same text from that line
    assert res.n_fields == 8


@pytest.mark.parametrize("kw, match", [
    ({"format": "q31", "acc_bits": 32}, "--acc: a 32-bit accumulator cannot hold the 33-bit differences of q31 inputs"),
    ({"format": "f32", "controller": "pid"}, "--law: the zoh law is a law of the sliding-mode controller"),
    ({"format": "f32", "acc_bits": 32}, "--acc: a fixed-point option"),
    ({"format": "f32", "backend": "verilog"}, "--backend verilog: the HDL is the fixed-point step; got --float f32"),
])
def test_refusals(kw, match):
    with pytest.raises(DsmcError, match=match):
        generate(Design(T=REGIME_A), Options(law="zoh", **kw))


def test_unknown_law_and_bad_bandwidth():
    with pytest.raises(DsmcError, match="--law: unknown law; got 'ZOH'; expected paper or zoh"):
        Options("f32", law="ZOH")
    with pytest.raises(DsmcError, match="gains.bandwidth: must be positive"):
        Design(bandwidth=0.0)


_cli = run_cli  # the command in this process (conftest)


def test_cli_and_toml(tmp_path):
    r = _cli("--law", "zoh", "--float", "f32", "--T", "1e-4", "--bandwidth", "120", "--out", "a", "--vectors", "2000",
             cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "regime A" in r.stdout and "f1 = 120 Hz" in r.stdout and "worst of the 8 corners" in r.stdout
    (tmp_path / "z.toml").write_text('[sampling]\nT = 1e-4\n[gains]\nlaw = "zoh"\nbandwidth = 120\n'
                                     '[output]\nformat = "f32"\n')
    r = _cli("--config", "z.toml", "--out", "b", "--vectors", "2000", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "a" / "dsmc.c").read_text() == (tmp_path / "b" / "dsmc.c").read_text()
    r = _cli("--law", "zoh", "--T", "1e-4", "--fixed", "q31", "--acc", "32", "--out", "c", cwd=tmp_path)  # refused in one line
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--acc 64" in r.stderr
    assert not (tmp_path / "c").exists()
    r = _cli("--law", "zoh", "--T", "1e-4", "--out", "d", "--vectors", "2000", cwd=tmp_path)  # q15, the default
    assert r.returncode == 0 and "bit-exact against the integer reference" in r.stdout, r.stderr


CASES = [pytest.param(T, name, text, id=f"{'A' if T == REGIME_A else 'B'}-{name}")
         for T in (REGIME_A, REGIME_B)
         for name, text in mutants(zoh(T).files["dsmc.c"], Options("f32").format)]


def test_every_constant_is_a_mutant():
    names = {name for T, name, _ in (c.values for c in CASES) if T == REGIME_A}
    assert {"DSMC_R_V1", "DSMC_R_M3", "DSMC_GAMMA_F", "DSMC_C_S", "DSMC_KAPPA", "DSMC_IOTA_MAX", "DSMC_G",
            "DSMC_U_MAX_Q"} <= names


@pytest.mark.slow
@pytest.mark.parametrize("T, macro, text", CASES)
def test_mutant_is_caught_by_the_vectors_alone(tmp_path, T, macro, text):
    files = dict(zoh(T).files)
    files["dsmc.c"] = text
    d = write(files, tmp_path / "m")
    with pytest.raises((VerificationError, BuildError)):
        verify(d, n=20_000, render_check=False)


def test_the_papers_warning_names_the_way_forward(tmp_path):
    """The paper's law unstable at 100 us: the warning's hint names --law zoh with what it
    measured at this T (stable, its poles, the step), the same line in the report."""
    r = _cli("--T", "1e-4", "--out", "p", "--no-verify", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    line = next(s for s in r.stderr.splitlines() if "stability:" in s)
    assert "hint: --law zoh (the same C API, its gains derived from the model) is stable here: |z|max 0.686" in line
    assert "um step overshoots 0.0 % and is within 5% from 3.7 ms; or retune" in line
    assert line.split("warning: ", 1)[1] in (tmp_path / "p" / "dsmc_report.md").read_text()
    r = _cli("--T", "4e-3", "--out", "q", "--no-verify", cwd=tmp_path)  # the paper's point: no warning at all
    assert r.returncode == 0 and "stability" not in r.stderr


def test_simulate_runs_the_laws_side_by_side(tmp_path):
    """--laws paper,zoh: the study once per law (the exact ZOH plant by default, since a law is
    zoh), each in its own folder; at 100 us the paper's DSMC diverges and the ZOH law settles.
    The PID baseline, whose integral does not fit 32 bits at 100 us, runs with a 64-bit one."""
    r = _cli("simulate", "--laws", "paper,zoh", "--T", "1e-4", "--experiments", "setpoint", "--out", "s",
             "--no-plots", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "plant zoh (exact ZOH of (30))" in r.stdout
    zoh_table = (tmp_path / "s" / "zoh" / "table1.md").read_text()
    assert "ZOH law/PID #1" in zoh_table and (tmp_path / "s" / "paper" / "table1.md").is_file()
    settle = next(line for line in zoh_table.splitlines() if line.startswith("| Settling time"))
    assert float(settle.split("|")[3]) < 0.01  # s, the ZOH law's 5 % settling
    r = _cli("simulate", "--laws", "paper,lqr", "--out", "t", cwd=tmp_path)
    assert r.returncode == 2 and "--laws: unknown law; got 'lqr'" in r.stderr


def test_gains_given_by_hand_replace_the_derived_ones(tmp_path):
    """[zoh] phi / eta / lambda_p (TOML, --zoh-gains, Design(zoh=...)): each replaces the rule's,
    what depends on it follows (lambda_i = 1 - lambda_p, g), the summary says which were given,
    and the config line rebuilds the same files."""
    from dsmc_codegen.design.model import ZohGainOverrides
    d = Design(T=REGIME_A)
    ruled = gain_rule(d)
    g = gain_rule(d.with_(zoh=ZohGainOverrides(phi=30.0, lambda_p=0.9)))
    assert (g.phi, g.lambda_p, g.lambda_i, g.eta) == (30.0, 0.9, pytest.approx(0.1), pytest.approx(ruled.eta))
    assert g.g == pytest.approx(ruled.g) and g.lambda_v == ruled.lambda_v  # lambda_A stays 1
    (tmp_path / "z.toml").write_text('[sampling]\nT = 1e-4\n[gains]\nlaw = "zoh"\n[zoh]\nphi = 30\neta = 5\n')
    r = _cli("--config", "z.toml", "--out", "a", "--vectors", "2000", cwd=tmp_path)
    assert r.returncode == 0 and "given by hand: eta, phi" in r.stdout and "eta = 5 um, phi = 30 um" in r.stdout, r.stderr
    r2 = _cli("--law", "zoh", "--T", "1e-4", "--zoh-gains", "eta=5,phi=30", "--out", "b", "--vectors", "2000",
              cwd=tmp_path)
    assert r2.returncode == 0 and (tmp_path / "a" / "dsmc.c").read_text() == (tmp_path / "b" / "dsmc.c").read_text()
    assert verify(tmp_path / "a", n=2000).n_fields == 10  # the render check rebuilt the [zoh] section (9 + tag)
    for args, msg in ((("--zoh-gains", "lambda_v=1"), "zoh.lambda_v: regime B"),  # 4 ms: regime B
                      (("--zoh-gains", "gamma_f=0"), "zoh.gamma_f: the perturbation low-pass must be in (0, 1]"),
                      (("--zoh-gains", "phi"), "not NAME=VALUE")):
        r = _cli("--law", "zoh", *args, "--out", "c", cwd=tmp_path)
        assert r.returncode == 2 and msg in r.stderr and not (tmp_path / "c").exists(), r.stderr


@pytest.mark.parametrize("args, msg", [
    (("--b", "0"), "law zoh: regime B (omega_n T = 9.75 >= 1.5) sets its bandwidth from the plant's damping"),
    (("--T", "1.2e-6", "--bandwidth", "1e-6"), "--bandwidth: too low for T = 1.2e-06 s"),
])
def test_degenerate_designs_are_one_line(tmp_path, args, msg):
    """Found by the CLI walker and a random sweep: an undamped plant in regime B, a bandwidth whose
    poles are 1 to float precision. One line, exit 2, nothing written; and the paper's law's
    stability warning for the undamped plant offers no way forward rather than failing."""
    r = _cli("--law", "zoh", *args, "--out", "z", "--no-verify", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and msg in r.stderr and not (tmp_path / "z").exists()
    r = _cli("--b", "0", "--out", "p", "--no-verify", "-q", cwd=tmp_path)
    assert r.returncode == 0 and "stability:" in r.stderr and "--law zoh" not in r.stderr, r.stderr


def test_where_the_resonance_aliases_to_nyquist():
    """omega_d T = pi: the velocity reconstruction is singular there, but that T is regime B,
    which reconstructs nothing: the files are written and proved."""
    import math
    p = Design().plant
    T = math.pi / math.sqrt(p.k - p.b**2 / 4)
    for fmt, n_fields in (("q15", 4), ("f32", 3)):  # q15's state ends in the tail tag
        assert prove(generate(Design(T=T), Options(fmt, law="zoh")), n=2000).n_fields == n_fields
