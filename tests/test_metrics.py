"""Metrics (dsmc_codegen.sim.metrics) on synthetic signals with known answers, and the
reference trajectories and CSV loader (dsmc_codegen.sim.trajectories)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dsmc_codegen.sim import metrics as M
from dsmc_codegen.errors import DsmcError
from dsmc_codegen.sim.trajectories import arbitrary_motion, load_csv, setpoint_step, sinusoid

T = 0.004
t = np.arange(1001) * T  # 0..4 s


# ----------------------------------------------------------------------------- settling

def test_settling_time_first_order():
    tau = 0.05
    x = np.where(t >= 1.0, 20.0 * (1 - np.exp(-(t - 1.0) / tau)), 0.0)
    ts = M.settling_time(t, x, t_step=1.0, x_start=0.0, x_final=20.0)
    # exact: tau ln 20 = 0.1498 s, rounded up to the sample grid
    assert ts == pytest.approx(math.ceil(tau * math.log(20) / T) * T, abs=1e-12)


def test_settling_time_counts_the_last_exit_and_inf():
    x = np.where(t >= 1.0, 20.0, 0.0)
    x[(t > 1.5) & (t < 1.6)] = 18.0  # leaves the 5 % band (19..21) until 1.6 s
    assert M.settling_time(t, x, t_step=1.0, x_start=0.0, x_final=20.0) == pytest.approx(0.6, abs=1e-9)
    x[-1] = 25.0
    assert M.settling_time(t, x, t_step=1.0, x_start=0.0, x_final=20.0) == math.inf
    # negative steps too
    y = np.where(t >= 1.0, -10.0, 0.0)
    assert M.settling_time(t, y, t_step=1.0, x_start=0.0, x_final=-10.0) == 0.0


def test_overshoot():
    x = np.where(t >= 1.0, 20.0, 0.0)
    x[300] = 35.0
    assert M.overshoot_pct(x, x_start=0.0, x_final=20.0) == pytest.approx(75.0)
    assert M.overshoot_pct(-x, x_start=0.0, x_final=-20.0) == pytest.approx(75.0)


# ----------------------------------------------------------------------------- RMSE, MAXE%, RMSE%

def test_rmse_and_steady_state_window():
    e = np.where(t >= 3.0, 0.1, 5.0)
    assert M.steady_state_rmse(t, e) == pytest.approx(0.1)
    e2 = 0.3 * np.sin(2 * math.pi * 5 * t)
    assert M.rmse(t, e2, (2.0, 4.0)) == pytest.approx(0.3 / math.sqrt(2), rel=2e-3)


def test_maxe_and_rmse_pct_eq32_eq33():
    xd = 4.0 * np.sin(2 * math.pi * 1.25 * t)  # range 8 um over any full cycle
    e = 0.118 * np.sin(2 * math.pi * 1.25 * t + 1.0)
    w = (2.4, 3.2)
    m = (t >= 2.4 - 1e-12) & (t <= 3.2 + 1e-12)
    rng = xd[m].max() - xd[m].min()
    assert M.maxe_pct(t, e, xd, w) == pytest.approx(100 * np.abs(e[m]).max() / rng)
    assert M.maxe_pct(t, e, xd, w) == pytest.approx(100 * 0.118 / 8.0, rel=2e-3)  # paper: 1.48 %
    assert M.rmse_pct(t, e, xd, w) == pytest.approx(100 * 0.118 / math.sqrt(2) / 8.0, rel=5e-3)
    with pytest.raises(DsmcError, match=r"metrics\.maxe_pct \(MAXE %, eq\. 32\): the reference does not move "
                       r"in the window 2\.4-3\.2 s; got xd = 0 um throughout"):
        M.maxe_pct(t, e, np.zeros_like(t), w)
    with pytest.raises(DsmcError, match=r"metrics\.rmse_pct \(RMSE %, eq\. 33\): .* window 1-2 s; got xd = 3 um"):
        M.rmse_pct(t, e, np.full_like(t, 3.0), (1.0, 2.0))
    with pytest.raises(DsmcError, match="holds no samples"):
        M.rmse_pct(t, e, xd, (5.0, 6.0))


def test_improvement_pct_reproduces_table1():
    assert M.improvement_pct(0.095, 0.048) == pytest.approx(49.5, abs=0.05)
    assert M.improvement_pct(7.26, 1.48) == pytest.approx(79.6, abs=0.05)
    assert M.improvement_pct(27.67, 4.75) == pytest.approx(82.8, abs=0.05)  # "83 %"


# ----------------------------------------------------------------------------- disturbance

def test_disturbance_response_known_answer():
    e = 0.1 * np.sin(2 * math.pi * 1.25 * t)
    td = 1.7
    bump = np.where(t >= td, 5.0 * np.exp(-(t - td) / 0.05), 0.0)
    e_tot = e + bump
    emax, tr, band = M.disturbance_response(t, e_tot, t_d=td)
    assert band == pytest.approx(1.1 * np.abs(e[(t >= td - 0.8) & (t < td)]).max())
    assert emax == pytest.approx(np.abs(e_tot[t >= td]).max())
    # the bump falls under band - |e| at worst when 5 exp(-t/0.05) <= 0.11 - 0.1 -> t <= 0.05 ln 500
    assert 0.1 < tr <= 0.05 * math.log(5.0 / 0.01) + T
    # recomputing with the explicit band gives the same
    assert M.disturbance_response(t, e_tot, t_d=td, band=band)[1] == tr
    # never recovering -> inf
    assert M.disturbance_response(t, e + np.where(t >= td, 1.0, 0.0), t_d=td)[1] == math.inf


def test_metrics_reject_mismatched_arrays():
    with pytest.raises(DsmcError, match="equal length"):
        M.rmse(t, t[:-1], (0, 1))


# ----------------------------------------------------------------------------- trajectories

def test_paper_trajectories():
    sp = setpoint_step(T)
    assert len(sp) == 1001 and sp.t[-1] == pytest.approx(4.0)
    assert sp.x[sp.t < 1.0 - 1e-9].max() == 0.0 and sp.x[sp.t >= 1.0 - 1e-9].min() == 20.0
    sn = sinusoid(T)
    assert sn.x.max() == pytest.approx(4.0) and sn.x.min() == pytest.approx(-4.0)
    assert np.all(sn.x[sn.t <= 0.8] == 0.0)
    # one period is 0.8 s: the 2.4-3.2 s window holds exactly one cycle
    assert sn.x[int(round(2.4 / T))] == pytest.approx(0.0, abs=1e-9)
    ar = arbitrary_motion(T)
    assert np.all(ar.x[ar.t <= 1.0] == 0.0)
    assert 9.0 < ar.x.max() - ar.x.min() < 11.0
    with pytest.raises(DsmcError, match="trajectory.T"):
        setpoint_step(0.0)


def test_csv_loader_resamples(tmp_path):
    f = tmp_path / "ref.csv"
    f.write_text("time_s,position_um\n# comment\n0.0,0\n0.01,1.0\n\n0.02,3.0\n")
    r = load_csv(f, T)
    np.testing.assert_allclose(r.t, [0, 0.004, 0.008, 0.012, 0.016, 0.02], atol=1e-15)
    np.testing.assert_allclose(r.x, [0, 0.4, 0.8, 1.4, 2.2, 3.0], atol=1e-12)
    # duration beyond the file holds the last value
    r2 = load_csv(f, T, duration=0.028)
    assert r2.x[-1] == 3.0 and len(r2) == 8


@pytest.mark.parametrize("text,match", [
    ("0,0\n0.01,abc\n", r"ref\.csv:2: not a number"),
    ("0,0\n0.01\n", r"ref\.csv:2: expected 2 columns"),
    ("0,0\n0.01,1,7\n", r"ref\.csv:2: expected 2 columns"),
    ("0,0\n0.02,1\n0.01,2\n", r"ref\.csv:3: time not increasing"),
    ("0,0\n0.01,nan\n", r"ref\.csv:2: not finite"),
    ("t,x\n0,0\n", r"ref\.csv: too few data rows"),
    ("t,x\nfoo,bar\n0,0\n", r"ref\.csv:2: not a number"),
    ("0,0\n0.001,1\n", r"ref\.csv: the data span too short"),
])
def test_csv_loader_errors(tmp_path, text, match):
    f = tmp_path / "ref.csv"
    f.write_text(text)
    with pytest.raises(DsmcError, match=match) as ei:
        load_csv(f, T)
    assert "\n" not in str(ei.value)


def test_csv_loader_missing_file(tmp_path):
    with pytest.raises(DsmcError, match=r"--csv: cannot read '.*nope\.csv'; got No such file"):
        load_csv(tmp_path / "nope.csv", T)
