"""The long open-loop replay (bench/design_space.py): 0.3 s of inputs recorded from the
float64 law in closed loop on the paper's model, replayed into the compiled q15 and f64 files.
The switching term sits at its clamp for most of it, so the q15 step adds c_s every step: held
to 2^-SW_SHIFT of an accumulator LSB (grouping wide), the q15 output stays within 1.5 output LSB
of f64 at every T; c_s rounded to an accumulator LSB, as it was, drifts by 11 LSB at 50 us and
367 at 20 us, which the same measurement shows (not vacuous)."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import pytest

from dsmc_codegen.controllers.dsmc import plan as dsmc_plan
from dsmc_codegen.design.model import Design

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import design_space  # noqa: E402


@pytest.mark.parametrize("T", [4e-3, 1e-3, 1e-4, 5e-5, 2e-5])
def test_long_replay_within_the_bar(T):
    worst, mean = design_space.replay_error(Design(T=T), design_space.long_replay_inputs)
    assert worst <= 1.5 and mean < 0.5, (worst, mean)


@pytest.mark.parametrize("T, drift", [(5e-5, 5.0), (2e-5, 100.0)])
def test_long_replay_sees_c_s_rounded(monkeypatch, T, drift):
    """The same files with the switching term's clamp rounded to a whole accumulator LSB
    (the program before: 37 for 36.76 at 50 us, 5 for 4.595 at 20 us)."""
    real = dsmc_plan._plan_wide

    def rounded(*args, **kwargs):
        p = real(*args, **kwargs)
        return replace(p, sw_clamp_fine=p.sw_clamp << p.sw_shift)

    monkeypatch.setattr(dsmc_plan, "_plan_wide", rounded)
    worst, _ = design_space.replay_error(Design(T=T), design_space.long_replay_inputs)
    assert worst > drift, worst
