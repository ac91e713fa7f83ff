"""Probe vectors built from the float step: inputs where the switching term is all there is.

The switching term c_s sat(s/phi) is small beside the linear terms (8.8e-5 V of a
10 V range for the paper's gains), so in ordinary vectors an error in lambda_p,
lambda_i, phi or 1/phi changes u by far less than one unit in its last place and
nothing can see it. These probes choose x_ref so that the linear part of the step is
exactly zero in the C's own arithmetic (found with the emulation): u is then
-c_s sat(s/phi) exactly rounded, and every constant of the sliding path shows in it.
They place s inside the boundary layer, just above +phi and just below -phi (where a
wrong phi flips the branch), and a step with e = 0 where s = lambda_i eps alone.
"""

from __future__ import annotations

import copy
import functools

import numpy as np

from ...design.discretise import law_coefficients
from ...design.model import Design
from .emulate import DsmcFloatEmulation


def _zero_linear_part(emu: DsmcFloatEmulation, xm, xr_guess, span: int = 2000):
    """An x_ref near ``xr_guess`` for which the step from ``emu``'s state has a linear part
    of exactly zero (the emulation without c_s returns 0.0), or None."""
    t = emu.t
    quiet = copy.deepcopy(emu)
    quiet.k = dict(quiet.k, c_s=t(0.0))
    up, down = t(xr_guess), t(xr_guess)
    for _ in range(span):
        for xr in (up, down):
            trial = copy.copy(quiet)
            if trial.step(xm, xr) == 0.0:
                return xr
        up, down = np.nextafter(up, t(np.inf)), np.nextafter(down, t(-np.inf))
    return None


def _isolated(design: Design, bits: int, e_wanted: float, tries: int = 8):
    """init(0, 0); step(0, r1); step(0, r2): the second step has e = -r1 and
    x2 = x_meas = x3, so its linear part is u_prev + c_e e + c_d r2, which r2 zeroes
    exactly (found by scanning). Returns the run, or None."""
    c = law_coefficients(design)
    emu0 = DsmcFloatEmulation(design, bits)
    t = emu0.t
    r1 = t(-e_wanted)
    for _ in range(tries):
        emu = copy.deepcopy(emu0)
        emu.init(0.0, 0.0)
        emu.step(t(0.0), r1)
        guess = -(float(emu.u_prev) - c.c_e * float(r1)) / c.c_d
        r2 = _zero_linear_part(emu, t(0.0), guess)
        if r2 is not None:
            return 0.0, 0.0, ((0.0, float(r1)), (0.0, float(r2)))
        r1 = np.nextafter(r1, t(np.inf) if r1 < 0 else t(-np.inf))  # the next e, a hair closer to 0
    return None


@functools.lru_cache(maxsize=64)  # a search: the same design is proved many times in one session
def float_probes(design: Design, bits: int) -> tuple[tuple[float, float, tuple[tuple[float, float], ...]], ...]:
    """``((x0, u0, ((x_meas, x_ref), ...)), ...)``: each a run after its own init."""
    emu = DsmcFloatEmulation(design, bits)
    t, g = emu.t, design.gains
    if law_coefficients(design).c_d == 0.0:
        return ()
    lam = g.lambda_p + g.lambda_i
    out = []
    # inside the boundary layer: s = (lambda_p + lambda_i) e at a few depths
    for frac in (0.1, 0.5, -0.7):
        p = _isolated(design, bits, frac * float(g.phi) / lam)
        if p:
            out.append(p)
    # just past +-phi: s some units in the last place beyond the threshold, where a phi
    # a few units larger would take the boundary-layer branch instead
    for sign in (1.0, -1.0):
        edge = sign * emu.k["phi"]
        for _ in range(12):
            edge = np.nextafter(edge, t(sign * np.inf))
        p = _isolated(design, bits, float(edge) / lam)
        if p:
            out.append(p)
    return tuple(out)
