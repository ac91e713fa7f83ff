"""The generated step on simulated processors, every output and every state field after
every init and every step: bit-exact against the integer reference where int is 16 bits
(AVR, STM8) and on a Cortex-M0; float bit-exact against the emulation of its operations
where the float library rounds correctly (AVR, Cortex-M0), and within the per-step bound
of the law from the C's own state where it does not (sdcc on STM8). The full matrix is
bench/pil_table.py."""

from __future__ import annotations

import os
import re

import pytest

from dsmc_codegen.errors import VerificationError
from dsmc_codegen.design.model import GAIN_PRESETS, Design
from dsmc_codegen.prove.pil import TARGETS
from dsmc_codegen.prove.on_target import verify_on_target

pytestmark = pytest.mark.slow  # simulated processors (simavr, qemu, ucsim)

N_INITS = 17  # the first init and the 16 of the vector set (u0 across the range and beyond the limits)
N_INITS_FLOAT = N_INITS + 4  # and the float formats' runs with NaN and +-inf (prove.vectors.nonfinite_runs)
# State fields compared: x2, x3, xd_prev, u_prev, eps_i or eps; and u_frac where the default is
# grouping wide, as for q15 DSMC #2 at 4 ms (sig is at 1.20 LSB there, above the bar of 1.1), or
# else a tail tag: in q15 tag (P_STATE_TAG, in the 2 bytes 2 int32 and 3 int16 leave), in q31
# tag32 (the 4 that 2 int64 and 3 int32 leave), in Q0.7 tag8 (the 1 that 2 int32 and 3 int8 leave).
FIELDS = {("q15", "dsmc1"): 6, ("q15", "dsmc2"): 6, ("q31", "dsmc1"): 6, ("Q0.7", "dsmc2"): 6}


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
    assert res.exact and res.against == "the integer reference" and res.n_steps >= 590
    assert res.n_inits == N_INITS and res.n_fields == FIELDS[fmt, gains]
    assert res.count_median > 0 and res.step_code_bytes and res.state_ram_bytes > 0


@pytest.mark.parametrize("target, bar", [("avr", 340), ("stm8", 1300)])
def test_default_q15_takes_the_8bit_shape_on_8bit_cores(generate, target, bar):
    """The default q15 files, no --target: avr-gcc and sdcc select the 8-bit shape
    (DSMC_8BIT_SHAPE) by themselves; bit-exact in outputs and state, and within the
    issue's bar: on the AVR the expert's step, 440 cycles measured like for like on the
    bench's 1000 vectors (median with the call; the signed shape takes 657 and 1484), which
    avr-gcc's form of the shape beats (335, its multiply-accumulates in MUL asm:
    DSMC_AVR_ASM), held to 340."""
    _need(target)
    res = verify_on_target(generate(Design(), "q15"), target, n=1000)  # bench/pil_table.py's vectors
    assert res.exact and res.n_inits == N_INITS and res.n_fields == 6  # with the tail tag
    assert res.count_kind == "cycles" and res.count_median <= bar, res.count_median


def test_default_q15_in_portable_c_on_avr(generate):
    """DSMC_AVR_ASM 0: avr-gcc compiles the portable C of the multiply-accumulates (libgcc's
    __umulhisi3), the same integers bit for bit in outputs and state; 407 cycles, held to
    412, and the MUL asm's step is faster."""
    _need("avr")
    d = generate(Design(), "q15")
    res = verify_on_target(d, "avr", n=1000, extra_cflags=["-DDSMC_AVR_ASM=0"])
    assert res.exact and res.n_inits == N_INITS and res.n_fields == 6
    assert res.count_median <= 412 and verify_on_target(d, "avr", n=1000).count_median < res.count_median


