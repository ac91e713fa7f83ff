"""First use, round 2 (the remaining points): a coefficient that quantises to nothing is named in
a warning; a reference CSV says its time unit in its header."""

from __future__ import annotations

import warnings

import pytest

from dsmc_codegen.api import Design, DsmcWarning, Options, generate
from dsmc_codegen.sim.trajectories import header_time_unit, load_csv


def test_a_coefficient_quantised_to_nothing_is_named():
    """--T 4 (meant as 4 ms): c_m - c_b and -c_m vanish in q15; at the paper's T nothing does."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        generate(Design(T=4.0), Options("q15"))
    lines = [str(w.message) for w in caught if issubclass(w.category, DsmcWarning)]
    q = [line for line in lines if line.startswith("quantisation: 2 coefficients")]
    assert q and "K_X2 = 2.79e-07 V/um (0 bits)" in q[0] and "K_X3" in q[0], lines
    gen = generate(Design(), Options("q15"))
    assert not [w for w in gen.warnings() if "quantise to 0" in w or "quantises to 0" in w]


@pytest.mark.parametrize("name, scale", [("time_ms", 1e-3), ("t_us", 1e-6), ("time (ms)", 1e-3), ("t [s]", 1.0),
                                         ("time", 1.0), ("Time_MS", 1e-3)])
def test_csv_time_unit_from_the_header(name, scale):
    assert header_time_unit(name) == scale


def test_a_csv_in_milliseconds_is_read_as_such(tmp_path):
    (tmp_path / "r.csv").write_text("time_ms,position_um\n0,0\n100,5\n200,5\n")
    ref = load_csv(tmp_path / "r.csv", 1e-3)
    assert ref.t[-1] == pytest.approx(0.2) and len(ref.t) == 201  # 0.2 s, not 200 s


def test_the_runtime_keeps_to_its_namespace():
    """What the README says: the runtime headers define macros only in DSMC_ (and C++'s
    __STDC_ feature macros nowhere) and functions and types only in dsmc_; a controller's own
    header, with --prefix motor, defines nothing else outside MOTOR_/motor_."""
    import re

    from conftest import REPO
    for name in ("dsmc_runtime.h", "dsmc_fixed.h"):
        text = (REPO / "c_runtime" / name).read_text()
        macros = set(re.findall(r"^\s*#\s*define\s+(\w+)", text, re.M))
        assert macros and all(m.startswith("DSMC_") for m in macros), sorted(m for m in macros if not m.startswith("DSMC_"))
        funcs = set(re.findall(r"^static inline [\w ]+?\b(\w+)\(", text, re.M))
        assert all(f.startswith("dsmc_") for f in funcs), sorted(f for f in funcs if not f.startswith("dsmc_"))
        assert funcs or name == "dsmc_runtime.h"  # the primitives are found
    header = generate(Design(), Options("q15", prefix="motor")).files["motor.h"]
    macros = set(re.findall(r"^\s*#\s*define\s+(\w+)", header, re.M))
    assert all(m.startswith("MOTOR_") for m in macros), sorted(m for m in macros if not m.startswith("MOTOR_"))


def test_a_64_bit_program_names_its_32_bit_alternative():
    """The trade-off of a 64-bit accumulator on a 16-bit word is on the page: the 32-bit
    program's bound and what each costs on the AVR; a 32-bit program says nothing of it."""
    gen = generate(Design(), Options("q15", acc_bits=64))
    line = next(s for s in gen.summary() if s.startswith("64-bit accumulator:"))
    assert "--acc 32 --grouping sig, has 1.06 LSB" in line and "335 cycles a step against 4163" in line
    import json
    assert json.loads(gen.files["dsmc_report.json"])["acc32_alternative"]["grouping"] == "sig"
    assert not any(s.startswith("64-bit accumulator:") for s in generate(Design(), Options("q15")).summary())


@pytest.mark.slow
@pytest.mark.parametrize("kw", [{}, {"format": "q7"}, {"law": "zoh"}, {"law": "zoh", "T": 1e-4},
                                {"controller": "pid"}, {"gains": "dsmc2", "target": "stm8"}])
def test_sdcc_compiles_every_fixed_point_file_without_a_warning(tmp_path, kw):
    """The files an STM8 runs (16-bit words, 32-bit accumulators; q31 compiles clean too, by
    hand, but takes sdcc a minute: 64-bit arithmetic): the sig step, q7, the ZOH law's regimes B
    and A, the PID and grouping wide (DSMC #2's default; the default at fast T). Compiled as
    verify --target stm8 compiles them (sdcc -mstm8 --opt-code-size --std-c99), from its step
    cache: the PIL tests compile the same files (sdcc takes 4-21 s for each), so the designs
    are theirs."""
    from conftest import have, write
    from dsmc_codegen.api import GAIN_PRESETS
    from dsmc_codegen.prove.pil.runner import compile_code
    if not have("sdcc"):
        pytest.skip("sdcc not installed (CI installs it)")
    gains, T = kw.pop("gains", None), kw.pop("T", None)
    design = Design(gains=GAIN_PRESETS[gains]) if gains else Design(T=T) if T else Design()
    options = Options(kw.pop("format", "q15"), **kw)
    files = generate(design, options).files
    if gains == "dsmc2":
        assert '"grouping":"wide"' in files["dsmc.h"]  # the wide step is among them
    d = write(dict(files), tmp_path / "g")
    said = compile_code("stm8", d, options.prefix)
    assert "warning" not in said, said


def test_oscillation_is_told_from_a_settled_run():
    """A swing both ways beyond 5 % of the full scale in the last quarter is an oscillation; a
    steady offset, a decaying swing or noise within the band are not."""
    import numpy as np
    from types import SimpleNamespace

    from dsmc_codegen.sim.study import oscillation
    t = np.arange(4000) * 1e-3
    swing = SimpleNamespace(e=10.0 * np.sin(2 * np.pi * 5 * t))
    assert oscillation(swing, 64.0) == pytest.approx(10.0, rel=1e-3)
    for e in (np.full_like(t, 8.0), 10.0 * np.exp(-5 * t) * np.sin(2 * np.pi * 5 * t), 2.0 * np.sin(2 * np.pi * 50 * t)):
        assert oscillation(SimpleNamespace(e=e), 64.0) is None


@pytest.mark.slow
def test_simulate_marks_and_warns_an_oscillating_loop(tmp_path):
    """simulate --plant zoh at 4 ms: DSMC #2 and the PID oscillate by tens of um (issue 23, point 6):
    the table says so instead of a recovery time, and a warning names each."""
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-m", "dsmc_codegen.cli", "simulate", "--plant", "zoh", "--experiments",
                        "disturbance", "--out", str(tmp_path / "s"), "--no-plots"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    recovery = next(line for line in r.stdout.splitlines() if line.startswith("Recovery time"))
    assert recovery.split()[-3:-1] == ["oscillates", "oscillates"], recovery
    assert "disturbance: the DSMC oscillates on plant zoh" in r.stderr and "the PID oscillates" in r.stderr
