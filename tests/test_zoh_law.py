"""The ZOH-aware law's float64 reference and gain rule (controllers.zoh.law) against the bars of
its design, on the exact sampled plant with 16-bit sensor and DAC and +-10 V
(sim.law_runs; bench/law_table.py prints the full table)."""

from __future__ import annotations

import numpy as np
import pytest

from dsmc_codegen.controllers.dsmc.reference import DsmcReference
from dsmc_codegen.controllers.zoh.law import ZohLawReference, ZohModel, gain_rule
from dsmc_codegen.design.model import Design, Plant
from dsmc_codegen.errors import DsmcError
from dsmc_codegen.sim import law_runs as L

RESONANCE_100HZ = Plant.from_tf([4e6], [1, 50, 4e5])


@pytest.mark.parametrize("T, regime", [(4e-3, "B"), (1e-3, "B"), (2e-4, "A"), (5e-5, "A"), (2e-5, "A")])
def test_regime_follows_omega_n_T(T, regime):
    g = gain_rule(Design(T=T))
    assert g.regime == regime
    assert g.lambda_a == pytest.approx(1.0) and g.eta > 0 and g.phi > g.eta and 0 < g.sigma < 1


@pytest.mark.parametrize("T", [2e-4, 1e-4, 2e-5])
def test_sliding_poles_are_placed_exactly(T):
    """The roots of Q(z) = lambda_v Gamma2 (z - 1)^2 + (b1 z + b2)(lambda_A z - lambda_p) are
    exp(-2 pi f1 T) and exp(-2 pi 3 f1 T): the ZOH zero -b2/b1 is not among them."""
    d = Design(T=T)
    g, m = gain_rule(d), ZohModel.of(d)
    q = (g.lambda_v * m.Gamma[1] * np.array([1.0, -2.0, 1.0])
         + np.convolve([m.b1, m.b2], [g.lambda_a, -g.lambda_p]))
    roots = np.sort(np.roots(q).real)
    want = np.sort([np.exp(-2 * np.pi * g.f1 * T), np.exp(-2 * np.pi * 3 * g.f1 * T)])
    np.testing.assert_allclose(roots, want, rtol=1e-9)


def test_the_velocity_reconstruction_is_exact():
    """R gives v_k-1 and f from three positions and two inputs of the ZOH model itself."""
    d = Design(T=1e-4)
    ref, m = ZohLawReference(d), ZohModel.of(d)
    rng = np.random.default_rng(3)
    X, f = np.array([1.5, -2000.0]), 0.37
    xs, us = [X[0]], []
    for _ in range(2):
        u = float(rng.uniform(-3, 3))
        X = m.Phi @ X + m.Gamma * (u + f)
        xs.append(X[0])
        us.append(u)
    v1, f1 = ref.R @ np.array([xs[2], xs[1], xs[0], us[1], us[0]])
    assert v1 == pytest.approx(X[1], rel=1e-9) and f1 == pytest.approx(f, rel=1e-9)


@pytest.mark.parametrize("T", [2e-4, 5e-5])
def test_regime_a_meets_its_bars(T):
    """T <= 200 us: overshoot <= 2 %, 2 % settling <= 10 ms, steady-state RMSE <= 3 nm, no limit
    cycle, 5 Hz sine RMSE <= 5 nm; on every corner no divergence or cycle, overshoot <= 10 %."""
    d = Design(T=T)
    r = L.step_response(ZohLawReference, d, d.plant, 0.1)
    assert r.overshoot_pct <= 2.0 and r.settling_s <= 0.010 and r.ss_rmse_um <= 0.003 and not r.limit_cycle, r
    assert L.sine_rmse(ZohLawReference, d, d.plant, 5.0) <= 0.005
    for p in L.corners(d.plant):
        c = L.step_response(ZohLawReference, d, p, 0.1)
        assert not c.diverged and not c.limit_cycle and c.overshoot_pct <= 10.0, (p, c)


@pytest.mark.parametrize("T", [4e-3, 1e-3])
def test_regime_b_meets_its_bars(T):
    """T = 1 ms and 4 ms: overshoot <= 5 %, settling <= 150 ms, no +-10 V cycle; on the corners
    no divergence or cycle and overshoot <= 10 % (the paper's law diverges at 1 ms)."""
    d = Design(T=T)
    r = L.step_response(ZohLawReference, d, d.plant, 0.6)
    assert r.overshoot_pct <= 5.0 and r.settling_s <= 0.150 and not r.limit_cycle, r
    for p in L.corners(d.plant):
        c = L.step_response(ZohLawReference, d, p, 0.6)
        assert not c.diverged and not c.limit_cycle and c.overshoot_pct <= 10.0, (p, c)


def test_the_paper_law_is_what_it_replaces():
    """Not vacuous: the same measurement finds the paper's law (DSMC #1) cycling at 100 us and
    diverging at 1 ms on the same plant."""
    assert L.step_response(DsmcReference, Design(T=1e-4), Design().plant, 0.1).limit_cycle
    assert L.step_response(DsmcReference, Design(T=1e-3), Design().plant, 0.3).diverged


def test_another_plant():
    """The rule is for any identified b, k, d: a 100 Hz resonance at 200 us and 1 ms."""
    for T in (2e-4, 1e-3):
        d = Design(T=T, plant=RESONANCE_100HZ)
        r = L.step_response(ZohLawReference, d, d.plant, 0.1)
        assert r.overshoot_pct <= 2.0 and r.settling_s <= 0.010 and not r.limit_cycle, (T, r)


def test_the_knob_and_its_refusal():
    d = Design(T=1e-4)
    slow, fast = gain_rule(d, 50.0), gain_rule(d, 150.0)
    assert slow.f1 == 50.0 and fast.f1 == 150.0 and slow.lambda_v != fast.lambda_v
    r = L.step_response(lambda dd: ZohLawReference(dd, slow), d, d.plant, 0.1)
    assert r.settling_s > 0.010 and not r.limit_cycle  # a third of the bandwidth: slower, still clean
    with pytest.raises(DsmcError, match="--bandwidth: must be positive"):
        gain_rule(d, 0.0)