@pytest.mark.parametrize("target", ["avr", "stm8"])
def test_8bit_shape_forced_by_target_bit_exact(generate, target):
    """--target avr|stm8 writes DSMC_8BIT_SHAPE 1 into the .c; DSMC #2 (other mantissas,
    another sliding shift; its default is grouping wide) holds bit for bit there too."""
    _need(target)
    d = generate(Design(gains=GAIN_PRESETS["dsmc2"]), "q15", target=target)
    assert "#define DSMC_8BIT_SHAPE 1" in (d / "dsmc.c").read_text() and '"grouping":"wide"' in (d / "dsmc.h").read_text()
    res = verify_on_target(d, target, n=600)
    assert res.exact and res.n_inits == N_INITS and res.n_fields == FIELDS["q15", "dsmc2"]


@pytest.mark.parametrize("target, fmt, bits", [("avr", "f32", 32), ("avr", "f64", 32), ("cortex-m0", "f32", 32),
                                               ("cortex-m0", "f64", 64)])
def test_float_bit_exact_against_the_emulation_on_target(generate, target, fmt, bits):
    """avr-libc and libgcc's soft float round correctly: outputs and states equal the
    emulation bit for bit (a double is binary32 on the AVR), and the law holds per step."""
    _need(target)
    res = verify_on_target(generate(Design(), fmt), target, n=300)
    assert res.exact and res.against == f"the emulation of its float operations in binary{bits}"
    assert res.n_inits == N_INITS_FLOAT and res.n_fields == 5
    assert res.unit_roundoff == 2.0 ** -(24 if bits == 32 else 53) and 0.0 < res.worst_ratio <= 1.0
    assert "bit-exact against the emulation" in res.summary()


@pytest.mark.parametrize("target", ["avr", "cortex-m0"])
def test_per_coefficient_grouping_bit_exact_on_target(generate, target):
    """--grouping di (per-coefficient shifts, the other runtime shift path) holds too."""
    _need(target)
    res = verify_on_target(generate(Design(), "q15", grouping="di"), target, n=400)
    assert res.exact and res.n_fields == 6


def test_a_bound_only_the_state_reveals_is_caught_on_avr(generate):
    """The anti-windup bound of eps_i one LSB wider: every output stays the same, eps_i
    does not once the pushes against the limits reach it (n=1000 does; 600 does not)."""
    _need("avr")
    d = generate(Design(), "q15")
    c = d / "dsmc.c"
    text, k = re.subn(r"(#define DSMC_EPS_I_MAX \(\(int32_t\)INT32_C\()(\d+)",
                      lambda m: m.group(1) + str(int(m.group(2)) + 1), c.read_text())
    assert k == 1
    c.write_text(text)
    with pytest.raises(VerificationError, match=r"^avr: dsmc_step \(q15\) differs from the integer reference at "
                                                r"step \d+: x_meas=-?\d+, x_ref=-?\d+; state eps_i: C gave "
                                                r"-?94812161, reference -?94812160 \("):
        verify_on_target(d, "avr", n=1000)


def test_stm8_sdcc_bit_exact_and_slow_steps_still_timed(generate):
    """A second compiler with 16-bit int and a big-endian core; a 64-bit step beyond TIM1's
    65535 cycles is timed again with the timer divided by 256 instead of reported as an
    overflow. (The default files, as the shape test's: sdcc takes 8 s to compile them once.)"""
    _need("stm8")
    res = verify_on_target(generate(Design(), "q15"), "stm8", n=300)
    assert res.exact and res.n_fields == 6 and res.n_inits == N_INITS and res.count_median < 65535
    slow = verify_on_target(generate(Design(), "q15", acc_bits=64), "stm8", n=6, timeout=300)
    assert slow.exact and slow.count_median is not None and slow.count_median > 65535
    assert slow.count_min % 256 == 0 and "divided by 256" in slow.count_note


