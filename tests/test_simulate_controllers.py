"""simulate --controllers dsmc|pid|dsmc,pid (issue 23, point 5): the PID can be left out (or the
DSMC); the table, the CSV files, the format study, the warnings and the plots hold only what
was asked; a bad value is one line naming the flag, the value and the valid ones, exit 2,
nothing written; --law/--laws keep their meaning for the DSMC (the ZOH law is a DSMC)."""

from __future__ import annotations

import argparse
import csv

import pytest

from dsmc_codegen.cli import simulate as C
from dsmc_codegen.errors import DsmcError
from dsmc_codegen.sim import study as S

from conftest import run_cli


def _parse(argv):
    p = argparse.ArgumentParser()
    C.add_parser(p.add_subparsers(dest="command"))
    return p.parse_args(["simulate", *argv])


def _run(tmp_path, *argv, capsys):
    out = tmp_path / "sim"
    assert C.cmd_simulate(_parse([*argv, "--out", str(out), "--no-plots"])) == 0
    cap = capsys.readouterr()
    return out, cap.out, cap.err


def _csv(path):
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.reader(fh))


cli = run_cli  # the command in this process (conftest)


def test_default_is_both_as_before(tmp_path, capsys):
    out, text, _ = _run(tmp_path, "--experiments", "setpoint", "--formats", "f32", capsys=capsys)
    assert _csv(out / "table1.csv")[0] == ["metric", "pid", "dsmc", "improvement_pct"]
    assert "PID: generated C" in text and "DSMC #1/PID #1" in text and "improv. %" in text
    assert (out / "formats.csv").is_file()


def test_dsmc_alone_leaves_the_pid_out(tmp_path, capsys):
    """On the ZOH plant at 4 ms the PID #1 diverges: alone, the DSMC's run warns of nothing
    the PID did, and no table, CSV or caption names a PID."""
    out, text, err = _run(tmp_path, "--controllers", "dsmc", "--plant", "zoh", "--experiments", "setpoint",
                          "--formats", "f32", capsys=capsys)
    rows = _csv(out / "table1.csv")
    assert rows[0] == ["metric", "dsmc"] and all(len(r) == 2 for r in rows)
    assert rows[1][0] == "Settling time (5 %) [s] (DSMC #1)"
    table = (out / "table1.md").read_text()
    assert "PID" not in table and "PID" not in text.split("Format study")[0]
    assert "| metric | DSMC |" in table and "improv" not in text
    assert "PID" not in err
    assert _csv(out / "formats.csv")[1][0] == "f32"  # the format study is the DSMC's: it stays


def test_pid_alone_leaves_the_dsmc_and_its_format_study_out(tmp_path, capsys):
    out, text, _ = _run(tmp_path, "--controllers", "pid", "--experiments", "setpoint,sinusoid", "--formats", "f32",
                        capsys=capsys)
    rows = _csv(out / "table1.csv")
    assert rows[0] == ["metric", "pid"] and len(rows) == 1 + 4
    assert [r[0] for r in rows[1:]][::2] == ["Settling time (5 %) [s] (PID #1)",
                                             "Sinusoid MAXE % (2.4-3.2 s) [%] (PID #2)"]
    assert "DSMC" not in text and "DSMC" not in (out / "table1.md").read_text()
    assert "Format study" not in text
    assert not (out / "formats.csv").exists() and not (out / "formats.md").exists()


def test_the_order_of_the_list_does_not_matter(tmp_path, capsys):
    out, _, _ = _run(tmp_path, "--controllers", "pid,dsmc", "--experiments", "setpoint", "--formats", "f32",
                     capsys=capsys)
    assert _csv(out / "table1.csv")[0] == ["metric", "pid", "dsmc", "improvement_pct"]


