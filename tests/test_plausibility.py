"""Plausibility (issue 15, item 9) everywhere it applies: one decision
(``Generated.plausibility``, the threshold ``controllers.base.IMPLAUSIBLE_FRACTION``) for
the CLI and the Python API, and for the PID's fixed point as for the DSMC's, from a
per-step bound of the PID's plan (``controllers.pid.fixed.step_error_bound``) that is
checked here against the float64 law from the same state."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import dsmc_codegen as dc
from dsmc_codegen.cli.main import main
from dsmc_codegen.controllers import base
from dsmc_codegen.controllers.generate import generate as plain_generate
from dsmc_codegen.controllers.options import Options
from dsmc_codegen.controllers.pid.fixed import PidFixedReference, step_error_bound, step_error_terms
from dsmc_codegen.controllers.pid.reference import PidReference, PidState
from dsmc_codegen.design.model import Design, Limits
from dsmc_codegen.errors import DsmcError
from dsmc_codegen.fixed.io import to_words
from dsmc_codegen.prove.vectors import proof_vectors

NARROW = Design(limits=Limits(-5.0, 5.0))  # Q3.4's PID: a bound of 0.313 V, 3.1 % of 10 V
REFUSED = r"^plausibility: the PID in Q3\.4/acc32 has a per-step bound of 0\.313 V \(1 output LSB\), 3\.1% of the " \
          r"output range u_max - u_min = 10 V; got that design; expected at most 2%\. hint: --accept-inaccurate"


def _worst(plan, n=3000) -> float:
    """max over the proof vectors of |u_fixed - u_law| (V), the law (float64) started every
    step from the fixed step's own state in physical units."""
    d = plan.design
    fx = PidFixedReference(plan)
    law = PidReference(d)
    vs = to_words(d, plan.fmt, proof_vectors(d, plan.fmt, n=n))
    worst = 0.0
    for a, b, x0, u0 in vs.runs():
        fx.init(int(x0), int(u0))
        for xm, xr in zip(vs.x_meas[a:b].tolist(), vs.x_ref[a:b].tolist()):
            xl = plan.x_lsb
            law.state = PidState(fx.S * xl, fx.e_prev * xl, fx.xd_prev * xl, 0.0)
            want = law.step(xm * xl, xr * xl)
            worst = max(worst, abs(fx.step(xm, xr) * plan.u_lsb - want))
    return worst


CASES = [("q15", "nearest", Design()), ("q15", "floor", Design()), ("q7", "nearest", Design()),
         ("q7", "floor", NARROW), ("Q3.4", "nearest", NARROW), ("Q2.5", "floor", Design()), ("q31", "nearest", Design()),
         ("q15", "nearest", Design(limits=Limits(-2.0001, 2.0001)))]


def _plan(fmt, rounding, design):
    return plain_generate(design, Options(fmt, "pid", rounding=rounding)).plan


@pytest.mark.parametrize("fmt, rounding, design", CASES)
def test_pid_step_error_bound_holds_from_the_same_state(fmt, rounding, design):
    p = _plan(fmt, rounding, design)
    assert _worst(p) <= step_error_bound(p)


def test_every_part_of_the_pid_bound_is_needed():
    """The mutants of the bound: without any one of its large parts (what the output can
    reach against the limits, the output's rounding, the integral's term), some case of
    the set above leaves it. (K_P's and K_D's parts, 15-bit mantissas with small inputs,
    are at most 3 % of any bound here: too small to show alone; they are derived as K_I's.)"""
    runs = [(step_error_terms(p), _worst(p)) for p in (_plan(*c) for c in CASES)]
    assert all(max(t["K_P"], t["K_D"]) <= 0.03 * sum(t.values()) for t, _ in runs)
    for part in ("limits", "output", "K_I"):
        assert any(w > sum(t.values()) - t[part] for t, w in runs), part


def test_the_api_refuses_an_implausible_pid_as_the_cli_does(tmp_path, capsys):
    with pytest.raises(DsmcError, match=REFUSED):
        dc.generate(NARROW, format="Q3.4", controller="pid")
    gen = dc.generate(NARROW, format="Q3.4", controller="pid", accept_inaccurate=True)
    assert gen.options.accept_inaccurate and "pid.c" in gen
    assert gen.plausibility()[0].endswith("written because of --accept-inaccurate [plausibility-accepted]")
    # the lower-level generate does not decide; write does, for a Generated
    raw = plain_generate(NARROW, Options("Q3.4", "pid"))
    with pytest.raises(DsmcError, match=REFUSED):
        dc.write(raw, tmp_path / "w")
    assert not (tmp_path / "w").exists()
    assert {p.name for p in dc.write(gen, tmp_path / "ok")} >= {"pid.c", "pid.h"}
    # the CLI: the same line, exit 2, nothing written; written with --accept-inaccurate
    flags = ["--controller", "pid", "--fixed", "Q3.4", "--u-min", "-5", "--u-max", "5", "--no-verify"]
    assert main([*flags, "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0] == f"dsmc-codegen: error: {raw.implausible()}"
    assert not (tmp_path / "c").exists()
    assert main([*flags, "--accept-inaccurate", "--out", str(tmp_path / "c")]) == 0
    assert "written because of --accept-inaccurate" in capsys.readouterr().err


def test_the_api_refuses_an_implausible_dsmc_with_the_cli_s_line(tmp_path, capsys):
    with pytest.raises(DsmcError, match=r"^plausibility: q15 di/acc32 .* 0\.931 V .*--accept-inaccurate") as e:
        dc.generate(Design(T=1e-5), acc_bits=32)
    assert main(["--T", "1e-5", "--acc", "32", "--no-verify", "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()
    assert capsys.readouterr().err.strip() == f"dsmc-codegen: error: {e.value}"
    assert len(dc.generate(Design(T=1e-5), acc_bits=32, accept_inaccurate=True)) > 0
    assert len(dc.generate(Design(T=1e-5), Options(accept_inaccurate=True), acc_bits=32)) > 0


def test_the_pid_threshold_is_the_shared_one(monkeypatch):
    """Nudged above the 3.1 % of this design, the same PID is written; at 2 % it is not."""
    assert plain_generate(NARROW, Options("Q3.4", "pid")).implausible() is not None
    monkeypatch.setattr(base, "IMPLAUSIBLE_FRACTION", 0.032)
    assert plain_generate(NARROW, Options("Q3.4", "pid")).implausible() is None
    assert len(dc.generate(NARROW, format="Q3.4", controller="pid")) > 0
    monkeypatch.setattr(base, "IMPLAUSIBLE_FRACTION", 0.030)
    with pytest.raises(DsmcError, match="plausibility"):
        dc.generate(NARROW, format="Q3.4", controller="pid")


@pytest.mark.parametrize("bad", ["yes", 1, None, 0.0])
def test_accept_inaccurate_must_be_a_bool(bad):
    with pytest.raises(DsmcError, match=r"^accept_inaccurate: not a bool; got .*; expected True or False$"):
        Options(accept_inaccurate=bad)


def test_float_files_are_never_implausible():
    assert dc.generate(Design(T=1e-5), format="f32").plausibility() == []
