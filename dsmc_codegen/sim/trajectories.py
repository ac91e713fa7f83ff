"""Reference trajectories xd(t_j), sampled at t_j = j T, for the closed-loop studies.

What the paper shows (section 4.3) and what is used here:

* Set-point (Fig. 4): a 20 um step at t = 1 s, from 0; the run lasts 4 s (Table 1's
  steady-state RMSE is taken over 3-4 s). Fig. 4a's axis tops out at 20 um and the
  steady control action of Fig. 4b is ~1.04 V = 20 um / (d/k = 19.2 um/V).
* Sinusoid (Fig. 6a): 1.25 Hz, amplitude 4 um about 0, starting at t = 0.8 s (the paper
  calls 0.8 s "the initial point of the sinusoidal trajectory") from rest at 0, run to 4 s.
  The amplitude follows from Table 1 and the text: MAXE 0.118 um = 1.48 % and RMSE
  0.049 um = 0.62 % of the range give a range of 7.97 um ~ 8 um; Fig. 6a's axis is +-4 um.
  It starts as sin(), so xd is continuous but its slope jumps at 0.8 s.
* Arbitrary motion (Fig. 8a): the paper gives only a plot whose axis spans about -5 to
  +5 um over 0.5-4 s, and says the motion starts at 1 s with a sharp change of slope.
  Approximated here by a sum of three sines (0.5, 1.3 and 2.1 Hz, amplitudes 3, 1.5 and 0.8
  um, zero phase) switched on at 1 s, which starts at 0 with a slope jump at 1 s and spans
  about -5..+5 um; this is an approximation of the figure's character, not a digitisation.

All functions return a :class:`Reference` with ``t`` and ``x`` arrays and the event times
the metrics need.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Union

import numpy as np

from ..errors import DsmcError
from ..inputs import read_text_file


@dataclass(frozen=True)
class Reference:
    """xd sampled at t_j = j T. ``events`` holds named times (s), e.g. {'step': 1.0}."""

    name: str
    T: float
    t: np.ndarray
    x: np.ndarray
    events: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.x.size)


# The longest reference a simulation takes: a run keeps every signal of every sample.
MAX_SAMPLES = 1_000_000


def _grid(T: float, duration: float) -> np.ndarray:
    if not (math.isfinite(T) and T > 0.0):
        raise DsmcError(f"trajectory.T: must be positive; got {T!r} s; expected e.g. 0.004")
    if not (math.isfinite(duration) and duration >= 2 * T):
        raise DsmcError(f"trajectory.duration: too short; got {duration!r} s; expected at least 2 T = {2 * T:g} s")
    n = int(math.floor(duration / T + 1e-9)) + 1
    if n > MAX_SAMPLES:
        raise DsmcError(f"trajectory: too many samples; got {n:.3g} ({duration:g} s at T = {T:g} s); expected at most "
                        f"{MAX_SAMPLES} (bench/input_cost.py: about 0.4 kB and 10 us per sample and controller run). "
                        "hint: a larger T, or a shorter reference")
    return np.arange(n) * T


def setpoint_step(T: float, *, size: float = 20.0, t_step: float = 1.0, duration: float = 4.0,
                  x0: float = 0.0) -> Reference:
    """xd = x0 for t < t_step, x0 + size from t_step on (Fig. 4: 20 um at 1 s, 4 s long)."""
    t = _grid(T, duration)
    x = np.where(t >= t_step - 1e-12, x0 + size, x0)
    return Reference("setpoint", T, t, x.astype(float), {"step": t_step, "x_start": x0, "x_final": x0 + size})


def sinusoid(T: float, *, amplitude: float = 4.0, freq: float = 1.25, offset: float = 0.0,
             t_start: float = 0.8, duration: float = 4.0) -> Reference:
    """xd = offset + amplitude sin(2 pi f (t - t_start)) for t >= t_start, offset before
    (Fig. 6a: 4 um, 1.25 Hz, from 0.8 s). Table 1's one-cycle window is 2.4-3.2 s."""
    t = _grid(T, duration)
    tau = np.maximum(t - t_start, 0.0)
    x = offset + amplitude * np.sin(2.0 * math.pi * freq * tau)
    return Reference("sinusoid", T, t, x, {"start": t_start, "window": (2.4, 3.2)})


ARBITRARY_COMPONENTS = ((3.0, 0.5), (1.5, 1.3), (0.8, 2.1))  # (um, Hz)


