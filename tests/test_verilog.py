"""The Verilog backend: one plan, two renderings.

``--backend verilog`` writes ``P.v``, one Verilog-2005 module of the fixed-point plan's
step; it is proved by co-simulation with Icarus Verilog against the same integer
reference as the C (every output and every state register after init and after every
step, and the stated latency every step), lint-clean under Verilator, and small enough
for an iCE40 UP5K. The mutants show that the co-simulation sees every constant.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from dsmc_codegen.api import Design, Options, generate
from dsmc_codegen.contract import config_json, is_generated
from dsmc_codegen.design.config import design_from_mapping
from dsmc_codegen.errors import DsmcError, VerificationError
from dsmc_codegen.prove.verify import prove, verify
from dsmc_codegen.render.verilog import Action, lit, schedule

from conftest import REPO, have, run_cli, write

needs_iverilog = pytest.mark.skipif(not (have("iverilog") and have("vvp")),
                                    reason="Icarus Verilog not installed (apt-get install iverilog)")
needs_verilator = pytest.mark.skipif(not have("verilator"),
                                     reason="Verilator not installed (apt-get install verilator)")
needs_yosys = pytest.mark.skipif(not have("yosys"), reason="yosys not installed (apt-get install yosys)")

CONFIGS = {  # the issue's three, and the other groupings and word lengths the plan makes
    "q15": Options("q15", backend="verilog"),
    "q31": Options("q31", backend="verilog"),
    "pid-q15": Options("q15", controller="pid", backend="verilog"),
    "q15-di": Options("q15", grouping="di", backend="verilog"),
    "q15-ed-floor": Options("q15", grouping="ed", rounding="floor", backend="verilog"),
    "q7": Options("q7", backend="verilog"),
    "pid-q31": Options("q31", controller="pid", backend="verilog"),
}


run = run_cli  # the command in this process (conftest)


def test_the_files_and_their_config_line():
    gen = generate(Design(), Options("q15", backend="verilog"))
    assert sorted(gen.files) == ["dsmc.v", "dsmc_report.json", "dsmc_report.md"]
    v = gen.files["dsmc.v"]
    assert is_generated(v, "dsmc.v") and not is_generated("// my module\n", "dsmc.v")
    assert json.loads(config_json(v))["output"]["backend"] == "verilog"
    assert re.search(r"^module dsmc \(", v, re.M) and "`default_nettype none" in v
    report = json.loads(gen.files["dsmc_report.json"])
    assert report["verilog"]["latency_cycles"] == 15 and report["verilog"]["products_per_step"] == 9
    assert "Latency: 15 clock cycles" in v and "**" not in v
    # the C backend is the default and its config line does not change
    assert "backend" not in json.loads(config_json(generate(Design(), Options("q15")).files["dsmc.h"]))["output"]


def test_the_constants_are_the_plans():
    """One plan, two renderings: every mantissa and bound of the C is a localparam of the module."""
    gen = generate(Design(), Options("q15", backend="verilog"))
    c = generate(Design(), Options("q15")).files["dsmc.c"]
    params = dict(re.findall(r"localparam signed \[\d+:0\] (\w+) = \S+;  // (-?\d+):", gen.files["dsmc.v"]))
    for name in ("K_SP", "K_SI", "K_XR", "K_XP", "K_X1", "K_X2", "K_X3", "SW_CLAMP", "EPS_I_MAX"):
        define = re.search(rf"#define DSMC_{name} .*?(-?\d+)\)*\s*/\*", c).group(1)
        assert params[name] == define, name
    for q, _ in gen.plan.u_terms:
        assert int(params[q.name]) == q.mantissa


@pytest.mark.slow  # co-simulation
@needs_iverilog
@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_cosimulation_is_bit_exact(name):
    """Every output and every state register, every step, on the C's vector set (with its
    init classes and the kind's probes); and the latency every step."""
    gen = generate(Design(), CONFIGS[name])
    res = prove(gen, n=3000)
    assert res.exact and res.n_steps >= 3000 and res.n_fields in (3, 5) and res.n_inits >= 17
    latency = json.loads(gen.files[f"{CONFIGS[name].prefix}_report.json"])["verilog"]["latency_cycles"]
    assert res.summary().endswith(f"bit-exact against the integer reference (Icarus Verilog co-simulation; "
                                  f"{latency} cycles from start to done at every step)")


@needs_iverilog
def test_cosimulation_pid_with_init_clamp():
    """Limits well inside the full scale: init's preset of the integral can pass its bound,
    so the module clamps it, as the C does (S_MAX appears only then)."""
    design = design_from_mapping({"limits": {"u_min": -1.0, "u_max": 1.0}}, "test")
    gen = generate(design, CONFIGS["pid-q15"])
    assert gen.plan.init_clamped and "S_MAX" in gen.files["pid.v"]
    assert "S_MAX" not in generate(Design(), CONFIGS["pid-q15"]).files["pid.v"]
    assert prove(gen, n=3000).exact