def test_dsmc_alone_keeps_the_laws_asked(tmp_path, capsys):
    """--laws paper,zoh --controllers dsmc: each law in DIR/<law>/, the ZOH law a DSMC, no PID."""
    out, text, _ = _run(tmp_path, "--controllers", "dsmc", "--laws", "paper,zoh", "--experiments", "setpoint",
                        "--formats", "f32", capsys=capsys)
    assert _csv(out / "paper" / "table1.csv")[1][0].endswith("(DSMC #1)")
    assert _csv(out / "zoh" / "table1.csv")[1][0].endswith("(ZOH law)")
    assert _csv(out / "zoh" / "table1.csv")[0] == ["metric", "dsmc"]
    assert "PID" not in (out / "zoh" / "table1.md").read_text()


def test_pid_alone_refuses_a_law(tmp_path):
    """A law is the DSMC's: with the PID alone it would pick the plant and run the same PID once
    per law. Refused before anything is written."""
    a = _parse(["--controllers", "pid", "--law", "zoh", "--out", str(tmp_path / "o")])
    with pytest.raises(DsmcError, match=r"^--controllers: the PID alone runs no DSMC law; got --controllers pid "
                                        r"with --law zoh; expected"):
        C.cmd_simulate(a)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("value, got", [("lqr", "'lqr'"), ("dsmc,lqr", "'lqr' in 'dsmc,lqr'"), ("", "''"),
                                        ("pid,pid", "'pid,pid'"), ("DSMC", "'DSMC'"), (",", "','")])
def test_a_bad_value_is_one_line_exit_2_nothing_written(tmp_path, value, got):
    r = cli("simulate", "--controllers", value, "--experiments", "setpoint", "--out", "o", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith("dsmc-codegen: error: --controllers: ")
    if value:
        assert f"got {got}" in lines[0] and "expected dsmc, pid or dsmc,pid" in lines[0] and "hint: " in lines[0]
    else:  # the CLI's rule for any flag given an empty value, with its metavar
        assert "empty value; got ''; expected a value (dsmc|pid|dsmc,pid)" in lines[0]
    assert not (tmp_path / "o").exists() and r.stdout == ""


def test_help_names_the_flag_and_its_values():
    r = cli("simulate", "--help")
    assert r.returncode == 0
    assert "--controllers dsmc|pid|dsmc,pid" in r.stdout or "--controllers {dsmc,pid,dsmc,pid}" in r.stdout
    flat = " ".join(r.stdout.split())
    assert "default dsmc,pid" in flat and "--controllers dsmc leaves the PID out" in flat


def test_the_figures_hold_only_the_controllers_asked(tmp_path):
    plt = pytest.importorskip("matplotlib.pyplot", reason="pip install '.[test]' brings matplotlib")
    dsmc = S.run_experiment("setpoint", "discrete", "f32", which=("dsmc",))
    pid = S.run_experiment("setpoint", "discrete", "f32", which=("pid",))
    assert dsmc.pid is None and pid.dsmc is None
    for res, shown, hidden, n_axes in ((dsmc, "DSMC", "PID", 5), (pid, "PID", "DSMC", 3)):
        fig = S.figure(res)
        try:
            labels = {line.get_label() for ax in fig.axes for line in ax.get_lines()}
            assert shown in labels and hidden not in labels and len(fig.axes) == n_axes
            assert hidden not in fig._suptitle.get_text() and shown in fig._suptitle.get_text()
        finally:
            plt.close(fig)
    paths = S.plot([pid], tmp_path)
    assert [p.name for p in paths] == ["setpoint.png"] and paths[0].stat().st_size > 10_000


def test_generates_spelling_gets_the_simulate_flag_as_hint(tmp_path):
    """simulate --controller pid (generate's flag): the hint is --controllers, not the flag itself."""
    r = cli("simulate", "--controller", "pid", "--out", "o", cwd=tmp_path)
    assert r.returncode == 2 and "did you mean --controllers? " in r.stderr and "--controller or" not in r.stderr
    assert not (tmp_path / "o").exists()
