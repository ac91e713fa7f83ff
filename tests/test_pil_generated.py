"""The generated step on simulated processors: bit-exact against the integer reference
where int is 16 bits (AVR) and on a Cortex-M0. The full matrix is bench/pil_table.py."""

from __future__ import annotations

import os

import pytest

from dsmc_codegen.errors import VerificationError
from dsmc_codegen.design.model import GAIN_PRESETS, Design
from dsmc_codegen.prove.pil import TARGETS
from dsmc_codegen.prove.on_target import verify_on_target


def _need(target):
    t = TARGETS[target]
    if not t.available():
        if os.environ.get("CI"):
            pytest.fail(f"{target} toolchain missing in CI: {t.missing()}")
        pytest.skip(f"{target} toolchain missing: {t.missing()} (bash .ci/install-pil-toolchains)")


@pytest.mark.parametrize("target", ["avr", "cortex-m0"])
@pytest.mark.parametrize("fmt, gains", [("q15", "dsmc1"), ("q15", "dsmc2"), ("q31", "dsmc1"), ("Q0.7", "dsmc2")])
def test_generated_step_bit_exact_on_target(generate, target, fmt, gains):
    _need(target)
    d = generate(Design(gains=GAIN_PRESETS[gains]), fmt)
    res = verify_on_target(d, target, n=600)
    assert res.exact and res.n_steps >= 590
    assert res.count_median > 0 and res.step_code_bytes and res.state_ram_bytes > 0


def test_float_on_avr_within_tolerance(generate):
    _need("avr")
    res = verify_on_target(generate(Design(), "f32"), "avr", n=300)
    assert not res.exact and res.worst_error <= 1e-2


@pytest.mark.parametrize("target", ["avr", "cortex-m0"])
def test_per_coefficient_grouping_bit_exact_on_target(generate, target):
    """--grouping di (per-coefficient shifts, the other runtime shift path) holds too."""
    _need(target)
    res = verify_on_target(generate(Design(), "q15", grouping="di"), target, n=400)
    assert res.exact


def test_stm8_sdcc_bit_exact_and_slow_steps_still_timed(generate):
    """A second compiler with 16-bit int; a 64-bit step beyond TIM1's 65535 cycles is
    timed again with the timer divided by 256 instead of reported as an overflow."""
    _need("stm8")
    res = verify_on_target(generate(Design(), "q15", target="stm8"), "stm8", n=300)
    assert res.exact and res.count_median < 65535
    slow = verify_on_target(generate(Design(), "q15", acc_bits=64), "stm8", n=6, timeout=300)
    assert slow.exact and slow.count_median is not None and slow.count_median > 65535
    assert slow.count_min % 256 == 0 and "divided by 256" in slow.count_note


def test_float_on_target_is_held_to_the_derived_bound(generate):
    """The target's float is compared with the host's derived per-step bound, not a fixed
    tolerance: a coefficient off by 1e-4 relative is caught on the AVR."""
    _need("avr")
    d = generate(Design(), "f32")
    res = verify_on_target(d, "avr", n=300)
    assert res.worst_error < 1e-4
    c = d / "dsmc.c"
    text = c.read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("#define DSMC_C_D "))
    value = float(line.split()[2].rstrip("f"))
    c.write_text(text.replace(line, f"#define DSMC_C_D {value * (1 + 1e-4)!r}f"))
    with pytest.raises(VerificationError, match=r"avr: dsmc_step \(f32\) disagrees with the reference at step \d+.* exceeds the derived bound"):
        verify_on_target(d, "avr", n=300)


def test_cli_verify_on_target_json_and_errors(generate, tmp_path):
    import json
    import subprocess
    import sys

    from conftest import REPO

    _need("avr")
    d = generate(Design(), "q15")
    env = {**os.environ, "PYTHONPATH": str(REPO)}

    def run(*args):
        return subprocess.run([sys.executable, "-m", "dsmc_codegen.cli", "verify", str(d), *args],
                              capture_output=True, text=True, env=env)

    r = run("--target", "avr", "--vectors", "200", "--json", str(tmp_path / "avr.json"))
    assert r.returncode == 0 and "steps bit-exact" in r.stdout and r.stdout.startswith("avr q15:"), r.stdout + r.stderr
    data = json.loads((tmp_path / "avr.json").read_text())
    assert data["exact"] and 190 <= data["n_steps"] <= 200 and data["count_kind"] == "cycles" and data["stack_bytes"]
    r = run("--target", "pic")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--target: unknown target; got 'pic'" in r.stderr
    assert "Traceback" not in r.stderr


def test_generate_with_target_proves_on_the_simulator(tmp_path):
    """--target avr at generation: the host proof, then the same files on simavr."""
    import subprocess
    import sys

    from conftest import REPO

    _need("avr")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    r = subprocess.run([sys.executable, "-m", "dsmc_codegen.cli", "--target", "avr", "--vectors", "1200",
                        "--out", str(tmp_path / "g")], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    line = next(ln for ln in r.stderr.splitlines() if "proof on avr:" in ln)
    assert "bit-exact" in line and "cycles per step" in line
    assert (tmp_path / "g" / "dsmc.c").is_file()
