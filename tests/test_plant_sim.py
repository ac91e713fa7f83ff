"""Plant simulators, the closed-loop runner and the PID baseline (dsmc_codegen.sim.plants,
dsmc_codegen.controllers.pid.reference). Every tolerance is stated with where it comes from."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from dsmc_codegen.design.discretise import discretise, qsd_width
from dsmc_codegen.errors import DsmcError
from dsmc_codegen.design.model import GAIN_PRESETS, PAPER_PLANT, PID_PRESETS, Design, Limits
from dsmc_codegen.controllers.pid.reference import PidConvention, PidReference
from dsmc_codegen.sim.plants import (BoucWen, Creep, Dac, DiscretePlant, ForceStep, Sensor, ZohPlant, expm,
                                    run_closed_loop, state_matrices, zoh_matrices)
from dsmc_codegen.controllers.dsmc.reference import DsmcReference, sat
from dsmc_codegen.sim.trajectories import setpoint_step, sinusoid

T = 0.004
D1 = Design(gains=GAIN_PRESETS["dsmc1"], pid=PID_PRESETS["pid1"])
D2 = Design(gains=GAIN_PRESETS["dsmc2"], pid=PID_PRESETS["pid2"])


def rk4_periods(plant, T, forcing, x0=(0.0, 0.0), substeps=400):
    """Reference: classical RK4 of x'' = -b x' - k x + f with f held over each period."""
    b, k = plant.b, plant.k
    h = T / substeps
    x, v = x0
    out = []
    for f in forcing:
        def acc(x_, v_):
            return -b * v_ - k * x_ + f
        for _ in range(substeps):
            k1x, k1v = v, acc(x, v)
            k2x, k2v = v + h / 2 * k1v, acc(x + h / 2 * k1x, v + h / 2 * k1v)
            k3x, k3v = v + h / 2 * k2v, acc(x + h / 2 * k2x, v + h / 2 * k2v)
            k4x, k4v = v + h * k3v, acc(x + h * k3x, v + h * k3v)
            x += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
            v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        out.append((x, v))
    return np.array(out)


# ----------------------------------------------------------------------------- ZOH exactness

def test_closed_form_exponential_matches_taylor_expm():
    A, B = state_matrices(PAPER_PLANT)
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[:2, 2] = A, B
    E = expm(aug * T)
    Phi, Gamma = zoh_matrices(PAPER_PLANT, T)
    # both are float64 computations of the same matrix; squaring 2^7 times costs ~1e-12
    np.testing.assert_allclose(Phi, E[:2, :2], rtol=0, atol=1e-10 * np.abs(Phi).max())
    np.testing.assert_allclose(Gamma, E[:2, 2], rtol=1e-9)


def test_zoh_poles_are_the_sampled_continuous_poles():
    Phi, _ = zoh_matrices(PAPER_PLANT, T)
    s = np.roots([1.0, PAPER_PLANT.b, PAPER_PLANT.k])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Phi)), np.sort_complex(np.exp(s * T)), rtol=1e-12)


@pytest.mark.parametrize("plant_kw", [dict(), dict(b=5000.0, k=1e6, d=1e7), dict(b=126.8, k=0.0, d=1.141e8)])
def test_zoh_plant_matches_fine_rk4(plant_kw):
    from dsmc_codegen.design.model import Plant
    plant = Plant(**plant_kw) if plant_kw else PAPER_PLANT
    design = Design(plant=plant)
    rng = np.random.default_rng(1)
    u = rng.uniform(-1, 1, 40)
    p = rng.uniform(-1e7, 1e7, 40)
    sim = ZohPlant(design, perturbation=p)
    sim.reset(0.0)
    xs = np.array([sim.advance(ui) for ui in u])
    ref = rk4_periods(plant, T, plant.d * u + p)[:, 0]
    # RK4, h = 10 us, omega_n h = 0.024: global error ~ (omega h)^4 ~ 3e-7 relative per unit
    # time at most; measured 1e-10. Tolerance 1e-7 of the signal scale.
    scale = np.abs(ref).max()
    np.testing.assert_allclose(xs, ref, rtol=0, atol=1e-7 * scale)


# ----------------------------------------------------------------------------- discrete plant (5)

