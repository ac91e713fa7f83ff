"""The measurements of a law on the exact sampled plant: a 20 um set-point step and 5 Hz and
20 Hz sines, with the 16-bit sensor and DAC and the design's output limits, on the nominal
plant and on the corners of its uncertainty (k +-20 %, d +-20 %, b +-50 %): what
``bench/law_table.py`` prints and the tests pin at smaller sizes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..design.model import Design, Plant
from ..design.stability import CORNERS, corners  # noqa: F401 (re-exported: the corners the runs take)
from .metrics import overshoot_pct, rmse, settling_time
from .plants import Dac, Sensor, ZohPlant, run_closed_loop

STEP_UM, STEP_AT = 20.0, 0.01  # the set-point step and when it comes
SINE_UM = 3.0


def hardware_io(design: Design) -> tuple[Sensor, Dac]:
    """A 16-bit sensor over +-x_fullscale and a 16-bit DAC over the output's full scale."""
    sc = design.scaling
    return Sensor(resolution=sc.x_fullscale / 2**15), Dac(bits=16, full_scale=max(abs(design.limits.u_min),
                                                                               abs(design.limits.u_max)))


@dataclass(frozen=True)
class StepResult:
    overshoot_pct: float
    settling_s: float  # 2 % band, inf where it never stays in
    ss_rmse_um: float  # over the last fifth of the run
    limit_cycle: bool  # u at a limit in the last half, or the run diverged
    diverged: bool


def _run(make: Callable[[Design], object], design: Design, plant: Plant, seconds: float,
         reference: Callable[[np.ndarray], np.ndarray]):
    """``make(design)`` is a controller (init/step) designed on ``design``; it runs for
    ``seconds`` against the ZOH model of ``plant`` (the true one, maybe a corner), tracking
    ``reference(t)``: the sample times and the trace."""
    t = np.arange(int(round(seconds / design.T))) * design.T
    sensor, dac = hardware_io(design)
    with np.errstate(all="ignore"):  # a diverging loop overflows on its way; the caller says so
        return t, run_closed_loop(make(design), ZohPlant(design.with_(plant=plant)), reference(t), sensor=sensor,
                                  dac=dac)


def step_response(make: Callable[[Design], object], design: Design, plant: Plant, seconds: float) -> StepResult:
    """The set-point step of ``make(design)`` on ``plant`` (``_run``)."""
    t, tr = _run(make, design, plant, seconds, lambda t: np.where(t >= STEP_AT, STEP_UM, 0.0))
    n = len(t)
    x, u = tr.x, tr.u
    diverged = not np.all(np.isfinite(x)) or float(np.max(np.abs(x))) > 10 * design.scaling.x_fullscale
    lim = design.limits
    tail = u[n // 2:]
    at_limit = bool(np.any(tail >= lim.u_max - 1e-3) and np.any(tail <= lim.u_min + 1e-3))
    if diverged:
        return StepResult(math.inf, math.inf, math.inf, True, True)
    after = t >= STEP_AT
    return StepResult(overshoot_pct(x[after], x_start=0.0, x_final=STEP_UM),
                      settling_time(t, x, t_step=STEP_AT, x_start=0.0, x_final=STEP_UM, band=0.02),
                      rmse(t, x - STEP_UM, (t[-1] - seconds / 5, t[-1])), at_limit, False)


def sine_rmse(make: Callable[[Design], object], design: Design, plant: Plant, hz: float, periods: int = 3) -> float:
    """RMSE (um) of |x - x_ref| tracking SINE_UM sin(2 pi hz t) over the last of ``periods``
    periods (the first ones are the start)."""
    t, tr = _run(make, design, plant, periods / hz, lambda t: SINE_UM * np.sin(2 * math.pi * hz * t))
    if not np.all(np.isfinite(tr.x)):
        return math.inf
    return rmse(t, tr.x - tr.x_ref, (t[-1] - 1.0 / hz, t[-1]))