def arbitrary_motion(T: float, *, t_start: float = 1.0, duration: float = 4.0,
                     components: tuple = ARBITRARY_COMPONENTS) -> Reference:
    """Approximation of Fig. 8a: sum of sines a_i sin(2 pi f_i (t - t_start)) from t_start,
    0 before (see the module docstring). Metrics window: t_start to the end."""
    t = _grid(T, duration)
    tau = np.maximum(t - t_start, 0.0)
    x = np.zeros_like(t)
    for a, f in components:
        x += a * np.sin(2.0 * math.pi * f * tau)
    return Reference("arbitrary", T, t, x, {"start": t_start, "window": (t_start, float(t[-1]))})


# a reference a piezo stage could follow is microns to millimetres over seconds to hours: far
# beyond these, a CSV is in the wrong units or broken, and the loop's numbers would overflow
MAX_CSV_POSITION_UM = 1e6
MAX_CSV_TIME_S = 1e6


_TIME_UNITS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6}
_UNIT = re.compile(r"(?:^|[_\s(\[])(s|sec|ms|us|µs)[)\]]?$")


def header_time_unit(name: str) -> float:
    """Seconds per unit of the time column named ``name`` in a header: ``time_ms``, ``t_us``,
    ``time (ms)``, ``t [s]``; a plain ``time`` or ``t`` is seconds, as is any name without a unit."""
    m = _UNIT.search(name.strip().lower())
    return _TIME_UNITS[m.group(1)] if m else 1.0


def load_csv(path: Union[str, Path], T: float, *, duration: float | None = None) -> Reference:
    """A reference from a CSV file of ``time, position`` rows (s, um), resampled to T.

    An optional first header row (non-numeric) is skipped, and the unit its time column names
    (``time_ms``, ``t_us``, ``time (ms)``) is read: seconds without one. Blank lines and lines starting
    with ``#`` are ignored. Times must be finite and strictly increasing, positions
    finite, at least 2 rows. The result is sampled at t_j = t_first + j T up to
    t_last (or t_first + duration) by linear interpolation; time is shifted to start at 0.
    Every problem is one ``DsmcError`` line naming the file and line.
    """
    p = Path(path)
    text = read_text_file(p, "--csv", "a UTF-8 CSV of time,position")
    ts: list[float] = []
    xs: list[float] = []
    first_data = True
    time_scale = 1.0  # the header's time unit (time_ms, t [us], ...) to seconds
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        cells = [c.strip() for c in row]
        if not cells or all(c == "" for c in cells) or cells[0].startswith("#"):
            continue
        if len(cells) < 2:
            raise DsmcError(f"{p}:{lineno}: expected 2 columns (time s, position um); got {len(cells)}: {row!r}")
        try:
            tv, xv = float(cells[0]) * time_scale, float(cells[1])
        except ValueError:
            if first_data and not ts:
                first_data = False
                time_scale = header_time_unit(cells[0])
                continue  # header row
            raise DsmcError(f"{p}:{lineno}: not a number; got {cells[0]!r}, {cells[1]!r}; "
                            "expected time (s), position (um)") from None
        first_data = False
        if len(cells) > 2 and any(c != "" for c in cells[2:]):
            raise DsmcError(f"{p}:{lineno}: expected 2 columns (time s, position um); got {len(cells)}: {row!r}")
        if not (math.isfinite(tv) and math.isfinite(xv)):
            raise DsmcError(f"{p}:{lineno}: not finite; got {cells[0]!r}, {cells[1]!r}; expected finite numbers")
        if abs(xv) > MAX_CSV_POSITION_UM or abs(tv) > MAX_CSV_TIME_S:
            raise DsmcError(f"{p}:{lineno}: out of range; got {cells[0]!r} s, {cells[1]!r} um; expected |time| <= "
                            f"{MAX_CSV_TIME_S:g} s and |position| <= {MAX_CSV_POSITION_UM:g} um")
        if ts and not tv > ts[-1]:
            raise DsmcError(f"{p}:{lineno}: time not increasing; got {tv:g} s after {ts[-1]:g} s; "
                            "expected strictly increasing times")
        ts.append(tv)
        xs.append(xv)
    if len(ts) < 2:
        raise DsmcError(f"{p}: too few data rows; got {len(ts)}; expected at least 2 rows of time,position")
    t_src = np.array(ts) - ts[0]
    span = float(t_src[-1]) if duration is None else float(duration)
    if not span >= 2 * T:
        raise DsmcError(f"{p}: the data span too short; got {span:g} s; expected at least 2 T = "
                        f"{2 * T:g} s")
    t = _grid(T, span)
    t = t[t <= t_src[-1] + 1e-12] if duration is None else t
    x = np.interp(t, t_src, np.array(xs))  # holds the last value past the end
    return Reference(p.stem, T, t, x, {"source": str(p)})