def test_discrete_plant_satisfies_eq5_exactly():
    dm = discretise(D1)
    rng = np.random.default_rng(2)
    n = 300
    u = rng.uniform(-2, 2, n)
    p = rng.uniform(-1e6, 1e6, n)
    plant = DiscretePlant(D1, perturbation=p)
    plant.reset(1.5)
    x = np.concatenate([[1.5, 1.5], [plant.advance(ui) for ui in u]])  # x_-1, x_0, x_1..x_n
    lhs = dm.mbar * x[:-2] + dm.bbar * x[1:-1] + dm.kbar * x[2:]
    rhs = dm.dbar * u + p
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-9 * np.abs(rhs).max())


def test_discrete_and_zoh_static_gain_and_force_mapping():
    f = ForceStep(t_on=0.0)
    assert f.static_deflection_um == pytest.approx(8.3736, rel=1e-4)
    for plant in (DiscretePlant(D1, perturbation=f.perturbation(PAPER_PLANT)),
                  ZohPlant(D1, perturbation=f.perturbation(PAPER_PLANT))):
        plant.reset(0.0)
        for _ in range(500):  # 2 s, 127 time constants of 2/b = 15.8 ms
            x = plant.advance(0.0)
        assert x == pytest.approx(f.static_deflection_um, rel=1e-9)
        # and the rest input holds x at rest
        plant2 = type(plant)(D1)
        plant2.reset(3.0)
        u = plant2.rest_input(3.0)
        assert max(abs(plant2.advance(u) - 3.0) for _ in range(50)) < 1e-12


def test_force_step_timing_same_period_on_both_plants():
    f = ForceStep(t_on=10 * T, force_mN=25.0)
    for cls in (DiscretePlant, ZohPlant):
        plant = cls(D1, perturbation=f.perturbation(PAPER_PLANT))
        plant.reset(0.0)
        xs = [plant.advance(0.0) for _ in range(12)]
        # period j = 10 ([t_10, t_11)) is the first with the force: x(t_11) = xs[10] moves
        assert xs[9] == 0.0 and xs[10] > 0.0


# ----------------------------------------------------------------------------- DSMC on plant (5)

def test_dsmc_on_exact_discrete_plant_tracks_exactly_without_perturbation():
    for design, ref in ((D1, setpoint_step(T)), (D2, sinusoid(T))):
        tr = run_closed_loop(DsmcReference(design), DiscretePlant(design), ref)
        # exact model, p = 0: p~ = 0, the law is deadbeat: x_k = xd_k from the first step
        assert np.abs(tr.e).max() < 1e-9 * max(1.0, np.abs(ref.x).max())
        assert np.abs(tr.s).max() < 1e-6


@pytest.mark.parametrize("design", [D1, D2], ids=["dsmc1", "dsmc2"])
def test_dsmc_sliding_function_obeys_eq21_and_stays_in_qsd(design):
    """Plant (5) with a perturbation: s_k - s_k-1 = -(lambda_A/kbar)(lambda_S sat(s_k-1) - (p_k - p_k-1))
    and |s_k - s_k-1| <= QSD of eq. (26) with delta_p = max |p_k - p_k-1|."""
    n = 1500
    t = np.arange(n) * T
    p = 2e6 * np.sin(2 * math.pi * 3.0 * t) + np.where(t >= 1.7, 5e7, 0.0)
    ref = sinusoid(T, duration=(n - 1) * T)
    tr = run_closed_loop(DsmcReference(design), DiscretePlant(design, perturbation=p), ref)
    dm, g = discretise(design), design.gains
    s = tr.s
    # s[j] = s_k-1 with k = j + 1; s[j+1] - s[j] is driven by p_k - p_k-1 with p_k = p[j]
    ds = np.diff(s)
    dp = np.diff(np.concatenate([[0.0], p]))[:-1]  # p_k - p_k-1 for the step producing x(t_{j+1})
    sats = np.array([sat(v, g.phi) for v in s[:-1]])
    predicted = -(g.lambda_a / dm.kbar) * (g.lambda_s * sats - dp)
    np.testing.assert_allclose(ds, predicted, rtol=0, atol=1e-9 * max(1.0, np.abs(predicted).max()))
    bound = qsd_width(design, dm, delta_p=float(np.abs(dp).max()))
    assert np.abs(ds).max() <= bound * (1 + 1e-9)
    # without the force step the variation stays within the perturbation-free QSD + the sine's share
    assert np.abs(ds[np.abs(dp) < 1e6]).max() <= qsd_width(design, dm, delta_p=2e6 * 2 * math.pi * 3 * T) * 1.0001


