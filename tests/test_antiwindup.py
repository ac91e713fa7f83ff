"""Float and fixed point agree on anti-windup (issue 12): after a long saturation and a
reversal, the compiled f32, f64 and q15 files give the same u, and the float files would
not without their clamp of eps.

The scenario is an open-loop replay (the same inputs, all on the q15 grid, into every
compiled file): 3000 steps with the measurement stuck half a full scale below a target half
a full scale above it (u pinned at u_max, e = -x_fullscale every step, eps winds up), then
the reversal: the measurement at the target and the target 20 um below, so that e = +20 um
every step, u ramps down at c_i e per step and eps unwinds. With eps held at eps_max the
switching term leaves its saturation after about 190 steps of the ramp; without the clamp
eps sits near -192 000 um and the switching term stays saturated for about 9600 steps, so
u drifts 2 c_s per step away (221 q15 LSB over the ramp, measured).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from dsmc_codegen.api import Options, emit
from dsmc_codegen.design.discretise import eps_max
from dsmc_codegen.design.model import Design
from dsmc_codegen.fixed.floats import bound_at_least
from dsmc_codegen.fixed.formats import parse_format
from dsmc_codegen.fixed.io import x_from_phys
from dsmc_codegen.prove.build import build_files

N_SAT, N_REV, DELTA = 3000, 700, 20.0
DESIGN = Design()
FS = DESIGN.scaling.x_fullscale
U_LSB = DESIGN.scaling.u_fullscale * 2.0**-15  # one q15 output LSB, V
X_MEAS = np.r_[np.full(N_SAT, -0.5 * FS), np.full(N_REV, 0.5 * FS)]
X_REF = np.r_[np.full(N_SAT, 0.5 * FS), np.full(N_REV, 0.5 * FS - DELTA)]
# What each format may differ from f64 on this replay, in q15 LSB. f32: its rounding, far
# below an LSB (measured 0.23). q15: the per-step error of about one LSB, and the
# quantisation of c_i, which the incremental law integrates over the 600-step ramp of
# 111 LSB per step (measured 9.5 for the DSMC, 3.4 for the PID).
TOLERANCE = {"f32": 1.0, "q15": 16.0}


def _without_float_clamp(c_text: str) -> str:
    out, n = re.subn(r"    if \(eps > DSMC_EPS_MAX\) \{.*?\n    \}\n", "", c_text, flags=re.S)
    assert n == 1, "the float step's clamp of eps was not found"
    return out


def replay(fmt: str, controller: str = "dsmc", mutate=None) -> tuple[np.ndarray, object]:
    """u in V for the scenario through the compiled files of ``fmt``, and the state after it."""
    files = emit(DESIGN, Options(parse_format(fmt), controller, controller))
    if mutate is not None:
        files = dict(files, **{f"{controller}.c": mutate(files[f"{controller}.c"])})
    c = build_files(files, controller)
    f = parse_format(fmt)
    if f.is_fixed:
        u, states = c.run_traced(x_from_phys(X_MEAS, f, FS), x_from_phys(X_REF, f, FS))
        return u.astype(float) * U_LSB, states
    u, states = c.run_traced(X_MEAS, X_REF)
    return u.astype(float), states


@pytest.fixture(scope="module")
def f64():
    return replay("f64")


@pytest.mark.parametrize("fmt", ["f32", "q15"])
def test_after_a_long_saturation_and_a_reversal_the_formats_agree(f64, fmt):
    u64, _ = f64
    u, _ = replay(fmt)
    assert u64[N_SAT - 1] == DESIGN.limits.u_max and u64[-1] == DESIGN.limits.u_min  # both limits are reached
    assert np.abs(u - u64).max() <= TOLERANCE[fmt] * U_LSB


@pytest.mark.parametrize("fmt", ["f32", "f64"])
def test_the_float_files_hold_eps_at_the_fixed_point_bound(f64, fmt):
    _, states = f64 if fmt == "f64" else replay(fmt)
    bits = 32 if fmt == "f32" else 64
    held = bound_at_least(eps_max(DESIGN), bits)
    assert float(held) == 3940.0 == eps_max(DESIGN)  # (phi + 2 lambda_p x_fullscale) / lambda_i for DSMC #1
    assert np.all(states["eps"][1:N_SAT + 1] >= -held) and states["eps"][N_SAT] == -held


def test_without_the_float_clamp_the_float_files_wind_up(f64):
    """The mutant the test above exists for: the float step with its clamp of eps removed
    departs from f64 (and so from q15) by far more than any format's tolerance."""
    u64, _ = f64
    u, states = replay("f32", mutate=_without_float_clamp)
    assert states["eps"][N_SAT] < -100_000
    assert np.abs(u - u64).max() > 10 * TOLERANCE["q15"] * U_LSB


def test_the_pid_already_agrees_its_integral_is_conditional_in_every_format():
    """The PID's fixed-point integral has no clamp of its own (its bound follows from the
    conditional integration both do), so f32 and q15 agree on the same scenario."""
    u64, _ = replay("f64", "pid")
    for fmt in ("f32", "q15"):
        u, _ = replay(fmt, "pid")
        assert np.abs(u - u64).max() <= TOLERANCE[fmt] * U_LSB
