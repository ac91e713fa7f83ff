"""Performance measures of Table 1 and section 4.3.4, as pure functions of numpy arrays.

Sign: these take the error e = x - xd (the DSMC's sign); every measure uses |e| or e^2,
so the sign does not matter. Windows are closed intervals [t0, t1] of sample times.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..errors import DsmcError


def _arrays(*arrays: np.ndarray) -> list[np.ndarray]:
    out = [np.asarray(a, dtype=float) for a in arrays]
    n = out[0].shape
    for a in out:
        if a.ndim != 1 or a.shape != n:
            raise DsmcError(f"metrics: arrays must be 1-D and of equal length; got shapes {[b.shape for b in out]}")
    return out


def _window(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    m = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    if not m.any():
        raise DsmcError(f"metrics: the window [{t0:g}, {t1:g}] s holds no samples; "
                        f"got t from {t[0]:g} to {t[-1]:g} s")
    return m


def _moving_range(xd: np.ndarray, m: np.ndarray, window: tuple[float, float], name: str, what: str) -> float:
    """max xd - min xd over the window; eqs. (32), (33) divide by it, so it must be > 0."""
    rng = float(np.max(xd[m]) - np.min(xd[m]))
    if rng == 0.0:
        raise DsmcError(f"metrics.{name} ({what}): the reference does not move in the window "
                        f"{window[0]:g}-{window[1]:g} s; got xd = {float(xd[m][0]):g} um throughout; "
                        "expected a reference whose max exceeds its min in that window")
    return rng


def settling_time(t: np.ndarray, x: np.ndarray, *, t_step: float, x_start: float, x_final: float,
                  band: float = 0.05) -> float:
    """``band`` (default 5 %) settling time of a step from x_start to x_final at t_step:

        t_s = t_first - t_step, t_first = min{ t_j >= t_step : |x(t_i) - x_final| <= band |x_final - x_start|
                                               for all i >= j }

    i.e. the time after which x stays within the band for the rest of the record.
    ``inf`` if the last sample is outside the band.
    """
    t, x = _arrays(t, x)
    tol = band * abs(x_final - x_start)
    after = t >= t_step - 1e-12
    inside = np.abs(x - x_final) <= tol
    if not inside[-1]:
        return math.inf
    outside = np.nonzero(after & ~inside)[0]
    if outside.size == 0:
        j = int(np.argmax(after))
    else:
        j = int(outside[-1]) + 1
    return float(t[j] - t_step)


def overshoot_pct(x: np.ndarray, *, x_start: float, x_final: float) -> float:
    """Peak overshoot, % of the step: 100 max(0, max(sgn(step) (x - x_final))) / |step|."""
    x = np.asarray(x, dtype=float)
    step = x_final - x_start
    if step == 0.0:
        raise DsmcError("metrics.overshoot_pct: zero step; expected x_final != x_start")
    return float(100.0 * max(0.0, float(np.max(np.sign(step) * (x - x_final)))) / abs(step))


def rmse(t: np.ndarray, e: np.ndarray, window: tuple[float, float]) -> float:
    """RMSE over the window: sqrt(mean(e_j^2)), j with t_j in [t0, t1]. Table 1's
    steady-state RMSE of the set-point test uses the last second (3-4 s)."""
    t, e = _arrays(t, e)
    m = _window(t, *window)
    return float(np.sqrt(np.mean(e[m] ** 2)))


def steady_state_rmse(t: np.ndarray, e: np.ndarray, last: float = 1.0) -> float:
    """rmse over the last ``last`` seconds of the record: window [t_end - last, t_end]."""
    t = np.asarray(t, dtype=float)
    return rmse(t, e, (float(t[-1]) - last, float(t[-1])))


def maxe_pct(t: np.ndarray, e: np.ndarray, xd: np.ndarray, window: tuple[float, float]) -> float:
    """Eq. (32): MAXE% = max|e_k| / (max xd_k - min xd_k) x 100 %, k over the window
    (the range of xd is taken over the same window)."""
    t, e, xd = _arrays(t, e, xd)
    m = _window(t, *window)
    rng = _moving_range(xd, m, window, "maxe_pct", "MAXE %, eq. 32")
    return float(100.0 * np.max(np.abs(e[m])) / rng)


def rmse_pct(t: np.ndarray, e: np.ndarray, xd: np.ndarray, window: tuple[float, float]) -> float:
    """Eq. (33): RMSE% = sqrt((1/N) sum e_k^2) / (max xd_k - min xd_k) x 100 %, k over the
    N samples of the window."""
    t, e, xd = _arrays(t, e, xd)
    m = _window(t, *window)
    rng = _moving_range(xd, m, window, "rmse_pct", "RMSE %, eq. 33")
    return float(100.0 * np.sqrt(np.mean(e[m] ** 2)) / rng)


def disturbance_response(t: np.ndarray, e: np.ndarray, *, t_d: float, pre_window: float = 0.8,
                         band: Optional[float] = None, band_factor: float = 1.1,
                         t_end: Optional[float] = None) -> tuple[float, float, float]:
    """Peak error and recovery time after a disturbance at t_d (section 4.3.4).

    * max error: E_max = max |e(t_j)| over t_j in [t_d, t_end] (t_end: end of record).
    * band: the tracking accuracy before the disturbance,
      band = band_factor * max |e(t_j)| over t_j in [t_d - pre_window, t_d)
      (pre_window defaults to one period of the 1.25 Hz sinusoid, band_factor 1.1 allows
      10 % slack), unless ``band`` (um) is given.
    * recovery time: t_r = t_first - t_d with t_first the first t_j >= t_d after which
      |e| <= band for every later sample up to t_end; ``inf`` if |e(t_end)| > band.

    Returns (E_max um, t_r s, band um).
    """
    t, e = _arrays(t, e)
    t_end = float(t[-1]) if t_end is None else t_end
    post = _window(t, t_d, t_end)
    e_max = float(np.max(np.abs(e[post])))
    if band is None:
        pre = (t >= t_d - pre_window - 1e-12) & (t < t_d - 1e-12)
        if not pre.any():
            raise DsmcError(f"metrics.disturbance_response: no samples before t_d = {t_d:g} s to set the band; "
                            "expected t_d > t[0] or an explicit band")
        band = band_factor * float(np.max(np.abs(e[pre])))
    idx = np.nonzero(post)[0]
    ok = np.abs(e[idx]) <= band
    if not ok[-1]:
        return e_max, math.inf, band
    bad = np.nonzero(~ok)[0]
    j = idx[0] if bad.size == 0 else idx[bad[-1] + 1]
    return e_max, float(t[j] - t_d), band


def improvement_pct(pid: float, dsmc: float) -> float:
    """Table 1's improvement of the DSMC over the PID: 100 (pid - dsmc) / pid."""
    if pid == 0.0 or not math.isfinite(pid):
        return math.nan
    return 100.0 * (pid - dsmc) / pid