def test_dsmc_reaches_sliding_mode_from_an_initial_error():
    design = D2
    dm, g = discretise(design), design.gains
    plant = DiscretePlant(design)
    plant.reset(5.0)  # plant at 5 um, controller believes 0
    c = DsmcReference(design)
    c.init(0.0, 0.0)
    x, ss, es = 5.0, [], []
    for _ in range(2000):
        u = c.step(x, 0.0)
        ss.append(c.state.s)
        es.append(x)
        x = plant.advance(u)
    ss = np.array(ss)
    # p~ = 0 after the first step: |s| is non-increasing (eq. 24) and every step is within the QSD
    assert np.all(np.abs(ss[2:]) <= np.abs(ss[1:-1]) + 1e-12)
    assert np.abs(np.diff(ss[1:])).max() <= g.lambda_a * g.lambda_s / dm.kbar * (1 + 1e-9)
    assert abs(es[-1]) < 1e-3 and abs(ss[-1]) < 1e-3


# ----------------------------------------------------------------------------- hysteresis

def _rk4_in_u(bw, h, u0, u1, n=20000):
    du = (u1 - u0) / n
    sg = math.copysign(1.0, du)

    def f(hh):
        return bw.alpha - bw.beta * sg * hh - bw.gamma * abs(hh)
    for _ in range(n):
        k1 = f(h)
        k2 = f(h + du / 2 * k1)
        k3 = f(h + du / 2 * k2)
        k4 = f(h + du * k3)
        h += du / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return h


@pytest.mark.parametrize("h,u0,u1", [(0.0, 0.0, 10.0), (-2.5, -3.0, 5.0), (2.9, 10.0, -10.0), (0.4, 3.0, 2.9),
                                     (-1.0, 1.0, 1.2), (1.0, -1.0, -1.5)])
@pytest.mark.parametrize("bw", [BoucWen(), BoucWen(alpha=0.2, beta=0.05, gamma=0.05), BoucWen(alpha=0.3, beta=0.08, gamma=-0.02)])
def test_bouc_wen_closed_form_matches_rk4(bw, h, u0, u1):
    # RK4 in u with 20 000 steps: truncation ~ (c du)^4 ~ 1e-16; the kink at h = 0 costs one
    # step's O(du^2) ~ 2.5e-13. Tolerance 1e-9 V.
    assert bw.jump(h, u0, u1) == pytest.approx(_rk4_in_u(bw, h, u0, u1), abs=1e-9)


def test_bouc_wen_path_additivity():
    bw = BoucWen()
    h_direct = bw.jump(-1.0, -2.0, 6.0)
    h = -1.0
    for a, b in zip(np.linspace(-2, 6, 50)[:-1], np.linspace(-2, 6, 50)[1:]):
        h = bw.jump(h, a, b)
    assert h == pytest.approx(h_direct, abs=1e-12)


def _loop_width(bw, T_sim=2e-4, freq=1.0, amp=10.0):
    design = Design(T=T_sim)
    plant = ZohPlant(design, hysteresis=bw)
    plant.reset(0.0)
    n_per = int(round(1 / (freq * T_sim)))
    t = np.arange(3 * n_per) * T_sim
    u = amp * np.sin(2 * math.pi * freq * t)
    x = np.array([plant.advance(ui) for ui in u])
    # x(t_{j+1}) belongs to u[j] (held over the period); last cycle only
    uu, xx = u[-n_per:], x[-n_per:]
    rising = np.gradient(uu) > 0
    grid = np.linspace(-0.98 * amp, 0.98 * amp, 400)
    ia, idd = np.argsort(uu[rising]), np.argsort(uu[~rising])
    xa = np.interp(grid, uu[rising][ia], xx[rising][ia])
    xd = np.interp(grid, uu[~rising][idd], xx[~rising][idd])
    return float(np.max(np.abs(xa - xd)) / (xx.max() - xx.min())), float(xx.max() - xx.min())