def test_stm8_float_within_the_per_step_bound_from_its_own_state(generate):
    """sdcc's float library does not round correctly (its + and - chop), so the STM8 float
    is held to the law from its own state every step with 1 ulp per operation; a
    coefficient off by 1e-4 relative still exceeds that bound."""
    _need("stm8")
    d = generate(Design(), "f32")
    res = verify_on_target(d, "stm8", n=300)
    assert not res.exact and res.against == "" and res.n_differ > 0 and res.n_inits == N_INITS_FLOAT
    assert res.unit_roundoff == 2.0**-23 and 0.0 < res.worst_ratio <= 0.5
    assert "own state" in res.summary()
    c = d / "dsmc.c"
    text = c.read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("#define DSMC_C_D "))
    value = float(line.split()[2].rstrip("f"))
    c.write_text(text.replace(line, f"#define DSMC_C_D {value * (1 + 1e-4)!r}f"))
    with pytest.raises(VerificationError, match=r"stm8: dsmc_step \(f32\) disagrees with the reference at step \d+.* "
                                                r"exceeds the derived bound"):
        verify_on_target(d, "stm8", n=300)


@pytest.mark.parametrize("controller, fmt", [("dsmc", "f64"), ("pid", "f32")])
def test_stm8_float_holds_on_non_finite_inputs(generate, controller, fmt):
    """sdcc's float library takes NaN and inf bits as huge numbers; the float files test
    the inputs' exponent bits under __SDCC, so the non-finite runs are in the STM8 proof
    too (every held step: state bits unchanged, the output the last one). Without those
    blocks the same files on the same simulator fail it."""
    _need("stm8")
    d = generate(Design(), fmt, controller=controller)
    res = verify_on_target(d, "stm8", n=300)
    assert res.n_inits == N_INITS_FLOAT and not res.exact and res.worst_ratio <= 0.5
    c = next(d.glob("*.c"))
    text = c.read_text()
    assert text.count("#if defined(__SDCC)") == 3
    ieee = re.sub(r"#if defined\(__SDCC\)\n(?:(?!#else|#endif).)*?#else\n(.*?)#endif\n", r"\1", text, flags=re.S)
    c.write_text(re.sub(r"#if defined\(__SDCC\)\n.*?#endif\n", "", ieee, flags=re.S))  # the file as it was
    with pytest.raises(VerificationError, match=r"stm8: \w+_step \(f\d\d\) (does not hold at step \d+|disagrees)"):
        verify_on_target(d, "stm8", n=300)


def test_float_coefficient_off_by_1e6_is_caught_on_avr(generate):
    """Bit for bit: a coefficient one part in 1e6 off (a few ulps of binary32) is a difference."""
    _need("avr")
    d = generate(Design(), "f32")
    c = d / "dsmc.c"
    text = c.read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("#define DSMC_C_D "))
    value = float(line.split()[2].rstrip("f"))
    c.write_text(text.replace(line, f"#define DSMC_C_D {value * (1 + 1e-6)!r}f"))
    with pytest.raises(VerificationError, match=r"avr: dsmc_step \(f32\) differs from the reference \(the emulation "
                                                r"of its float operations in binary32\) at step \d+: .*; output: "):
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

    r = run("--target", "avr", "--vectors", "300", "--json", str(tmp_path / "avr.json"))
    assert r.returncode == 0 and r.stdout.startswith("avr q15:"), r.stdout + r.stderr
    assert "outputs and 6 state fields bit-exact against the integer reference" in r.stdout
    data = json.loads((tmp_path / "avr.json").read_text())
    assert data["exact"] and 290 <= data["n_steps"] <= 300 and data["count_kind"] == "cycles" and data["stack_bytes"]
    assert data["n_inits"] == N_INITS and data["n_fields"] == 6 and data["against"] == "the integer reference"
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
    line = next(ln for ln in r.stdout.splitlines() if "proof on avr:" in ln)
    assert "bit-exact against the integer reference" in line and "state fields" in line and "cycles per step" in line
    assert (tmp_path / "g" / "dsmc.c").is_file()
