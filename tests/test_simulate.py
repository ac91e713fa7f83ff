"""Closed-loop simulation of the generated C (dsmc_codegen.simulate).

The numbers asserted here are the findings of bench/investigate_closed_loop.py, now
reproduced with the compiled C step instead of the float reference.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest

from dsmc_codegen.cli import simulate as C
from dsmc_codegen.sim import study as S
from dsmc_codegen.errors import DsmcError
from dsmc_codegen.fixed.formats import parse_format
from dsmc_codegen.design.model import Design
from dsmc_codegen.sim.plants import DiscretePlant, run_closed_loop
from dsmc_codegen.controllers.dsmc.reference import DsmcReference
from dsmc_codegen.sim.trajectories import setpoint_step, sinusoid


def _fixed_available(name: str) -> bool:
    try:
        S.CController(S.design_for("dsmc1"), name)
        return True
    except Exception:  # noqa: BLE001 -- fixed point not landed yet
        return False


FORMATS = ["f64", "f32", "q31", "q15"]


@pytest.fixture(scope="module")
def study():
    return S.run_study(S.EXPERIMENTS, "discrete", ["f32"])


@pytest.fixture(scope="module")
def controllers():
    return {}


def _ctl(cache, gains, fmt, **kw):
    key = (gains, fmt, tuple(sorted(kw.items())))
    if key not in cache:
        cache[key] = S.CController(S.design_for(gains), fmt, **kw)
    return cache[key]


# --- the adapter ----------------------------------------------------------------------

def test_to_fixed_matches_header_rule():
    """Saturate first, then round half away from zero (the header's X_FROM_PHYS); the
    simulator's adapter uses this one rule, fixed.io.phys_to_q."""
    from dsmc_codegen.fixed.io import phys_to_q

    from dsmc_codegen.sim import compiled

    assert compiled.phys_to_q is phys_to_q
    assert phys_to_q(0.5, 1.0, -8, 7) == 1
    assert phys_to_q(-0.5, 1.0, -8, 7) == -1
    assert phys_to_q(1.49, 1.0, -8, 7) == 1
    assert phys_to_q(-2.5, 1.0, -8, 7) == -3
    assert phys_to_q(6.6, 1.0, -8, 7) == 7 and phys_to_q(7.0, 1.0, -8, 7) == 7
    assert phys_to_q(-9.0, 1.0, -8, 7) == -8 and phys_to_q(-7.6, 1.0, -8, 7) == -8


@pytest.mark.parametrize("fmt", FORMATS)
def test_c_controller_tracks_float_reference(fmt, controllers):
    """The C step in the loop against DsmcReference on the same inputs (kept beside it)."""
    if parse_format(fmt).is_fixed and not _fixed_available(fmt):
        pytest.skip(f"{fmt}: emit/build not available yet")
    ctl = _ctl(controllers, "dsmc2", fmt, reference=True)
    design = S.design_for("dsmc2")
    tr = run_closed_loop(ctl, DiscretePlant(design), sinusoid(design.T, duration=1.6))
    u_ref = np.array(ctl.u_reference)
    tol = {"f64": 1e-9, "f32": 1e-4, "q31": 1e-5, "q15": 5e-3}[fmt]
    assert np.max(np.abs(tr.u_cmd - u_ref)) < tol
    assert tr.s is not None and np.all(np.isfinite(tr.s))


def test_observer_s_equals_reference_s(controllers):
    ctl = _ctl(controllers, "dsmc1", "f64")
    design = S.design_for("dsmc1")
    ref = DsmcReference(design)
    ctl.init(0.0, 0.0)
    ref.init(0.0, 0.0)
    rng = np.random.default_rng(1)
    for xm, xr in rng.uniform(-5, 5, size=(50, 2)):
        u = ctl.step(xm, xr)
        assert u == pytest.approx(ref.step(xm, xr), abs=1e-12)
        assert ctl.state.s == pytest.approx(ref.state.s, abs=1e-12)


# --- Table 1 on the discrete plant ---------------------------------------------------

def _row(study, prefix):
    rows = [r for r in study.table if r[0].startswith(prefix)]
    assert len(rows) == 1, prefix
    return rows[0]


def test_table1_shape(study):
    assert [r[0].split(" [")[0] for r in study.table] == [
        "Settling time (5 %)", "Steady-state RMSE (last 1 s)",
        "Sinusoid MAXE % (2.4-3.2 s)", "Sinusoid RMSE % (2.4-3.2 s)",
        "Arbitrary MAXE % (1-4 s)", "Arbitrary RMSE % (1-4 s)",
        "Disturbance max error (1.7-4 s)", "Recovery time (to 1.1 x own pre-disturbance max|e|)"]
    assert "PID: generated C" in study.caption and "DSMC and PID in f32 C" in study.caption


@pytest.mark.parametrize("metric", ["Settling time", "Steady-state RMSE", "Sinusoid MAXE", "Sinusoid RMSE",
                                    "Arbitrary MAXE", "Arbitrary RMSE"])
def test_table1_dsmc_better_on_tracking(study, metric):
    """Plant (5), the model the DSMC is derived from: the law is dead-beat there, so it
    beats the PID on every tracking metric (the paper's Table 1 shape holds)."""
    _, pid, dsmc, imp = _row(study, metric)
    assert dsmc < pid and imp > 50.0


def test_table1_numbers_match_investigation(study):
    """The C reproduces bench/investigate_closed_loop.py finding 5 (float reference)."""
    assert _row(study, "Settling")[1:3] == pytest.approx((0.348, 0.0), abs=1e-9)
    assert _row(study, "Sinusoid MAXE")[2] == pytest.approx(0.17, abs=0.01)
    assert _row(study, "Sinusoid MAXE")[1] == pytest.approx(17.1, abs=0.1)


def test_disturbance_peak_is_larger_for_dsmc_on_discrete_plant(study):
    """Does NOT hold (paper: Emax 27.67 um PID vs 4.75 um DSMC). On (5) the force step
    deflects the plant fully within one sample, before the one-step-delayed perturbation
    estimate (7) can act: DSMC peak = p/kbar = 8.24 um. The PID's own lagging tracking
    error (-1.3 um at 1.7 s) offsets the push: 6.93 um. Recovery to each controller's own
    pre-disturbance accuracy is slower for the DSMC too (its band is 100x tighter)."""
    _, pid, dsmc, _ = _row(study, "Disturbance max error")
    assert dsmc > pid
    assert dsmc == pytest.approx(8.24, abs=0.05) and pid == pytest.approx(6.93, abs=0.05)
    _, pid_r, dsmc_r, _ = _row(study, "Recovery time")
    assert dsmc_r > pid_r


def test_dsmc2_diverges_on_linear_zoh(controllers):
    """Does NOT hold on the exact ZOH model of (30): DSMC #2 has a closed-loop pole at
    z = -1.357 (the plant's gain near Nyquist is 3.3x what (5) predicts), so the sinusoid
    run ends on the +-10 V clamp; PID #2 diverges too. DSMC #1 stays stable (77 % overshoot)."""
    res = S.run_experiment("sinusoid", "zoh", "f32", controllers=controllers)
    assert S.diverged(res.dsmc) and S.diverged(res.pid)
    assert all(r[2] == "diverged" for r in S.table_rows([res]))
    res1 = S.run_experiment("setpoint", "zoh", "f32", controllers=controllers)
    assert not S.diverged(res1.dsmc)


# --- format study ---------------------------------------------------------------------

def test_format_study_band_inside_prediction(controllers):
    """Measured QSD band (max |s| after entering the band) inside eq. (26) for f64 on
    plant (5); for q15 inside the quantised prediction (report.qsd_analysis)."""
    fmts = ["f64", "f32"] + (["q15"] if _fixed_available("q15") else [])
    rows, _ = S.format_study(fmts, controllers=controllers)
    by = {r.fmt: r for r in rows}
    r64 = by["f64"]
    assert r64.band_predicted_um == pytest.approx(31 * 1e4 / 6037200.0)
    assert r64.band_measured_um <= r64.band_predicted_um
    assert by["f32"].band_measured_um <= by["f32"].band_predicted_um
    if "q15" in by:
        q = by["q15"]
        if math.isnan(q.band_predicted_um):
            pytest.xfail(f"q15: quantised prediction unavailable ({q.prediction})")
        assert q.band_eq26_um < q.band_measured_um <= q.band_predicted_um


def test_format_study_accumulators_and_groupings_side_by_side(controllers):
    """--formats takes FMT/accNN/GROUPING; each variant is its own generated C, and for
    each the measured band lies inside its own quantised prediction."""
    specs = ["q15", "q15/acc64", "q15/di", "q15/wide", "q31/acc64/sig"]
    if not all(_fixed_available(s.split("/")[0]) for s in specs):
        pytest.skip("fixed-point build unavailable")
    rows, traces = S.format_study(specs, controllers=controllers)
    assert [r.fmt for r in rows] == specs
    for r in rows:
        assert r.band_measured_um <= r.band_predicted_um, r
    # acc64 keeps more bits: its predicted band is the narrower, and its C differs from acc32's
    by = {r.fmt: r for r in rows}
    assert by["q15/acc64"].band_predicted_um < by["q15"].band_predicted_um
    assert not np.array_equal(traces["q15"].u_cmd, traces["q15/acc64"].u_cmd)
    assert not np.array_equal(traces["q15"].u_cmd, traces["q15/wide"].u_cmd)  # sig at 4 ms, so wide is its own


@pytest.mark.parametrize("spec, match", [("q15/acc48", "unknown option 'acc48'"),
                                         ("f32/acc64", "applies to fixed point only")])
def test_format_spec_refusals(spec, match):
    with pytest.raises(DsmcError, match=match):
        S.parse_format_spec(spec)


# --- CLI ------------------------------------------------------------------------------

def _parse(argv):
    p = argparse.ArgumentParser()
    C.add_parser(p.add_subparsers(dest="command"))
    return p.parse_args(["simulate", *argv])


def test_cli_writes_outputs(tmp_path, capsys):
    out = tmp_path / "sim"
    a = _parse(["--experiments", "setpoint,sinusoid", "--formats", "f64,f32", "--out", str(out), "--no-plots"])
    assert C.cmd_simulate(a) == 0
    text = capsys.readouterr().out
    assert "PID: generated C" in text and "Format study" in text
    for name in ("table1.md", "table1.csv", "formats.md", "formats.csv"):
        assert (out / name).is_file()
    assert (out / "table1.csv").read_text().count("\n") == 1 + 4


def test_cli_plots(tmp_path, capsys):
    """matplotlib is in the test extra, so CI draws the figures: one PNG per experiment."""
    pytest.importorskip("matplotlib", reason="pip install '.[test]' brings matplotlib")
    a = _parse(["--experiments", "setpoint,disturbance", "--formats", "q15", "--out", str(tmp_path)])
    assert C.cmd_simulate(a) == 0
    text = capsys.readouterr().out
    for name in ("setpoint", "disturbance"):
        png = tmp_path / f"{name}.png"
        assert f"wrote {png}" in text
        data = png.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000  # a real figure, not an empty canvas


def test_cli_without_matplotlib_says_how_to_get_plots(tmp_path, capsys, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_mpl(name, *args, **kwargs):
        if name.startswith("matplotlib"):
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_mpl)
    a = _parse(["--experiments", "setpoint", "--out", str(tmp_path)])
    assert C.cmd_simulate(a) == 0
    assert "plots skipped: pip install matplotlib (or '.[plot]')" in capsys.readouterr().err  # a warning
    assert (tmp_path / "table1.md").is_file() and not (tmp_path / "setpoint.png").exists()


def test_cli_takes_the_users_design(tmp_path, capsys):
    cfg = tmp_path / "p.toml"
    cfg.write_text("[plant]\nb = 150.0\nk = 5.0e6\nd = 1.0e8\n[gains]\npreset = \"dsmc1\"\n"
                   "[hysteresis]\nalpha = 0.3\nbeta = 0.05\ngamma = 0.01\n")
    a = _parse(["--config", str(cfg), "--plant", "hysteresis", "--experiments", "setpoint,sinusoid",
                "--out", str(tmp_path / "o"), "--no-plots"])
    assert C.cmd_simulate(a) == 0
    text = capsys.readouterr().out
    assert "the given DSMC gains" in text and "the given model" in text and "(given gains)" in text
    # the same run on the paper's actuator gives other numbers: the design really changed
    a = _parse(["--plant", "hysteresis", "--experiments", "setpoint,sinusoid", "--out", str(tmp_path / "p"),
                "--no-plots"])
    C.cmd_simulate(a)
    assert (tmp_path / "o" / "table1.csv").read_text() != (tmp_path / "p" / "table1.csv").read_text()


def test_cli_bad_hysteresis_parameter(tmp_path):
    cfg = tmp_path / "p.toml"
    cfg.write_text("[hysteresis]\nalpha = 1.5\n")
    a = _parse(["--config", str(cfg), "--plant", "hysteresis", "--out", str(tmp_path / "o")])
    with pytest.raises(DsmcError, match=r"hysteresis.alpha: out of range; got 1.5"):
        C.cmd_simulate(a)
    assert not (tmp_path / "o").exists()


def test_cli_csv_reference(tmp_path):
    f = tmp_path / "ref.csv"
    f.write_text("time,position\n" + "".join(f"{t * 0.01:.2f},{math.sin(t * 0.05):.6f}\n" for t in range(301)))
    a = _parse(["--experiments", "setpoint", "--csv", str(f), "--out", str(tmp_path / "o"), "--no-plots",
                "--ideal-io"])
    assert C.cmd_simulate(a) == 0
    assert "ref MAXE" in (tmp_path / "o" / "table1.csv").read_text()


@pytest.mark.parametrize("argv", [["--experiments", "nope"], ["--formats", "f16"], ["--sensor-noise", "-1"]])
def test_cli_bad_input_raises_dsmc_error(tmp_path, argv):
    a = _parse([*argv, "--out", str(tmp_path)])
    with pytest.raises(DsmcError):
        C.cmd_simulate(a)


def test_full_study_is_fast():
    """All experiments, the PID, formats f64,f32 (+q31,q15 when available) in < 30 s."""
    fmts = ["f32", "f64"] + [f for f in ("q31", "q15") if _fixed_available(f)]
    st = S.run_study(S.EXPERIMENTS, "discrete", fmts)
    assert st.seconds < 30.0
    assert len(st.format_rows) == len(fmts)


def test_setpoint_default_design_untouched():
    """design_for only swaps the gain presets."""
    d = S.design_for("dsmc2")
    assert d.plant == Design().plant and d.gains.lambda_p == 0.5 and d.pid.kp == 0.032
    assert len(setpoint_step(d.T)) == 1001


# --- first-use surprises of simulate (item 5) -----------------------------------------

def test_default_format_is_generates(tmp_path, capsys):
    """One default for generate and simulate: controllers.options.DEFAULT_FORMAT (q15)."""
    from dsmc_codegen.controllers.options import DEFAULT_FORMAT

    assert S.DEFAULT_FORMATS == DEFAULT_FORMAT == "q15"
    a = _parse(["--experiments", "setpoint", "--out", str(tmp_path), "--no-plots"])
    assert C.cmd_simulate(a) == 0
    text = capsys.readouterr().out
    assert "DSMC and PID in q15 C" in text
    assert (tmp_path / "formats.csv").read_text().splitlines()[1].startswith("q15,")


def test_format_study_runs_on_the_chosen_plant():
    """--plant zoh: the format study runs on zoh too (the f64 run overshoots there, so its
    RMSE is far from the ~1e-16 of plant (5)) and its caption says so."""
    st = S.run_study(["setpoint"], "zoh", ["f64", "f32"])
    assert "plant zoh" in st.format_caption and "(5) (discrete)" not in st.format_caption
    assert "predicted for model (5)" in st.format_caption
    by = {r.fmt: r for r in st.format_rows}
    assert by["f64"].rmse_um > 0.1  # plant (5) gives 1.3e-16
    st5 = S.run_study(["setpoint"], "discrete", ["f64"])
    assert "plant discrete" in st5.format_caption and st5.format_rows[0].rmse_um < 1e-12


def test_format_column_is_the_difference_to_f64_in_um(controllers):
    """Not RMSE / f64's rounding-level RMSE (1.4e10 for f32): the RMS over 1-4 s of
    x - x_f64, in um, named so in the headers and the CSV."""
    rows, traces = S.format_study(["f64", "f32"], controllers=controllers)
    by = {r.fmt: r for r in rows}
    assert by["f64"].dx_f64_um == 0.0
    m = traces["f32"].t >= 1.0 - 1e-12
    want = float(np.sqrt(np.mean((traces["f32"].x[m] - traces["f64"].x[m]) ** 2)))
    assert by["f32"].dx_f64_um == pytest.approx(want) and by["f32"].dx_f64_um < 1e-4
    assert "rms x-x_f64 um" in S.format_text(rows)
    assert "RMS of x - x_f64 (1-4 s) um" in S.format_markdown(rows, "c")
    assert "ratio" not in S.format_text(rows) + S.format_markdown(rows, "c")
    assert S.FORMAT_CSV_HEADER[2] == "rms_dx_vs_f64_um"


def test_cli_formats_csv_names_the_column(tmp_path):
    a = _parse(["--experiments", "setpoint", "--formats", "f32,f64", "--out", str(tmp_path), "--no-plots"])
    assert C.cmd_simulate(a) == 0
    head = (tmp_path / "formats.csv").read_text().splitlines()[0].split(",")
    assert head == list(S.FORMAT_CSV_HEADER)


def test_prediction_column_in_words():
    io = S.HARDWARE_IO
    d = S.design_for("dsmc1")
    assert S.predicted_band(d, "f64", S.IDEAL_IO)[2] == "eq. 26"
    assert S.predicted_band(d, "f32", io)[2] == "eq. 26 + sensor/DAC as delta_p"
    if _fixed_available("q15"):
        assert S.predicted_band(d, "q15", S.IDEAL_IO)[2] == "eq. 26 + quantisation of q15"
        assert S.predicted_band(d, "q15/acc64", io)[2] == "eq. 26 + quantisation of q15/acc64 + sensor + DAC"
    for f in ("f64", "q15"):
        assert "qsd_" not in S.predicted_band(d, f, io)[2] and "report" not in S.predicted_band(d, f, io)[2]


def test_settling_in_the_first_sample_is_said_in_words(study, tmp_path):
    """DSMC #1 on plant (5) settles by the first sample: '< T = 4 ms', not '0', in the text
    and Markdown tables; the CSV keeps the number."""
    row = _row(study, "Settling")
    assert row[2] == 0.0 and isinstance(row[2], S.WithinFirstSample)
    line = next(ln for ln in S.table_text(study.table, "c").splitlines() if ln.startswith("Settling"))
    assert "< T = 4 ms" in line and " 0 " not in line
    assert "within the first sample" in S.table_text(study.table, "c")
    assert "| < T = 4 ms |" in S.table_markdown(study.table, "c")
    S.write_csv(tmp_path / "t.csv", ("metric", "pid", "dsmc", "improvement_pct"), study.table)
    settle = (tmp_path / "t.csv").read_text().splitlines()[1].split(",")
    assert float(settle[2]) == 0.0


def test_flat_csv_reference_names_the_window(tmp_path):
    f = tmp_path / "flat.csv"
    f.write_text("time,position\n" + "".join(f"{k * 0.01:.2f},{0 if k < 50 else 2.5}\n" for k in range(301)))
    a = _parse(["--experiments", "setpoint", "--csv", str(f), "--out", str(tmp_path / "o"), "--no-plots",
                "--ideal-io"])
    with pytest.raises(DsmcError, match=r"flat\.csv: metrics\.maxe_pct \(MAXE %, eq\. 32\): the reference does "
                       r"not move in the window 1-3 s; got xd = 2\.5 um") as ei:
        C.cmd_simulate(a)
    assert "\n" not in str(ei.value)


def _figure(res):
    import io

    plt = pytest.importorskip("matplotlib.pyplot", reason="pip install '.[test]' brings matplotlib")
    fig = S.figure(res)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=50)
    assert buf.getvalue()[:8] == b"\x89PNG\r\n\x1a\n"
    info = {"title": fig._suptitle.get_text(), "ylim": [fig.axes[i].get_ylim() for i in (0, 1)],
            "texts": [" ".join(t.get_text() for t in fig.axes[i].texts) for i in (0, 1)]}
    plt.close(fig)
    return info