def test_default_hysteresis_loop_is_10_to_15_percent_of_stroke():
    width, stroke = _loop_width(BoucWen())
    assert 0.10 <= width <= 0.15, width
    # stroke for +-10 V: d_h/k = 19.2/(1 - alpha) = 29.5 um/V times the 14.05 V range of u - h
    # on the loop (the linear model alone: 384 um)
    assert 400 < stroke < 430, stroke
    # same loop at half the sampling period: the measurement is converged
    width2, _ = _loop_width(BoucWen(), T_sim=1e-4)
    assert abs(width2 - width) < 2e-3


def test_hysteresis_small_signal_gain_is_normalised():
    design = Design(T=1e-3)
    plant = ZohPlant(design, hysteresis=BoucWen())
    plant.reset(0.0)
    for _ in range(400):
        x = plant.advance(0.01)
    # tiny step from h = 0: dh/du = alpha, gain d/(1-alpha) (1 - alpha) = d: static x = d/k * u
    assert x == pytest.approx(PAPER_PLANT.d / PAPER_PLANT.k * 0.01, rel=2e-3)


def test_creep_settles_to_fraction():
    design = Design(T=0.01)
    plant = ZohPlant(design, creep=Creep(fraction=0.05, tau=0.5))
    plant.reset(0.0)
    for _ in range(1000):  # 10 s = 20 tau
        x = plant.advance(1.0)
    assert x == pytest.approx(PAPER_PLANT.d / PAPER_PLANT.k * 1.05, rel=1e-6)


def test_bad_hysteresis_parameters_are_refused():
    with pytest.raises(DsmcError, match="hysteresis.beta"):
        BoucWen(beta=0.01, gamma=0.02)
    with pytest.raises(DsmcError, match="hysteresis.alpha"):
        BoucWen(alpha=1.5)


# ----------------------------------------------------------------------------- sensor, DAC

def test_sensor_quantisation_and_seeded_noise():
    s = Sensor(resolution=0.025)
    assert s.quantise(0.0124) == 0.0 and s.quantise(0.0126) == pytest.approx(0.025)
    assert s.quantise(-0.0376) == pytest.approx(-0.05)
    n1 = Sensor(noise_std=0.01, seed=7).noise(100)
    n2 = Sensor(noise_std=0.01, seed=7).noise(100)
    np.testing.assert_array_equal(n1, n2)
    assert 0.005 < n1.std() < 0.015


def test_dac_16_bit():
    dac = Dac()
    assert dac.lsb == pytest.approx(20 / 65536)
    assert dac.convert(0.0) == 0.0
    assert dac.convert(100.0) == pytest.approx(32767 * dac.lsb)
    assert dac.convert(-100.0) == pytest.approx(-10.0)
    assert abs(dac.convert(1.2345) - 1.2345) <= dac.lsb / 2


# ----------------------------------------------------------------------------- runner

class _Recorder:
    def __init__(self):
        self.calls = []
        self.inited = None

    def init(self, x0, u0):
        self.inited = (x0, u0)

    def step(self, x_meas, x_ref):
        self.calls.append((x_meas, x_ref))
        return 0.1 * len(self.calls)


def test_runner_timing_convention():
    ref = np.arange(6, dtype=float)
    rec = _Recorder()
    plant = DiscretePlant(D1)
    tr = run_closed_loop(rec, plant, ref, x0=0.0)
    assert rec.inited == (0.0, 0.0)
    # step j gets x(t_j) and xd(t_{j+1}); the last target is repeated
    assert [c[1] for c in rec.calls] == [1, 2, 3, 4, 5, 5]
    np.testing.assert_array_equal([c[0] for c in rec.calls], tr.x_meas)
    np.testing.assert_array_equal(tr.x_ref, ref)
    # x[j+1] is the plant's response to u[j]
    p2 = DiscretePlant(D1)
    p2.reset(0.0)
    expect = [0.0] + [p2.advance(u) for u in tr.u[:-1]]
    np.testing.assert_allclose(tr.x, expect, rtol=0, atol=0)
    assert tr.s is None and tr.T == pytest.approx(T)


