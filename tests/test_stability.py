"""The loop on the real plant (design/stability.py and the kinds' hook): the paper's plant pins
which designs warn, the linearisation is checked against numbers derived by hand, and the
warning line reaches the console and the top of the report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dsmc_codegen.cli.main import main
from dsmc_codegen.controllers.registry import kind
from dsmc_codegen.design import stability
from dsmc_codegen.design.discretise import discretise, euler_loop_model
from dsmc_codegen.design.model import GAIN_PRESETS, PID_PRESETS, Design

DSMC, PID = kind("dsmc"), kind("pid")


def dsmc(gains: str, T: float) -> Design:
    return Design(T=T, gains=GAIN_PRESETS[gains])


@pytest.mark.parametrize("gains, T, warns", [
    ("dsmc2", 4e-3, True),  # pole at -1.357 on the ZOH model
    ("dsmc1", 1e-3, True),  # |z| 1.26
    ("dsmc1", 1e-4, True),  # |z| 1.14, and a limit cycle between -10 and +10 V
    ("dsmc1", 4e-3, False),  # stable; overshoots 77 %, which is reported, not warned
])
def test_paper_plant_warns_where_the_loop_fails(gains, T, warns):
    a = DSMC.closed_loop(dsmc(gains, T))
    assert (a.warning("the DSMC") is not None) is warns
    assert a.be.radius < 1.0 + stability.RADIUS_TOL  # on the model it is built on, every one is stable


def test_numbers_of_the_paper_point():
    """Derived by hand: on (5) the loop is dead-beat but for the sliding dynamics, whose poles
    are lambda_p/lambda_a (s = 0 -> e decays) and 1 - lambda_a lambda_s/(kbar phi) (s inside
    the boundary layer); on ZOH DSMC #1 lands 1.770x too far in the first sample."""
    d = dsmc("dsmc1", 4e-3)
    g, dm = d.gains, discretise(d)
    a = DSMC.closed_loop(d)
    be = sorted(abs(p) for p in a.be.poles)
    assert be[-1] == pytest.approx(1 - g.lambda_a * g.lambda_s / (dm.kbar * g.phi), abs=1e-4)
    assert be[-2] == pytest.approx(g.lambda_p / g.lambda_a, abs=1e-4)
    assert max(be[:-2]) < 1e-4  # a multiple pole at 0, scattered by LAPACK
    assert a.zoh.radius == pytest.approx(be[-1], abs=1e-4)
    pair = [p for p in a.zoh.poles if p.imag > 0]
    assert pair and pair[0] == pytest.approx(-0.7824 + 0.2463j, abs=1e-4)
    assert a.step.overshoot_pct == pytest.approx(77.0, abs=0.5) and not a.step.limit_cycle
    assert a.step.step_um == 20.0 and a.step.settling_s == pytest.approx(0.052, abs=0.005)
    two = DSMC.closed_loop(dsmc("dsmc2", 4e-3))
    assert two.zoh.poles[0] == pytest.approx(-1.3566, abs=1e-4) and two.unstable and two.chatters


def test_the_warning_comes_from_the_zoh_model(monkeypatch):
    """Nudge the check: analysed on (5) in place of the ZOH model, DSMC #2 passes -- so the ZOH
    model is what catches it; and the limit-cycle test alone catches DSMC #1 at 20 us."""
    monkeypatch.setattr(stability, "zoh_loop_model", euler_loop_model)
    assert DSMC.closed_loop(dsmc("dsmc2", 4e-3)).warning("x") is None
    monkeypatch.undo()
    fast = DSMC.closed_loop(dsmc("dsmc1", 2e-5))
    assert fast.chatters and fast.step.u_tail == (-10.0, 10.0)
    assert 19.0 < fast.step.x_tail[0] < fast.step.x_tail[1] < 20.0  # the 19.3 .. 19.8 um
    monkeypatch.setattr(stability, "RADIUS_TOL", 1.0)  # unstable no longer counts: the cycle still warns
    assert "limit cycle" in DSMC.closed_loop(dsmc("dsmc1", 2e-5)).warning("x")


def test_pid_is_checked_the_same_way():
    a = PID.closed_loop(Design(pid=PID_PRESETS["pid1"]))
    assert a.zoh.poles[0] == pytest.approx(-1.1783, abs=1e-4)  # bench/investigate_closed_loop.py
    assert "PID" in PID.warnings(Design(), None, None, {})[0]
    assert PID.closed_loop(Design(T=1e-2, pid=PID_PRESETS["pid1"])).warning("x") is None


def test_the_analysis_is_cheap():
    import time
    t = time.perf_counter()
    DSMC.closed_loop(dsmc("dsmc1", 2e-5))  # the longest run: 5000 samples
    assert time.perf_counter() - t < 0.5


def test_generate_warns_in_one_line_and_writes(tmp_path, capsys):
    assert main(["--gains", "dsmc2", "--out", str(tmp_path), "--no-verify"]) == 0
    err = capsys.readouterr().err.splitlines()
    stab = [line for line in err if "stability" in line]
    assert len(stab) == 1 and stab[0].startswith("dsmc-codegen: warning: stability: the DSMC")
    assert "-1.357" in stab[0] and "hint:" in stab[0]
    report = (tmp_path / "dsmc_report.md").read_text()
    top = report.split("## Signals")[0]
    assert "## Warnings" in top and stab[0].split("warning: ", 1)[1] in top
    assert json.loads((tmp_path / "dsmc_report.json").read_text())["stability"]["unstable_on_zoh"] is True


def test_the_paper_point_is_quiet_and_reports_its_poles(tmp_path, capsys):
    assert main(["--out", str(tmp_path), "--no-verify"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    assert "closed loop on the ZOH model of (2): |z|max 0.9995" in out and "overshoot 77 %" in out
    assert "## Warnings" not in (tmp_path / "dsmc_report.md").read_text()
    assert "## Stability on the plant" in (tmp_path / "dsmc_report.md").read_text()


@pytest.mark.parametrize("args", [["--float", "f32"], ["--controller", "pid"], ["--controller", "pid", "--float",
                                                                                 "f64"]])
def test_float_and_pid_files_warn_too(tmp_path, capsys, args):
    gains = [] if "pid" in args else ["--gains", "dsmc2"]
    assert main([*args, *gains, "--out", str(tmp_path), "--no-verify"]) == 0
    out, err = capsys.readouterr()
    assert err.count("warning: stability") == 1 and "UNSTABLE" in out


def test_loop_matrix_is_exact_for_a_linear_law():
    """A static gain u = -c x_meas on a plant: the loop's one-sample matrix is A - B c C."""
    A, B = np.array([[0.5, 0.1], [0.0, 0.2]]), np.array([1.0, 0.5])
    M = stability.loop_matrix(A, B, lambda z, y: (-0.3 * y, z), 0, 1e-3)
    np.testing.assert_allclose(M, A - 0.3 * np.outer(B, [1.0, 0.0]), rtol=1e-12)
