"""--target profiles: what they change in the generated files, and what they advise."""

from __future__ import annotations

import json

import pytest

from dsmc_codegen.api import Options, emit
from dsmc_codegen.fixed.formats import parse_format
from dsmc_codegen.prove.build import check_strict
from dsmc_codegen.prove.on_target import verify_on_target
from dsmc_codegen.prove.pil import TARGETS
from dsmc_codegen.errors import DsmcError
from dsmc_codegen.design.model import Design
from dsmc_codegen.design.profiles import MEASURED, PROFILES, advice, profile
from dsmc_codegen.verify import verify

from conftest import have


def test_unknown_target_is_refused_with_the_choices():
    with pytest.raises(DsmcError, match=r"--target: unknown target; got 'pic'; expected one of host, avr, stm8"):
        profile("pic")


@pytest.mark.parametrize("target", ["avr", "stm8"])
def test_cores_without_a_barrel_shifter_get_the_word_shift_path(generate, target):
    d = generate(Design(), "q15", target=target)
    c = (d / "dsmc.c").read_text()
    assert "#define DSMC_SHIFT_BY_WORDS 1" in c and c.index("DSMC_SHIFT_BY_WORDS") < c.index('"dsmc_fixed.h"')
    assert verify(d, n=4000).exact  # the host then runs the word path too, bit-exact
    data = json.loads((d / "dsmc_report.json").read_text())
    assert data["target"]["name"] == target and any("no barrel shifter" in a for a in data["target"]["advice"])


def test_32_bit_cores_keep_the_plain_shifts(generate):
    d = generate(Design(), "q15", target="cortex-m0")
    assert "DSMC_SHIFT_BY_WORDS" not in (d / "dsmc.c").read_text()


def test_cortex_m4f_report_says_f32_is_faster(generate):
    d = generate(Design(), "q15", target="cortex-m4f")
    md = (d / "dsmc_report.md").read_text()
    assert "## Target: cortex-m4f" in md and "f32 is the faster choice" in md
    assert MEASURED["cortex-m4f"][("f32", None)] < MEASURED["cortex-m4f"][("q15", 32)]


def test_64_bit_accumulator_on_8_bit_core_is_flagged(generate):
    lines = advice(PROFILES["avr"], "q15", 64)
    assert any("64-bit library helpers" in a and "keep --acc 32" in a for a in lines)
    assert any("q15/acc32 is the faster choice" in a for a in lines)
    assert not any("64-bit" in a for a in advice(PROFILES["avr"], "q15", 32))


def test_the_target_is_recorded_for_verify(generate):
    d = generate(Design(), "q15", target="avr")
    assert '"target":"avr"' in (d / "dsmc.h").read_text()
    assert verify(d, n=2000).exact


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_target_files_are_warning_free(generate, cc):
    if not have(cc):
        pytest.skip(f"{cc} not installed (CI installs it)")
    d = generate(Design(), "q15", target="avr")
    check_strict(d / "dsmc.c", d, cc=cc, extra=("-ffreestanding",))


def test_every_measured_target_has_a_profile():
    assert set(MEASURED) <= set(PROFILES)
    for name, m in MEASURED.items():
        assert ("q15", 32) in m, name


@pytest.mark.slow
@pytest.mark.parametrize("target", ["avr", "cortex-m0"])
def test_the_quoted_figures_are_measured(tmp_path, target):
    """The figure --target advice quotes for the default q15 step is within 5 % of a fresh
    measurement on the simulated processor (the stale 658 AVR cycles would fail)."""
    if not TARGETS[target].available():
        pytest.skip(f"{target} toolchain missing (bash .ci/install-pil-toolchains)")
    for name, text in emit(Design(), Options(parse_format("q15"), acc_bits=32)).items():
        (tmp_path / name).write_text(text)
    got = verify_on_target(tmp_path, target, "dsmc", n=1000).count_median
    quoted = MEASURED[target][("q15", 32)]
    assert abs(got - quoted) <= 0.05 * quoted, (target, got, quoted)
    assert f"{quoted} " in " ".join(advice(PROFILES[target], "q15", 32))