def test_runner_applies_sensor_and_dac():
    tr = run_closed_loop(DsmcReference(D1), ZohPlant(D1), setpoint_step(T, duration=1.2), sensor=Sensor(),
                         dac=Dac())
    assert np.all(np.abs(tr.x_meas / 0.025 - np.round(tr.x_meas / 0.025)) < 1e-9)
    assert np.all(np.abs(tr.u / Dac().lsb - np.round(tr.u / Dac().lsb)) < 1e-6)
    assert np.abs(tr.u - tr.u_cmd).max() <= Dac().lsb / 2 + 1e-12


def test_runner_records_the_perturbation_of_each_period():
    f = ForceStep(t_on=0.5)
    tr = run_closed_loop(DsmcReference(D2), ZohPlant(D2, perturbation=f.perturbation(PAPER_PLANT)),
                         sinusoid(T, duration=1.0))
    expect = np.where(tr.t >= 0.5 - 1e-12, f.p_amplitude(PAPER_PLANT), 0.0)
    np.testing.assert_array_equal(tr.p, expect)


def test_runner_speed_with_hysteresis():
    ref = sinusoid(T)  # 1001 samples
    plant = ZohPlant(D2, hysteresis=BoucWen(), perturbation=ForceStep().perturbation(PAPER_PLANT))
    c = DsmcReference(D2)
    run_closed_loop(c, plant, ref, sensor=Sensor(noise_std=0.01), dac=Dac())  # warm-up
    t0 = time.perf_counter()
    run_closed_loop(c, plant, ref, sensor=Sensor(noise_std=0.01), dac=Dac())
    assert time.perf_counter() - t0 < 0.3  # measured ~8 ms on the 2-core dev machine


# ----------------------------------------------------------------------------- PID

def test_pid_conventions_and_sign():
    d = Design(pid=PID_PRESETS["pid1"])
    c = PidReference(d)
    assert (c.kp, c.ki_s, c.kd_s) == pytest.approx((0.017, 0.534 * T, 0.0002))
    assert PidReference(d, convention="per_sample").ki_s == pytest.approx(0.534)
    assert PidReference(d, convention=PidConvention.CONTINUOUS).kd_s == pytest.approx(0.0002 / T)
    c.init(0.0, 0.0)
    # aligned: the first call sees xd_prev = x0 = 0, x = -1: e = xd - x = +1
    u = c.step(-1.0, 5.0)
    assert u == pytest.approx(0.017 * 1 + 0.534 * T * 1 + 0.0002 * 1)
    la = PidReference(d, error_timing="lookahead")
    la.init(0.0, 0.0)
    assert la.step(-1.0, 5.0) == pytest.approx((0.017 + 0.534 * T + 0.0002) * 6)
    with pytest.raises(DsmcError, match="pid.convention"):
        PidReference(d, convention="nope")


def test_pid_bumpless_init_and_anti_windup():
    d = Design(pid=PID_PRESETS["pid2"], limits=Limits(-1.0, 1.0))
    c = PidReference(d)
    c.init(0.0, 0.5)
    assert c.step(0.0, 0.0) == pytest.approx(0.5)
    # a large error saturates the output; the integral must not wind up while it does
    for _ in range(500):
        u = c.step(0.0, 100.0)
    assert u == 1.0
    integral_sat = c.state.integral
    for _ in range(500):
        c.step(0.0, 100.0)
    assert c.state.integral == integral_sat
    # reversing the error leaves saturation at once (no wound-up integral to unwind)
    c.step(100.0, 100.0)
    assert c.step(100.0, 100.0) < 1.0


def test_pid1_on_discrete_plant_matches_spec_quick_check():
    from dsmc_codegen.sim.metrics import settling_time
    ref = setpoint_step(T)
    tr = run_closed_loop(PidReference(D1), DiscretePlant(D1), ref)
    ts = settling_time(tr.t, tr.x, t_step=1.0, x_start=0.0, x_final=20.0)
    assert 0.3 < ts < 0.4  # the PID #1 baseline settles in about 0.35 s on plant (5)
    tr2 = run_closed_loop(PidReference(D1, convention="per_sample"), DiscretePlant(D1), ref)
    assert np.abs(tr2.u).max() == 10.0  # per-sample Ki: unstable, ends on the clamp