@needs_iverilog
def test_verify_dir_detects_the_backend(tmp_path):
    out = tmp_path / "v"
    r = run("--fixed", "q15", "--backend", "verilog", "--out", str(out), "--vectors", "2000")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["dsmc.v", "dsmc_report.json", "dsmc_report.md"]
    assert "q15: 2000 vectors, 17 inits, outputs and 5 state fields bit-exact" in r.stdout
    r = run("verify", str(out), "--vectors", "2000")
    assert r.returncode == 0, r.stderr
    assert "render check" in r.stdout and "5 state fields bit-exact against the integer reference" in r.stdout
    text = (out / "dsmc.v").read_text()
    (out / "dsmc.v").write_text(text.replace("K_X2 = 16'sh0326", "K_X2 = 16'sh0327"))
    r = run("verify", str(out), "--vectors", "2000", "--skip-render-check")
    assert r.returncode == 1 and "dsmc.v (DSMC, q15) differs from the integer reference" in r.stderr


@needs_iverilog
def test_toml_output_backend(tmp_path):
    cfg = tmp_path / "plant.toml"
    cfg.write_text('[output]\nbackend = "verilog"\ncontroller = "pid"\nformat = "q15"\n')
    r = run("--config", str(cfg), "--out", str(tmp_path / "o"), "--vectors", "1000")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "o" / "pid.v").is_file() and not (tmp_path / "o" / "pid.c").exists()


