"""The default fixed-point program meets the accuracy bar where the format can; a forced
program that does not, and a coarse format, warn in one line; an implausible design is refused
unless --accept-inaccurate."""

from __future__ import annotations

import json

import pytest

from dsmc_codegen.cli.main import main
from dsmc_codegen.controllers.dsmc import plan as P
from dsmc_codegen.controllers.dsmc.plan import bound_lsb, meets_bar, plan_fixed
from dsmc_codegen.design.model import Design
from dsmc_codegen.fixed.formats import parse_fixed
from dsmc_codegen.prove.verify import verify

Q15 = parse_fixed("q15")


@pytest.mark.parametrize("T, program", [
    (4e-3, ("sig", 32)),  # the paper point: sig at 1.06 LSB, files unchanged (tests/test_golden.py)
    (1e-2, ("wide", 32)),  # sig 1.21 LSB, above the bar of 1.1; wide 0.52
    (1e-3, ("wide", 32)),  # sig 1.12; wide 0.51
    (2e-4, ("wide", 32)),  # sig 8.47 LSB, wide 0.52 (di 3.58; before wide, the default took --acc 64)
    (1e-4, ("wide", 32)),  # sig 23.4 LSB: the case; wide 0.52
    (2e-5, ("wide", 32)),  # wide 0.81
])
def test_default_is_the_cheapest_program_within_the_bar(T, program):
    p = plan_fixed(Design(T=T), Q15)
    assert (p.grouping, p.acc_bits) == program and meets_bar(p)
    for acc, groupings in P.program_tiers(Q15, None):  # every program of a cheaper tier misses the bar
        if acc == p.acc_bits and p.grouping in groupings:
            break
        for g in groupings:
            assert not meets_bar(plan_fixed(Design(T=T), Q15, acc_bits=acc, grouping=g))


def test_the_bar_is_what_picks(monkeypatch):
    """Nudge the bar below the paper point's 0.56 LSB of arithmetic: sig/32 no longer qualifies."""
    assert plan_fixed(Design(), Q15).grouping == "sig"
    monkeypatch.setattr(P, "ARITHMETIC_BAR_LSB", 0.55)
    assert plan_fixed(Design(), Q15).grouping != "sig"


def test_with_acc_32_the_best_32_bit_program():
    p = plan_fixed(Design(T=1e-4), Q15, acc_bits=32)
    assert (p.grouping, p.acc_bits) == ("wide", 32) and bound_lsb(p) == pytest.approx(0.52, abs=0.01)


def test_fast_default_is_recorded_and_verified(generate):
    d = generate(Design(T=1e-4), "q15")
    assert '"acc":32' in (d / "dsmc.h").read_text() and '"grouping":"wide"' in (d / "dsmc.h").read_text()
    assert verify(d, n=2000).exact


def test_forced_program_warns_with_the_bound_and_the_fix(tmp_path, capsys):
    assert main(["--T", "1e-4", "--acc", "32", "--grouping", "sig", "--out", str(tmp_path), "--no-verify"]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if "accuracy" in line]
    assert len(err) == 1
    assert "q15 sig/acc32 has a per-step bound of 23.4 output LSB (0.00714 V)" in err[0]
    assert "hint: --acc 32 --grouping wide gives 0.52 LSB" in err[0]
    r = json.loads((tmp_path / "dsmc_report.json").read_text())
    assert any(w.startswith("accuracy: q15 sig/acc32") for w in r["warnings"])
    assert "accuracy: q15 sig/acc32" in (tmp_path / "dsmc_report.md").read_text().split("## Signals")[0]


@pytest.mark.parametrize("fmt, band", [("q7", "31.1 um, 49%"), ("Q3.4", "248 um, 388%")])
def test_coarse_format_warns_of_its_band(tmp_path, capsys, fmt, band):
    assert main(["--fixed", fmt, "--out", str(tmp_path), "--no-verify"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "quasi-sliding band is " + band in err[0] and "--fixed q15" in err[0]


def test_q15_has_no_band_warning(tmp_path, capsys):
    assert main(["--T", "2e-5", "--out", str(tmp_path), "--no-verify"]) == 0
    assert "quasi-sliding" not in capsys.readouterr().err


def test_implausible_design_is_refused_unless_forced(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["--T", "1e-5", "--acc", "32", "--out", str(out), "--no-verify"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("dsmc-codegen: error: plausibility: q15 di/acc32")
    assert "0.931 V" in err[0] and "4.7%" in err[0] and "--accept-inaccurate" in err[0]
    assert not out.exists()
    assert main(["--T", "1e-5", "--acc", "32", "--accept-inaccurate", "--out", str(out), "--no-verify"]) == 0
    err = capsys.readouterr().err
    assert "warning: plausibility:" in err and "written because of --accept-inaccurate" in err
    assert (out / "dsmc.c").exists()


def test_plausibility_threshold(monkeypatch, tmp_path, capsys):
    """Nudge the threshold above 4.7 %: the same design is written (with its accuracy warning)."""
    from dsmc_codegen.controllers import base
    monkeypatch.setattr(base, "IMPLAUSIBLE_FRACTION", 0.05)
    assert main(["--T", "1e-5", "--acc", "32", "--out", str(tmp_path), "--no-verify"]) == 0
    assert "warning: accuracy" in capsys.readouterr().err
