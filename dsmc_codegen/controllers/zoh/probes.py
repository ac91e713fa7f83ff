"""Probe vectors built from the float step: the sliding variable just past the boundary layer.

The threshold test ``s > PHI`` is crossed exactly only by an s within a few units in the last
place of phi, which ordinary vectors never produce, so a phi a few units off could not be
seen. These probes find, with the emulation, a first step from rest (init(0, 0), then one
step with x_ref = 0) whose s lies just beyond +phi and just beyond -phi: there a phi a few
units larger takes the boundary-layer branch instead, and the output (or the integral, where
the output is clamped) changes.
"""

from __future__ import annotations

import copy
import functools

import numpy as np

from ...design.model import Design
from .emulate import ZohFloatEmulation

WINDOW_ULPS = 12  # s within this many units in the last place beyond phi


def _slope(emu: ZohFloatEmulation) -> float:
    """ds/dx_meas of the first step from rest with x_ref = 0 (the law is linear there)."""
    c = emu.c
    return c.lambda_v * c.r_v[0] + c.lambda_p + c.lambda_i if c.regime == "A" else 1.0


def _just_past(emu0: ZohFloatEmulation, sign: float, span: int = 4000):
    t = emu0.t
    phi = emu0.k["PHI"]
    lo = sign * phi
    hi = lo
    for _ in range(WINDOW_ULPS):
        hi = np.nextafter(hi, t(sign * np.inf))
    xm = t(float(lo) / _slope(emu0))
    step_dir = t(sign * np.inf)
    for _ in range(span):
        emu = copy.deepcopy(emu0)
        emu.init(0.0, 0.0)
        emu.step(xm, t(0.0))
        s = emu.s
        if (sign > 0 and lo < s <= hi) or (sign < 0 and hi <= s < lo):
            return float(xm)
        if (sign > 0 and s > hi) or (sign < 0 and s < hi):
            step_dir = t(-sign * np.inf)  # overshot the window: come back
        elif (sign > 0 and s <= lo) or (sign < 0 and s >= lo):
            step_dir = t(sign * np.inf)
        xm = np.nextafter(xm, step_dir)
    return None


@functools.lru_cache(maxsize=64)  # a search: the same design is proved many times in one session
def float_probes(design: Design, bits: int) -> tuple[tuple[float, float, tuple[tuple[float, float], ...]], ...]:
    """``((x0, u0, ((x_meas, x_ref), ...)), ...)``: each a run after its own init."""
    emu = ZohFloatEmulation(design, bits)
    out = []
    for sign in (1.0, -1.0):
        xm = _just_past(emu, sign)
        if xm is not None:
            out.append((0.0, 0.0, ((xm, 0.0),)))
    return tuple(out)


def fixed_probes(plan) -> tuple[tuple[int, int, tuple[tuple[int, int], ...]], ...]:
    """``((x0, u0, ((x_meas, x_ref), ...)), ...)`` in words: none needed so far (the ordinary
    vectors reach every threshold of the fixed-point step: tests/test_zoh_fixed.py's mutants)."""
    return ()