@pytest.mark.parametrize("args, match", [
    (("--float", "f32", "--backend", "verilog"),
     r"--backend verilog: the HDL is the fixed-point step; got --float f32"),
    (("--fixed", "q15", "--backend", "verilog", "--target", "avr"), r"--target: .* with --backend verilog"),
    (("--backend", "vhdl"), r"invalid choice: 'vhdl'"),
])
def test_refused_one_line_exit_2(tmp_path, args, match):
    r = run(*args, "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and re.search(match, r.stderr), r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "o").exists()


def test_verify_refuses_the_c_only_proofs(tmp_path):
    d = write(generate(Design(), CONFIGS["q15"]).files, tmp_path)
    for flag in (["--formal"], ["--target", "avr"], ["--sanitize"]):
        r = run("verify", str(d), *flag)
        assert r.returncode == 2 and f"verify: dsmc.v is a Verilog module; got {flag[0]};" in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1


def test_no_icarus_is_one_line_exit_1(tmp_path):
    r = subprocess.run([sys.executable, "-m", "dsmc_codegen.cli", "--backend", "verilog", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, env={"PATH": str(tmp_path)})
    assert r.returncode == 1 and not (tmp_path / "o").exists(), r.stderr
    assert r.stderr.strip().splitlines() == [r.stderr.strip()] and "iverilog, vvp not found" in r.stderr


def test_refused_from_python():
    with pytest.raises(DsmcError, match=r"--backend: unknown backend; got 'vhdl'; expected one of c, verilog"):
        Options("q15", backend="vhdl")


@pytest.mark.slow
@needs_verilator
@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_lint_clean(tmp_path, name):
    d = write(generate(Design(), CONFIGS[name]).files, tmp_path)
    prefix = CONFIGS[name].prefix
    r = subprocess.run(["verilator", "--lint-only", "-Wall", f"{prefix}.v"], cwd=d, capture_output=True, text=True)
    assert r.returncode == 0 and not r.stderr.strip(), r.stderr


@needs_verilator
def test_lint_check_is_not_vacuous(tmp_path):
    """The lint catches what the backend avoids: an operand left to Verilog's width rules."""
    d = write(generate(Design(), CONFIGS["q15"]).files, tmp_path)
    text = (d / "dsmc.v").read_text()
    (d / "dsmc.v").write_text(text.replace("xm <= a0_nx[15:0];", "xm <= a0_nx;"))
    r = subprocess.run(["verilator", "--lint-only", "-Wall", "dsmc.v"], cwd=d, capture_output=True, text=True)
    assert r.returncode != 0 and "WIDTH" in r.stderr


_PARAM = re.compile(r"^(\s*localparam (?:signed )?\[(\d+):0\] (\w+) = )(\d+)'s?([hd])([0-9a-f]+);", re.M)


def verilog_mutants(text: str) -> list[tuple[str, str]]:
    """(name, mutated text) for every localparam of a module, its value plus one."""
    out = []
    for m in _PARAM.finditer(text):
        width, base = int(m.group(4)), m.group(5)
        value = int(m.group(6), 16 if base == "h" else 10)
        signed = "'s" in m.group(0)
        if signed and value >= 1 << (width - 1):
            value -= 1 << width
        new = lit(value + 1, width) if signed else f"{width}'d{value + 1}"
        out.append((m.group(3), text[:m.start(4)] + new + ";" + text[m.end():]))
    return out


@pytest.mark.slow
@needs_iverilog
@pytest.mark.parametrize("name", ["q15", "q31", "pid-q15"])
def test_every_constant_nudged_is_caught(tmp_path, name):
    """Every localparam of the module plus one (mantissas, bounds, clamps, the output range
    and the cycle of done) makes the co-simulation fail, from the vectors alone."""
    gen = generate(Design(), CONFIGS[name])
    prefix = CONFIGS[name].prefix
    text = gen.files[f"{prefix}.v"]
    muts = verilog_mutants(text)
    assert len(muts) >= {"q15": 12, "q31": 14, "pid-q15": 9}[name], [n for n, _ in muts]
    missed = []
    for mname, mtext in muts:
        d = write({**gen.files, f"{prefix}.v": mtext}, tmp_path / mname)
        for n in (300, 2_000):  # most differ within a few hundred steps; the rest get the whole set
            try:
                verify(d, prefix, n=n, render_check=False)
            except VerificationError:
                break
        else:
            missed.append(mname)
    assert not missed, f"mutants not caught: {missed}"


@needs_iverilog
def test_a_shift_nudged_is_caught(tmp_path):
    gen = generate(Design(), CONFIGS["q15"])
    text = gen.files["dsmc.v"]
    assert text.count(">>> 8)") == 1
    d = write({**gen.files, "dsmc.v": text.replace(">>> 8)", ">>> 9)")}, tmp_path)
    with pytest.raises(VerificationError, match="differs from the integer reference"):
        verify(d, n=2000, render_check=False)


@needs_iverilog
def test_reset_is_init_0_0(tmp_path):
    """rst is checked too: a reset value nudged is caught before any step."""
    gen = generate(Design(), CONFIGS["q15"])
    text = gen.files["dsmc.v"]
    old = "rst_x2_nx = 34'sh000000000;"
    assert old in text
    d = write({**gen.files, "dsmc.v": text.replace(old, "rst_x2_nx = 34'sh000000001;")}, tmp_path)
    with pytest.raises(VerificationError, match=r"rst leaves the state .*'x2': 1.*expected init\(0, 0\)"):
        verify(d, n=100, render_check=False)


@needs_iverilog
def test_u_must_hold_until_done(tmp_path):
    """The testbench checks the handshake, not only the values: a module whose u moves
    while it is busy is caught even though every value after done is right."""
    gen = generate(Design(), CONFIGS["q15"])
    text = gen.files["dsmc.v"]
    old = "                running <= 1'b1;\n"
    assert text.count(old) == 1
    d = write({**gen.files, "dsmc.v": text.replace(old, old + "                u <= ~u;\n")}, tmp_path)
    with pytest.raises(VerificationError, match=r"step 0 took 15 cycles .*u held until done: 0\)"):
        verify(d, n=100, render_check=False)


def test_schedule_respects_operands_and_old_values():
    """The scheduler: a product is read two cycles after its issue, one issue per cycle, an
    operand only once written, and never a register overwritten before an earlier action
    read its old value."""
    acts = [Action("t", "prod_x", mul=("a", "K")),  # issue 0 (a is ready), result in cycle 2
            Action("s", "(prod_x + t)", ("t",), ("b", "K")),  # issue 1, cycle 3 (t readable from 3)
            Action("a", "s", ("s",)),  # cycle 4: a was read at issue 0, s is readable from 4
            Action("v", "prod_x", mul=("a", "K"))]  # a's new value is readable from 5: issue 5
    steps, last = schedule(acts, {"a": 0, "b": 1})
    assert [(s.issue, s.cycle) for s in steps] == [(0, 2), (1, 3), (None, 4), (5, 7)] and last == 7


@pytest.mark.slow
@needs_yosys
def test_q15_fits_one_sb_mac16(tmp_path):
    """The report's claim: the q15 step's one multiplier is one iCE40 SB_MAC16 (16 x 16)."""
    d = write(generate(Design(), CONFIGS["q15"]).files, tmp_path)
    r = subprocess.run(["yosys", "-q", "-p", "read_verilog dsmc.v; synth_ice40 -dsp -top dsmc; tee -o stat.txt stat"],
                       cwd=d, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    stat = (d / "stat.txt").read_text()
    assert re.search(r"SB_MAC16\s+1\n", stat), stat


@pytest.mark.slow
@pytest.mark.skipif(not (have("yosys") and have("nextpnr-ice40")), reason="yosys or nextpnr-ice40 not installed "
                    "(apt-get install yosys nextpnr-ice40 fpga-icestorm)")
def test_q15_places_on_an_up5k_for_microsecond_sampling():
    """bench/fpga_table.py end to end for the default q15: synthesised and placed on an iCE40
    UP5K, one SB_MAC16, and a step (latency / Fmax) well under the microsecond."""
    r = subprocess.run([sys.executable, str(REPO / "bench" / "fpga_table.py"), "--configs", "q15"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    row = [c.strip() for c in r.stdout.strip().splitlines()[-1].strip("|").split("|")]
    latency, luts, macs, fmax, step_ns = int(row[1]), int(row[2]), int(row[4]), float(row[6]), float(row[7])
    assert macs == 1 and luts < 5280 and latency == 15, row  # 5280 LUT4 on an UP5K
    assert fmax > 14.0 and step_ns < 1000.0, row