def test_plot_clips_a_diverged_run_and_says_so(controllers):
    """zoh set-point: PID #1 diverges to about 700 um, DSMC #1 overshoots 77 % and settles.
    The axes follow the reference (and the DSMC), not the PID; the PID's divergence is
    written in the axes; the title names the plant."""
    res = S.run_experiment("setpoint", "zoh", "f32", controllers=controllers)
    assert S.diverged(res.pid) and not S.diverged(res.dsmc)
    f = _figure(res)
    assert "plant zoh" in f["title"]
    (lo, hi), (elo, ehi) = f["ylim"]
    assert lo < -5.0 and max(26.0, float(np.max(res.dsmc.x))) <= hi < 45.0
    assert -30.0 < elo < -15.0 and 15.0 < ehi < 30.0
    peak = float(np.max(np.abs(res.pid.x)))
    for txt in f["texts"]:
        assert f"PID diverges (|x| up to {peak:.0f} um)" in txt and "DSMC" not in txt


def test_plot_both_diverged_keeps_the_reference_scale(controllers):
    res = S.run_experiment("sinusoid", "zoh", "f32", controllers=controllers)
    f = _figure(res)
    (lo, hi), _ = f["ylim"]
    assert -8.0 < lo < -4.0 and 4.0 < hi < 8.0  # 8 um span: +-(6 + 0.5)
    assert "DSMC diverges (|x| up to" in f["texts"][0] and "PID diverges" in f["texts"][0]


def test_plot_of_a_good_run_has_no_divergence_note(study):
    f = _figure(study.results[0])
    assert "plant discrete" in f["title"] and f["texts"] == ["", ""]
