"""The figures of ``dsmc-codegen simulate`` as matplotlib objects (issue 23, point 15): no blank
band under the title (constrained layout), every legend beside its axes rather than on the
data, the PID visible where it runs under the DSMC (its own dashes, drawn above), the
reference in a third style, and a grid on every axes. Measured on the drawn figure, not on
pixels."""

from __future__ import annotations

import pytest

from dsmc_codegen.sim import study as S

plt = pytest.importorskip("matplotlib.pyplot", reason="pip install '.[test]' brings matplotlib")
from matplotlib.layout_engine import ConstrainedLayoutEngine  # noqa: E402


@pytest.fixture(scope="module")
def setpoint():
    return S.run_experiment("setpoint", "discrete", "f32")


@pytest.fixture
def drawn(setpoint):
    """The figure of the set-point run, drawn (so that every extent is final), and its renderer."""
    fig = S.figure(setpoint)
    fig.canvas.draw()
    yield fig, fig.canvas.get_renderer()
    plt.close(fig)


def test_constrained_layout_leaves_no_band_under_the_title(drawn):
    fig, rend = drawn
    assert isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)
    title = fig._suptitle.get_window_extent(rend)
    top = fig.axes[0].get_tightbbox(rend)  # the first axes with its labels and ticks
    gap = (title.y0 - top.y1) / fig.dpi
    assert 0.0 <= gap < 0.2, f"{gap:.2f} in between the title and the first axes"  # was 1.06 in


def test_every_legend_is_beside_its_axes_and_inside_the_figure(drawn):
    fig, rend = drawn
    legends = [(ax, ax.get_legend()) for ax in fig.axes if ax.get_legend() is not None]
    assert len(legends) >= 3  # position, s with its bands, ds
    for ax, leg in legends:
        lb, ab = leg.get_window_extent(rend), ax.get_window_extent(rend)
        assert not lb.overlaps(ab), f"the legend of {ax.get_ylabel()!r} lies on its axes: {lb} and {ab}"
        assert lb.x0 >= ab.x1 and fig.bbox.x0 <= lb.x0 and lb.x1 <= fig.bbox.x1 + 0.5


def _lines(ax) -> dict:
    return {line.get_label(): line for line in ax.get_lines() if not line.get_label().startswith("_")}


def test_the_pid_is_visible_where_it_runs_under_the_dsmc(drawn):
    """In position, error and control action: the PID dashed and drawn above the DSMC's solid
    line; the reference in a third style."""
    fig, _ = drawn
    for ax in fig.axes[:3]:
        lines = _lines(ax)
        pid, dsmc = lines["PID"], lines["DSMC"]
        assert dsmc.get_linestyle() == "-" and pid.get_linestyle() not in ("-", "None")
        assert pid.get_zorder() > dsmc.get_zorder()
        assert pid.get_color() != dsmc.get_color()
    ref = _lines(fig.axes[0])["reference"]
    styles = {ref.get_linestyle(), _lines(fig.axes[0])["PID"].get_linestyle(), "-"}
    assert len(styles) == 3 and ref.get_linestyle() != "None"


def test_every_axes_has_a_grid(drawn):
    fig, _ = drawn
    for ax in fig.axes:
        assert any(g.get_visible() for g in ax.get_xgridlines()), ax.get_ylabel()
        assert any(g.get_visible() for g in ax.get_ygridlines()), ax.get_ylabel()


def test_a_diverged_run_is_faded_beneath_the_other():
    """zoh set-point: the PID diverges (to about 700 um, clipped); its band of swings would
    cover the DSMC if drawn above it."""
    res = S.run_experiment("setpoint", "zoh", "f32")
    assert S.diverged(res.pid) and not S.diverged(res.dsmc)
    fig = S.figure(res)
    try:
        for ax in fig.axes[:2]:
            lines = _lines(ax)
            assert lines["PID"].get_zorder() < lines["DSMC"].get_zorder() and lines["PID"].get_alpha() < 1.0
    finally:
        plt.close(fig)
