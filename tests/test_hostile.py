"""Hostile input: every value a user can give gives exit 0 (a valid design: the files are
written) or exit 2 with exactly one line on stderr, ``dsmc-codegen: error: ...``, never a
traceback, and nothing written on exit 2. In process (cli.main), so it stays fast."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dsmc_codegen.cli import main
from dsmc_codegen.contract import is_generated
from dsmc_codegen.sim.plants import BoucWen

NUMERIC_FLAGS = ("--b", "--k", "--d", "--T", "--lambda-p", "--lambda-i", "--lambda-s", "--phi", "--delta-p",
                 "--u-min", "--u-max", "--x-fullscale", "--u-fullscale", "--kp", "--ki", "--kd",
                 "--M", "--B", "--K", "--D")
EXTREMES = ["0", "-0.0", "1e-320", "-1e-320", "5e-324", "1e308", "-1e308", "1.7976931348623157e308", "inf",
            "-inf", "nan", "1e-200", "1e200", "1e-12", "1e12", "1e13", "-1", "9" * 400, "-" + "9" * 400]
value = st.one_of(st.sampled_from(EXTREMES),
                  st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True).map(repr))


def run(capsys, *args) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def assert_clean(code: int, err: str, out_dir: Path | None = None) -> None:
    assert code in (0, 2), (code, err)
    assert "Traceback" not in err
    if code == 2:
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("dsmc-codegen: error: "), err
        assert "; got " in lines[0] and "expected" in lines[0], err
        if out_dir is not None:
            assert not out_dir.exists() or not any(out_dir.iterdir()), "exit 2 wrote files"


@settings(max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture])  # capsys: read per call
@given(flags=st.lists(st.tuples(st.sampled_from(NUMERIC_FLAGS), value), min_size=1, max_size=3,
                      unique_by=lambda fv: fv[0]),
       controller=st.sampled_from(["dsmc", "pid"]), fmt=st.sampled_from([["--fixed", "q15"], ["--fixed", "q31"],
                                                                          ["--float", "f32"]]))
def test_numeric_flags_never_trace_back(tmp_path_factory, capsys, flags, controller, fmt):
    out = tmp_path_factory.mktemp("out")
    args = ["--no-verify", "--out", out, "--controller", controller, *fmt]
    for flag, v in flags:
        if controller == "pid" and flag in ("--lambda-p", "--lambda-i", "--lambda-s", "--phi", "--delta-p"):
            continue  # refused by name for the PID either way; keep the example about the numbers
        args += [f"{flag}={v}"]
    code, _, err = run(capsys, *args)
    assert_clean(code, err, out)


@pytest.mark.parametrize("args, match", [
    (["--T", "1e-200"], "sampling.T: out of range; got 1e-200 s; expected 1e-12 <= v <= 1e+12 s"),
    (["--b", "1", "--k", "1e308", "--d", "1e8"], "plant.k: out of range"),
    (["--d", "1e308"], "plant.d: out of range"),
    (["--u-fullscale", "1e308"], "scaling.u_fullscale: out of range"),
    (["--d", "1e-320"], "plant.d: out of range"),
    (["--phi", "1e-320"], "gains.phi: out of range"),
    (["--lambda-i", "1e308"], "gains.lambda_i: out of range"),
    (["--x-fullscale", "1e-320"], "scaling.x_fullscale: out of range"),
    (["--T", "9" * 400], "sampling.T: not finite"),  # a flag is a float: 1e400 is inf
    (["--fixed", ""], "--fixed: empty value"),
    (["--prefix", ""], "--prefix: empty value"),
    (["--float", " "], "--float: empty value"),
    (["--out", ""], "--out: empty value"),
    (["--vectors", "0"], "--vectors: out of range; got"),
    (["--vectors", "-5"], "--vectors: out of range; got"),
    (["--prefix", "dsmc_fixed"], "--prefix: the name of a runtime header; got 'dsmc_fixed'"),
    (["--prefix", "dsmc_runtime"], "--prefix: the name of a runtime header; got 'dsmc_runtime'"),
    (["--vectors", "2000001"], "--vectors: out of range; got 2000001; expected 1 <= N <= 2000000"),
    (["--vectors", "9" * 30], "--vectors: out of range; got 1e+30; expected 1 <= N <= 2000000"),
])
def test_named_cases(tmp_path, capsys, args, match):
    out = tmp_path / "out"
    if "--out" not in args:
        args = [*args, "--out", out]
    code, _, err = run(capsys, "--no-verify", *args)
    assert code == 2 and match in err, err
    assert_clean(code, err, out)


@pytest.mark.parametrize("args", [["--b", "1268000"], ["--b", "1e12"]])
def test_a_heavily_overdamped_plant_is_analysed(tmp_path, capsys, args):
    """The walker's find: cosh(mu T) of the ZOH model overflowed (mu T = 2536) where the
    decaying mode it belongs to is small; the modes are formed from their own exponentials."""
    code, _, err = run(capsys, "--no-verify", *args, "--out", tmp_path / "out")
    assert code == 0 and "Traceback" not in err, err


@pytest.mark.parametrize("args", [["--k", "-1e12"], ["--num", "114100000.0", "--den", "0.0005,-126.8,5943000.0"],
                                  ["--num", "57050000.0", "--den", "0.0001,-126.8,5943000.0"]])
def test_a_plant_whose_mode_overflows_a_double_is_refused(tmp_path, capsys, args):
    """The second: e^{tr T/2} and cosh(mu T) are finite, their product is not (the walker's)."""
    out = tmp_path / "out"
    code, _, err = run(capsys, "--no-verify", *args, "--out", out)
    assert code == 2 and "plant: a mode of the model grows past what a double carries" in err, err
    assert_clean(code, err, out)


@pytest.mark.parametrize("toml, match", [
    (b"[sampling]\nT = true\n", "[sampling] T: not a number but a boolean; got true"),
    (b'[sampling]\nT = "4e-3"\n', '[sampling] T: not a number but a string; got "4e-3"'),
    (b'[gains]\nlambda_p = "30"\n', "[gains] lambda_p: not a number but a string"),
    (b"[sampling]\nT = [0.004]\n", "[sampling] T: not a number but an array"),
    (b"[plant]\nnum = [1]\nden = [1, true, 3]\n", "[plant] den[1]: not a number but a boolean"),
    (b"[plant]\nnum = 5\nden = [1, 2, 3]\n", "[plant] num: not an array"),
    (b"[sampling]\nT = " + b"9" * 400 + b"\n", "sampling.T: too large for a float"),
    (b"[sampling]\nT = 0.004 # \xff\n", "is not UTF-8 text; got byte 0xff"),
    (b"[output]\nacc = 64.0\n", "[output] acc: not an integer but a float; got 64.0"),
    (b"[output]\nacc = true\n", "[output] acc: not an integer but a boolean"),
    (b"[output]\nout = 5\n", "[output] out: not a string but an integer; got 5"),
    (b'[output]\nprefix = ""\n', "[output] prefix: empty"),
    (b'[output]\nformat = 15\n', "[output] format: not a string"),
    (b"[sampling\n", "is not valid TOML"),
])
def test_toml_cases(tmp_path, capsys, toml, match):
    cfg = tmp_path / "c.toml"
    cfg.write_bytes(toml)
    out = tmp_path / "out"
    code, _, err = run(capsys, "--no-verify", "--config", cfg, "--out", out)
    assert code == 2 and match in err, err
    assert_clean(code, err, out)


def test_a_directory_where_a_file_goes_is_refused_even_with_force(tmp_path, capsys):
    (tmp_path / "dsmc.c").mkdir()
    code, _, err = run(capsys, "--no-verify", "--out", tmp_path, "--force")
    assert code == 2 and "'dsmc.c' is a directory" in err.replace(str(tmp_path) + "/", ""), err
    assert_clean(code, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dsmc.c"]  # nothing written


def test_a_hand_written_file_that_mentions_the_tool_is_not_overwritten(tmp_path, capsys):
    mine = "/* Board wrapper around dsmc-codegen output. Hand-written: do not edit without review. */\n"
    (tmp_path / "dsmc.h").write_text(mine)
    code, _, err = run(capsys, "--no-verify", "--out", tmp_path)
    assert code == 2 and "exists and was not generated by dsmc-codegen" in err, err
    assert (tmp_path / "dsmc.h").read_text() == mine
    code, _, err = run(capsys, "--no-verify", "--out", tmp_path, "--force")
    assert code == 0, err


def test_generated_files_are_recognised_exactly(tmp_path, capsys):
    code, _, err = run(capsys, "--no-verify", "--out", tmp_path)
    assert code == 0, err
    names = sorted(p.name for p in tmp_path.iterdir())
    assert {"dsmc.c", "dsmc.h", "dsmc_runtime.h", "dsmc_fixed.h", "dsmc_report.md", "dsmc_report.json"} <= set(names)
    for name in names:
        text = (tmp_path / name).read_text()
        assert is_generated(text, name), name
        assert not is_generated("/* a comment */\n" + text, name), name
        assert not is_generated(text, "other.txt")
    assert not is_generated((tmp_path / "dsmc.c").read_text(), "dsmc_runtime.h")  # the runtime's own first line
    code, _, err = run(capsys, "--no-verify", "--out", tmp_path)  # regenerating over its own files: fine
    assert code == 0, err


@pytest.mark.parametrize("edit, match", [
    (lambda t: t.replace(" * config: {", " * config: {{", 1).encode(), "config:' line of dsmc.h is not JSON"),
    (lambda t: re.sub(r"^ \* config: .*$", " * config: [1, 2]", t, count=1, flags=re.M).encode(),
     "is not a JSON object"),
    (lambda t: t.encode() + b"\xff", "dsmc.h is not UTF-8 text"),
    (lambda t: t.replace('"T":0.004', '"T":true', 1).encode(), "[sampling] T: not a number but a boolean"),
])
def test_verify_on_a_broken_header(tmp_path, capsys, edit, match):
    code, _, err = run(capsys, "--no-verify", "--out", tmp_path)
    assert code == 0, err
    header = tmp_path / "dsmc.h"
    header.write_bytes(edit(header.read_text()))
    code, _, err = run(capsys, "verify", tmp_path, "--vectors", "10")
    assert code == 2 and match in err, err
    assert_clean(code, err)


@pytest.mark.parametrize("args, match", [
    (["--vectors", "0"], "--vectors: out of range; got"),
    (["--vectors", "-5"], "--vectors: out of range; got"),
    (["--prefix", ""], "--prefix: empty value"),
    (["--prefix", "../dsmc"], "--prefix: not a C identifier"),
    (["--vectors", "2000001"], "--vectors: out of range; got 2000001; expected 1 <= N <= 2000000"),
    (["--seed", "-1"], "--seed: out of range; got -1; expected 0 <= seed < 2^63"),
    (["--seed", str(2**63)], "--seed: out of range; got 9.22e+18"),
    (["--seed", "9" * 400], "--seed: out of range; got 9.99e+399; expected 0 <= seed < 2^63"),
    (["--vectors", "-" + "9" * 400], "--vectors: out of range; got -9.99e+399"),
    (["--prefix", "\x00"], "--prefix: not a C identifier; got '\\x00'"),
    (["--prefix", "dsmc_fixed"], "--prefix: the name of a runtime header"),
    (["--prefix", "x" * 300], "--prefix: too long"),
    (["--json", "r.json"], "--json: writes the result of a run on a simulated processor; got --json without --target"),
    (["--target", "avr", "--json", "."], "--json: a directory; got '.'"),
    (["--target", "avr", "--json", "no/such/dir/r.json"], "--json: its directory does not exist"),
    (["--target", "avr", "--json", "\x00"], "--json: not a file path"),
    (["--target", "avr", "--json", "x" * 300 + "/r.json"], "--json: "),
])
def test_verify_refuses_bad_flags(tmp_path, capsys, args, match):
    code, _, err = run(capsys, "--no-verify", "--out", tmp_path)
    assert code == 0, err
    code, _, err = run(capsys, "verify", tmp_path, *args)
    assert code == 2 and match in err, err
    assert_clean(code, err)


def test_the_report_json_first_key_is_the_generator(tmp_path, capsys):
    code, _, err = run(capsys, "--no-verify", "--out", tmp_path)
    assert code == 0, err
    text = (tmp_path / "dsmc_report.json").read_text()
    assert next(iter(json.loads(text))) == "_generator"


def test_the_vector_bound_is_inclusive(tmp_path, capsys):
    code, _, err = run(capsys, "--no-verify", "--out", tmp_path, "--vectors", "2000000")
    assert code == 0, err


SIM = ("simulate", "-q", "--no-plots", "--experiments", "setpoint", "--formats", "f64")


@pytest.mark.parametrize("toml, args, match", [
    (b"", ["--sensor-noise", "1e308"], "--sensor-noise: out of range; got 1e+308 um; expected 0 <= STD <= "
                                       "x_fullscale = 64 um"),
    (b"", ["--sensor-noise", "nan"], "--sensor-noise: out of range; got nan"),
    (b"", ["--T", "1e-12"], "trajectory: too many samples; got 4e+12 (4 s at T = 1e-12 s); expected at most 1000000"),
    (b"[creep]\nfraction = 1e308\n", ["--plant", "zoh"], "creep.fraction: out of range; got 1e+308; expected 0 <= "
                                                         "fraction <= 1"),
    (b"[creep]\nfraction = 0.5\ntau = 1e308\n", ["--plant", "zoh"], "creep.tau: out of range; got 1e+308 s"),
    (b"[creep]\nfraction = 0.5\ntau = " + b"9" * 400 + b"\n", ["--plant", "zoh"],
     "[creep] tau: too large for a float; got 999"),
    (b"[hysteresis]\nalpha = " + b"9" * 400 + b"\n", ["--plant", "hysteresis"], "[hysteresis] alpha: too large"),
    (b"[hysteresis]\nbeta = 1e308\ngamma = -1e308\n", ["--plant", "hysteresis"],
     "hysteresis.beta: out of range; got 1e+308 1/V; expected |v| <= 1e6 1/V"),
    (b"[hysteresis]\nnormalise_gain = 1\n", ["--plant", "hysteresis"],
     "[hysteresis] normalise_gain: not a boolean but an integer; got 1; expected true or false"),
    (b"[creep]\nfraction = true\n", ["--plant", "zoh"], "[creep] fraction: not a number but a boolean"),
    (b'[hysteresis]\nalpha = "0.3"\n', ["--plant", "hysteresis"], "[hysteresis] alpha: not a number but a string"),
])
def test_simulate_named_cases(tmp_path, capsys, toml, args, match):
    cfg = tmp_path / "c.toml"
    cfg.write_bytes(toml)
    code, _, err = run(capsys, *SIM, "--out", tmp_path / "sim", "--config", cfg, *args)
    assert code == 2 and match in err, err
    assert_clean(code, err)


def test_hysteresis_with_gamma_minus_beta_runs(tmp_path, capsys):
    """beta = -gamma is allowed (h bounded): the closed form took c = beta + gamma = 0 as a
    divisor; it is the linear branch."""
    cfg = tmp_path / "c.toml"
    cfg.write_bytes(b"[hysteresis]\nbeta = 0.06\ngamma = -0.06\n")
    code, _, err = run(capsys, *SIM, "--out", tmp_path / "sim", "--config", cfg, "--plant", "hysteresis",
                       "--ideal-io")
    assert code == 0, err
    bw = BoucWen(beta=0.06, gamma=-0.06)
    assert bw.jump(0.0, 0.0, 1.0) == pytest.approx(bw.alpha)  # c = 0 from h = 0 up: dh/du = alpha


def test_a_strongly_overdamped_plant_has_its_zoh_model(tmp_path, capsys):
    """--b 1.268e6 (the generate walk found it): mu T = 2536, where cosh and sinh overflow; the
    ZOH model comes from the poles' own exponentials then, equal to the matrix exponential
    (and the design is generated, not a traceback or the arithmetic net)."""
    import numpy as np

    from dsmc_codegen.design.discretise import expm, state_matrices, zoh_matrices
    from dsmc_codegen.design.model import Plant
    p = Plant(b=1.268e6, k=5.943e6, d=1.141e8)
    A, _ = state_matrices(p)
    Phi, _ = zoh_matrices(p, 0.004)
    np.testing.assert_allclose(Phi, expm(A * 0.004), rtol=1e-9, atol=1e-12)
    code, _, err = run(capsys, "--no-verify", "-q", "--b=1268000.0", "--out", tmp_path)
    assert code == 0, err
