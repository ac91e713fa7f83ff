"""Closed-loop investigation: the paper's DSMC and PID gains on three kinds of plant.

Run: ``python bench/investigate_closed_loop.py`` (about 2 s). Prints the tables quoted
below; the numbers in this docstring are from that output.

Plants: (5) = the backward-Euler model the DSMC is derived from (DiscretePlant);
ZOH = the identified continuous model (30) under an exact zero-order hold (ZohPlant);
ZOH+BW = ZOH with Bouc-Wen hysteresis in series, small-signal gain normalised to (30)
(the default BoucWen); ZOH+BWraw = the same without the normalisation (its small-signal
gain is (1 - alpha) = 0.65 of (30)); ZOHx0.65 = linear ZOH with d scaled by 0.65 (to
tell gain reduction from hysteresis). All runs: 25 nm sensor quantisation, 16-bit +-10 V
DAC, T = 4 ms, PID convention Ki*T, Kd per sample, "aligned" error.

Findings
--------
1. Backward Euler collapses the resonance. omega_n = sqrt(k) = 2438 rad/s (388 Hz,
   zeta = b / (2 omega_n) = 0.026) lies far above the 125 Hz Nyquist frequency:
   omega_n T = 9.75 rad, 1.55 resonance periods per sample. The exact ZOH model has its
   poles at exp(sT): |z| = e^{-bT/2} = 0.776 at +-2.818 rad/sample -- the resonance
   aliased to 112 Hz, lightly damped, close to z = -1 -- and a sampling zero at -0.764.
   Backward Euler maps s to z = 1/(1 - sT): |z| = sqrt(mbar/kbar) = 0.102 at +-1.443 rad,
   an almost static model, and no zero. Same DC gain d/k = 19.2 um/V, but:
   - first sample of the unit-step response (the gain x_k/u_k the law inverts):
     (5) dbar/kbar = 18.90 um/V, ZOH Gamma_x d = 33.45 um/V (1.770x); the ZOH step
     response rings 33.4, 9.8, 24.5, 17.1, 19.1, 20.6 where (5) says 18.9, 19.4, 19.2, ...
   - gain at 112 Hz: 91.1 vs 18.3 um/V; at Nyquist (z = -1): 60.4 vs 18.2 um/V.

2. DSMC #1 overshoots by 77 % on the linear ZOH plant because of that 1.77 ratio, not
   because of instability. On (5) the law is dead-beat (x_k = xd_k from the first sample;
   e = 0 up to sensor/DAC quantisation). For the 20 um step it outputs
   (kbar/dbar) 20 um = 1.058 V, which on (5) gives 20.0 um one sample later and on ZOH
   33.45 * 1.058 = 35.4 um: +77.0 % (the table: 77.0 %). The one-step-delayed perturbation
   estimate then absorbs the mismatch; e rings at the aliased resonance and settles
   (5 % settling 0.052 s). The linearised loop (controller in its boundary layer + ZOH) is
   stable: spectral radius 0.9995 (the slow lambda_I/lambda_A integral mode), resonant pair
   -0.782 +- 0.246j. It stays stable for any plant-gain scale 0.02-3 and any zeta >= 0.01.
   No choice of lambda_P, lambda_S removes the first-sample overshoot: the equivalent
   control inverts (5)'s first-sample gain. (Hysteresis does not remove it either: 80 %.)

3. DSMC #2 is unstable on the linear ZOH plant: closed-loop pole at z = -1.357, a
   Nyquist-rate oscillation (the runs end on the +-10 V clamp). Its lambda_I/lambda_A
   = 2/3 (1/31 for DSMC #1) makes the per-sample integral increment c_i = 0.0353 V/um
   (0.0017 for DSMC #1), and at z = -1 the plant gain is 3.3x what (5) predicts. The
   linearised loop is stable only for a plant-gain scale g <= 0.68 (d -> g d), or for a
   resonance damping zeta >= 0.08 (k, d kept). Both PIDs are unstable on ZOH as well
   (poles -1.178 and -1.810): their Nyquist gain Kp + 2 Kd + Ki T/2 (0.0185 and 0.0342
   V/um) times 60.4 um/V is 1.12 and 2.06 > 1; stable for g <= 0.83 (PID #1), g <= 0.45
   (PID #2), or zeta >= 0.07 / 0.17.

4. "Stable once hysteresis was added" is gain reduction, not hysteretic damping. A
   Bouc-Wen element in series whose linear part keeps d of (30) (ZOH+BWraw) has a
   small-signal gain of 1 - dh/du = 1 - alpha = 0.650 from h = 0 and 0.525 just after a
   reversal on the major loop (h = +-2.5 V): always below DSMC #2's limit g = 0.68. That
   moves the Nyquist pole to -0.970 +- 0.183j (|z| = 0.988) and DSMC #2 tracks (MAXE% 1.6).
   A *linear* ZOH plant with d x 0.65 (ZOHx0.65) gives the same picture (MAXE% 1.9), which
   pins the cause on the gain. With the gain normalised so that the small-signal gain equals
   (30) (ZOH+BW, the default, 1.000 / 0.808 -- (30) was identified with a 0.5 V sine,
   i.e. in that regime) DSMC #2 diverges, hysteresis and all: the loop's dissipation does
   not stabilise it. Same for the PIDs: at g = 0.65 PID #1 is stable (limit 0.83),
   PID #2 is not (limit 0.45) -- exactly the ZOH+BWraw rows.

5. DSMC vs PID, the paper's gains (table of section 4):
   - (5): DSMC better on every tracking metric by orders of magnitude (dead-beat on its
     own model): settling 0 vs 0.348 s (the sample after the step; the DSMC gets xd one
     sample ahead), ssRMSE 0.0029 vs 0.0088 um, sin MAXE%/RMSE% 0.17/0.07 vs 17.1/12.0,
     arb 0.14/0.05 vs 12.8/5.5. Disturbance: peak error DSMC 8.24 um (= p/kbar: (5) deflects
     fully within one sample, before the delayed estimate can act) vs PID 6.93 um (its own
     lagging tracking error of -1.3 um at 1.7 s offsets the push); recovery to each
     controller's own pre-disturbance accuracy (1.1 max|e| over 0.9-1.7 s) DSMC 0.78 s
     (band 0.015 um, quantisation level; s decays inside the boundary layer by
     1 - lambda_A lambda_S/(kbar phi) = 0.980 per sample) vs PID 0.06 s (band 1.51 um);
     to the common band 1.51 um: DSMC 0.012 s vs PID 0.06 s.
   - ZOH, ZOH+BW: no comparison possible: DSMC #2, PID #1 and PID #2 diverge; only
     DSMC #1 runs (77-80 % overshoot; the paper saw none).
   - ZOH+BWraw, ZOHx0.65: set-point: DSMC #1 settles faster (0.34-0.36 s vs 0.49-0.51 s)
     but overshoots 15-17 % (PID: none); steady-state RMSE the PID wins (0.004-0.010 vs
     0.05 um): DSMC #1's s sits outside its boundary layer (s ~ -264 after the overshoot,
     wound up by eps) and creeps back at lambda_A lambda_S/kbar = 0.051 per sample, and
     while sat(s) = -1 the law has an equilibrium at e = lambda_A lambda_S/(lambda_I kbar)
     = 0.051 um -- the residual seen. Tracking and disturbance: PID #2 diverges, DSMC #2
     tracks (MAXE% 1.5-1.9, RMSE% 0.4-0.9; disturbance peak 14.6 um = Gamma_x p, the ZOH
     first-sample response to the force step, 1.74x its static 8.37 um).
   - Paper (hardware): ts 0.095/0.048 s PID/DSMC, ssRMSE 0.042/0.031, sin MAXE% 7.26/1.48,
     arb 18.86/2.86, Emax 27.67/4.75 um, recovery 0.30/0.18 s. Its gains belong to a plant
     that differs from (30) near the Nyquist frequency (the paper notes the model's phase
     error from 20 Hz on); judged against (30) under an exact ZOH they are not stable.
   - PID convention: only Ki*T with Kd per sample is stable even on (5); Ki per sample as
     printed, or Kd/T, diverge on every plant.

6. A shorter T does not help with these gains (the paper suggests it would): on the
   linear ZOH plant DSMC #1 is unstable for T <= 1 ms (rho 1.26 at 1 ms, 1.14 at 0.1 ms)
   and DSMC #2 for every T tried (rho 1.19-1.59). Section 7 shows why, for small T: the
   ZOH model of a relative-degree-2 plant has a sampling zero that tends to -1 (-0.949 at
   1 ms, -0.996 at 0.1 ms); (5) has none. Plant (5) with only an input zero at -c added
   already destabilises the DSMC at T = 0.1 ms (DSMC #1 for c >= 0.7, DSMC #2 for
   c >= 0.5), while at T = 4 ms it is harmless for c up to 0.9. The law is a near
   dead-beat inversion of (5); with a one-sample-delayed perturbation estimate it cannot
   absorb a zero near -1. The same happens with a well-damped plant (zeta = 0.7, model
   matched): rho 1.06 (DSMC #1), 1.30 (DSMC #2) at T = 0.1 ms.

Speed: 40 runs of 1001 steps take ~0.3-0.4 s (6-10 ms a run, hysteresis included).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dsmc_codegen.sim import metrics as M  # noqa: E402
from dsmc_codegen.design.discretise import discretise  # noqa: E402
from dsmc_codegen.design.stability import loop_matrix  # noqa: E402
from dsmc_codegen.design.model import GAIN_PRESETS, PID_PRESETS, Design, Limits, Plant  # noqa: E402
from dsmc_codegen.controllers.pid.reference import PidReference, PidState  # noqa: E402
from dsmc_codegen.sim.plants import (BoucWen, Dac, DiscretePlant, ForceStep, Sensor, ZohPlant,  # noqa: E402
                                    run_closed_loop, zoh_matrices)
from dsmc_codegen.controllers.dsmc.reference import DsmcReference, DsmcState  # noqa: E402
from dsmc_codegen.sim.trajectories import arbitrary_motion, setpoint_step, sinusoid  # noqa: E402

T = 0.004
D1 = Design(gains=GAIN_PRESETS["dsmc1"], pid=PID_PRESETS["pid1"])
D2 = Design(gains=GAIN_PRESETS["dsmc2"], pid=PID_PRESETS["pid2"])
RAW = 1.0 - BoucWen().alpha  # 0.65


# ------------------------------------------------------------------------- linear models

def ss_be(design: Design, g: float = 1.0):
    """Plant (5) as x_state_k = A x_state_k-1 + B u_k, measured y = C x_state (= x_k-1 at call k)."""
    dm = discretise(design)
    A = np.array([[-dm.bbar / dm.kbar, -dm.mbar / dm.kbar], [1.0, 0.0]])
    B = np.array([g * dm.dbar / dm.kbar, 0.0])
    return A, B, np.array([1.0, 0.0])


def ss_zoh(design: Design, g: float = 1.0):
    Phi, Gamma = zoh_matrices(design.plant, design.T)
    return Phi, Gamma * design.plant.d * g, np.array([1.0, 0.0])


def freq_resp(A, B, w):
    """H(e^jw) of x_k / u_k (u_k acts on x_k; for (5) A,B produce [x_k, x_k-1])."""
    z = np.exp(1j * w)
    n = A.shape[0]
    # x_k = A x_k-1 + B u_k -> X = (I - A z^-1)^-1 B U ; output x_k = first state
    return (np.linalg.solve(np.eye(n) - A / z, B))[0]


def controller_io(c):
    if isinstance(c, DsmcReference):
        def get():
            st = c.state
            return [st.x2, st.x3, st.u_prev, st.eps]

        def put(v):
            c.state = DsmcState(x2=v[0], x3=v[1], xd_prev=0.0, u_prev=v[2], eps=v[3])
        return get, put, 4

    def get():
        st = c.state
        return [st.integral, st.e_prev]

    def put(v):
        c.state = PidState(integral=v[0], e_prev=v[1], xd_prev=0.0, u_prev=0.0)
    return get, put, 2


def closed_loop_matrix(c, A, B, C, scale=1e-7):
    """One-sample map of (plant state, controller state) for xd = 0, by unit perturbations
    (design.stability.loop_matrix, with the reference ``c`` put into and read from each
    state). Exact for a loop that is linear there (DSMC inside its boundary layer, no clamp).
    C is the first state (x_k-1 at call k), as loop_matrix measures it."""
    assert np.array_equal(C, np.eye(len(C))[0]), C
    get, put, nc = controller_io(c)

    def law(zc, x_meas):
        put(list(zc))
        return c.step(x_meas, 0.0), np.asarray(get())
    return loop_matrix(A, B, law, nc, scale)


def make_controller(kind: str, design: Design | None = None):
    design = design or design_of(kind)
    return DsmcReference(design) if kind.startswith("DSMC") else PidReference(design)


def design_of(kind: str) -> Design:
    return D1 if kind.endswith("1") else D2


def eig_cl(kind, ss, g=1.0, design=None):
    design = design or design_of(kind)
    c = make_controller(kind, design)
    c.init(0.0, 0.0)
    ev = np.linalg.eigvals(closed_loop_matrix(c, *ss(design, g)))
    return ev[np.argsort(-np.abs(ev))]


def stable_gain_interval(kind, ss=ss_zoh):
    gs = np.round(np.arange(0.02, 3.0001, 0.01), 2)
    ok = [g for g in gs if np.abs(eig_cl(kind, ss, g)).max() < 1.0]
    if not ok:
        return "none in 0.02-3"
    # report the contiguous stretches
    parts, start, prev = [], ok[0], ok[0]
    for g in ok[1:]:
        if g - prev > 0.0101:
            parts.append((start, prev))
            start = g
        prev = g
    parts.append((start, prev))
    return ", ".join(f"{a:.2f}-{b:.2f}" for a, b in parts)


def critical_zeta(kind):
    """Smallest damping ratio of the resonance (k, d fixed) for which the loop is stable on ZOH."""
    design = design_of(kind)
    wn = math.sqrt(design.plant.k)
    for zeta in np.round(np.arange(0.01, 2.0001, 0.01), 2):
        dz = design.with_(plant=Plant(b=2 * zeta * wn, k=design.plant.k, d=design.plant.d))
        c = make_controller(kind)  # the controller keeps the paper's model (30)
        c.init(0.0, 0.0)
        if np.abs(np.linalg.eigvals(closed_loop_matrix(c, *ss_zoh(dz)))).max() < 1.0:
            return zeta
    return math.nan


class ZeroPlant:
    """Plant (5) driven by (u_k + c u_k-1)/(1 + c): adds the input zero z = -c, keeps the DC gain."""

    def __init__(self, design: Design, c: float):
        self.dm, self.c, self.T = discretise(design), c, design.T
        self.reset(0.0)

    def reset(self, x0: float = 0.0) -> None:
        self.x1 = self.x2 = x0
        self.u_prev = 0.0

    def rest_input(self, x0: float) -> float:
        return 0.0

    def advance(self, u: float) -> float:
        dm = self.dm
        v = (u + self.c * self.u_prev) / (1.0 + self.c)
        self.u_prev = u
        x = (dm.dbar * v - dm.mbar * self.x2 - dm.bbar * self.x1) / dm.kbar
        self.x2, self.x1 = self.x1, x
        return x


def zoh_zero(plant: Plant, Ts: float) -> float:
    """Zero of the ZOH transfer function x/u = C (zI - Phi)^-1 Gamma (one zero, relative degree 2)."""
    Phi, G = zoh_matrices(plant, Ts)
    b1 = G[0]
    b0 = -Phi[1, 1] * G[0] + Phi[0, 1] * G[1]
    return float(-b0 / b1)


# ------------------------------------------------------------------------- simulations

def plants(design: Design, perturbation=None):
    scaled = design.with_(plant=Plant(b=design.plant.b, k=design.plant.k, d=design.plant.d * RAW))
    return {
        "(5)": DiscretePlant(design, perturbation),
        "ZOH": ZohPlant(design, perturbation),
        "ZOH+BW": ZohPlant(design, perturbation, hysteresis=BoucWen()),
        "ZOH+BWraw": ZohPlant(design, perturbation, hysteresis=BoucWen(normalise_gain=False)),
        "ZOHx0.65": ZohPlant(scaled, perturbation),
    }


SENSOR, DAC = Sensor(resolution=0.025), Dac()


def run(controller, plant, ref):
    return run_closed_loop(controller, plant, ref, sensor=SENSOR, dac=DAC)


def diverged(tr, ref_range):
    return bool(np.abs(tr.e).max() > 10.0 * ref_range or np.abs(tr.u_cmd).max() >= 10.0)


def fmt(v, nd=3):
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if math.isinf(v):
        return "inf"
    return f"{v:.{nd}g}"


def main() -> None:
    t_start = time.perf_counter()
    dm = discretise(D1)
    print("== 1. Discrete models of (30) at T = 4 ms ==")
    A_be, B_be, C_be = ss_be(D1)
    A_z, B_z, C_z = ss_zoh(D1)
    pz, pb = np.linalg.eigvals(A_z), np.linalg.eigvals(A_be)
    print(f"omega_n = {math.sqrt(D1.plant.k):.1f} rad/s ({math.sqrt(D1.plant.k) / 2 / math.pi:.0f} Hz), "
          f"zeta = {D1.plant.b / 2 / math.sqrt(D1.plant.k):.4f}, omega_n T = {math.sqrt(D1.plant.k) * T:.2f} rad, "
          f"Nyquist {1 / (2 * T):.0f} Hz")
    print(f"ZOH poles: |z| = {abs(pz[0]):.4f}, angle = +-{abs(np.angle(pz[0])):.4f} rad "
          f"(aliased {abs(np.angle(pz[0])) / (2 * math.pi * T):.0f} Hz)")
    print(f"BE  poles: |z| = {abs(pb[0]):.4f}, angle = +-{abs(np.angle(pb[0])):.4f} rad")
    print(f"first-sample gain x_k/u_k: (5) dbar/kbar = {dm.dbar / dm.kbar:.2f} um/V, "
          f"ZOH Gamma_x d = {B_z[0]:.2f} um/V, ratio {B_z[0] / (dm.dbar / dm.kbar):.3f}")
    print("unit-step response, um per V, samples 1..6:")
    for name, (A, B) in (("(5)", (A_be, B_be)), ("ZOH", (A_z, B_z))):
        x = np.zeros(2)
        ys = []
        for _ in range(6):
            x = A @ x + B
            ys.append(x[0])
        print(f"  {name:4s}", " ".join(f"{y:7.2f}" for y in ys))
    print("frequency response |H| um/V (phase deg) of x_k/u_k:")
    print("   f Hz  " + "".join(f"{f:>16g}" for f in (1.25, 20, 50, 100, 112, 125)))
    for name, (A, B) in (("(5)", (A_be, B_be)), ("ZOH", (A_z, B_z))):
        row = []
        for f in (1.25, 20, 50, 100, 112, 125):
            h = freq_resp(A, B, 2 * math.pi * f * T)
            row.append(f"{abs(h):8.2f}({math.degrees(np.angle(h)):6.1f})")
        print(f"   {name:5s}" + "".join(f"{r:>16s}" for r in row))

    print("\n== 2. Linearised closed loop (DSMC inside its boundary layer; xd = 0) ==")
    print(f"{'controller':10s} {'plant':10s} {'rho':>7s}  dominant eigenvalues")
    for kind in ("DSMC1", "DSMC2", "PID1", "PID2"):
        for pname, ss, g in (("(5)", ss_be, 1.0), ("ZOH", ss_zoh, 1.0), ("ZOHx0.65", ss_zoh, RAW)):
            ev = eig_cl(kind, ss, g)
            dom = ", ".join(f"{v.real:+.3f}{v.imag:+.3f}j" for v in ev[:3])
            print(f"{kind:10s} {pname:10s} {np.abs(ev).max():7.4f}  {dom}")
    print("stable plant-gain scale g (d -> g d) on ZOH, swept 0.02..3:")
    for kind in ("DSMC1", "DSMC2", "PID1", "PID2"):
        print(f"  {kind:6s} {stable_gain_interval(kind)}    (on (5): {stable_gain_interval(kind, ss_be)})")
    print("smallest resonance damping ratio zeta for stability on ZOH (k, d of (30); controller unchanged):")
    print("  " + ", ".join(f"{k} {fmt(critical_zeta(k))}" for k in ("DSMC1", "DSMC2", "PID1", "PID2")))
    g = D2.gains
    print(f"DSMC increments per um: c_i = kbar lambda_I/(lambda_A dbar) = "
          f"{dm.kbar * g.lambda_i / (g.lambda_a * dm.dbar):.4f} V/um (DSMC2), "
          f"{dm.kbar * D1.gains.lambda_i / (D1.gains.lambda_a * dm.dbar):.4f} (DSMC1)")

    print("\n== 3. Small-signal gain of the Bouc-Wen element (u -> gain * (u - h)) ==")
    for name, bw in (("normalised", BoucWen()), ("raw", BoucWen(normalise_gain=False))):
        gains = []
        for h0, direction in ((0.0, +1), (2.5, -1), (-2.5, +1)):
            du = 0.01 * direction
            gains.append(bw.gain_factor() * (1.0 - (bw.jump(h0, 0.0, du) - h0) / du))
        print(f"  {name:10s}: from h = 0: {gains[0]:.3f}; after a reversal at h = +-2.5 V: {gains[1]:.3f}")

    print("\n== 4. Closed-loop runs (25 nm sensor, 16-bit DAC); '!' = diverged (|e| > 10x range or u hit +-10 V) ==")
    sp, sn, ar = setpoint_step(T), sinusoid(T), arbitrary_motion(T)
    force = ForceStep()
    n_runs = 0
    t_runs = 0.0

    def timed(ctrl, plant, ref):
        nonlocal n_runs, t_runs
        t0 = time.perf_counter()
        tr = run(ctrl, plant, ref)
        t_runs += time.perf_counter() - t0
        n_runs += 1
        return tr

    header = (f"{'plant':10s} {'ctrl':5s} | {'ts5% s':>7s} {'OS %':>6s} {'ssRMSE':>7s} | {'sin MAXE%':>9s} "
              f"{'RMSE%':>6s} | {'arb MAXE%':>9s} {'RMSE%':>6s} | {'dist Emax':>9s} {'t_rec':>6s} {'t_rec,c':>7s}")
    print(header)
    print("-" * len(header))
    keys = (("ts", "sp"), ("ss", "sp"), ("sin_maxe", "sin"), ("sin_rmse", "sin"), ("arb_maxe", "arb"),
            ("arb_rmse", "arb"), ("d_emax", "d"), ("d_rec", "d"), ("d_rec_c", "d"))
    for pname in ("(5)", "ZOH", "ZOH+BW", "ZOH+BWraw", "ZOHx0.65"):
        res, dist = {}, {}
        for ck in ("DSMC", "PID"):
            r = {}
            tr = timed(make_controller(ck + "1"), plants(D1)[pname], sp)
            r["sp_bad"] = diverged(tr, 20.0)
            r["ts"] = M.settling_time(tr.t, tr.x, t_step=1.0, x_start=0.0, x_final=20.0)
            r["os"] = M.overshoot_pct(tr.x, x_start=0.0, x_final=20.0)
            r["ss"] = M.steady_state_rmse(tr.t, tr.e)
            for key, ref in (("sin", sn), ("arb", ar)):
                tr = timed(make_controller(ck + "2"), plants(D2)[pname], ref)
                w = ref.events["window"]
                r[key + "_bad"] = diverged(tr, 8.0)
                r[key + "_maxe"] = M.maxe_pct(tr.t, tr.e, tr.x_ref, w)
                r[key + "_rmse"] = M.rmse_pct(tr.t, tr.e, tr.x_ref, w)
            tr = timed(make_controller(ck + "2"), plants(D2, force.perturbation(D2.plant))[pname], sn)
            r["d_bad"] = diverged(tr, 8.0)
            r["d_emax"], r["d_rec"], r["band"] = M.disturbance_response(tr.t, tr.e, t_d=force.t_on)
            dist[ck] = tr
            res[ck] = r
        # common band: the worse of the two controllers' pre-disturbance accuracies
        # (meaningless when a run diverged: then no recovery time is given)
        any_bad = res["DSMC"]["d_bad"] or res["PID"]["d_bad"]
        band_c = math.nan if any_bad else max(res["DSMC"]["band"], res["PID"]["band"])
        for ck in ("DSMC", "PID"):
            r = res[ck]
            tr = dist[ck]
            r["d_rec_c"] = math.nan if any_bad else M.disturbance_response(tr.t, tr.e, t_d=force.t_on,
                                                                            band=band_c)[1]
            if r["d_bad"]:
                r["d_rec"] = math.nan

            def flag(kind, text, r=r):
                return text + ("!" if r[kind + "_bad"] else " ")
            print(f"{pname:10s} {ck:5s} | {flag('sp', fmt(r['ts'])):>7s} {fmt(r['os'], 3):>6s} "
                  f"{fmt(r['ss']):>7s} | {flag('sin', fmt(r['sin_maxe'])):>9s} {fmt(r['sin_rmse']):>6s} | "
                  f"{flag('arb', fmt(r['arb_maxe'])):>9s} {fmt(r['arb_rmse']):>6s} | "
                  f"{flag('d', fmt(r['d_emax'])):>9s} {fmt(r['d_rec']):>6s} {fmt(r['d_rec_c']):>7s}")
        d, p = res["DSMC"], res["PID"]
        better = []
        for key, kind in keys:
            db, pb = d[kind + "_bad"], p[kind + "_bad"]
            if db and pb:
                verdict = "both diverge"
            elif db or pb:
                verdict = "PID (DSMC diverges)" if db else "DSMC (PID diverges)"
            else:
                verdict = "DSMC" if d[key] < p[key] else ("tie" if d[key] == p[key] else "PID")
            better.append(f"{key}: {verdict}")
        print(f"{'':10s} better: " + "; ".join(better))
        if not any_bad:
            print(f"{'':10s} pre-disturbance bands (1.1 max|e| over 0.9-1.7 s): DSMC {d['band']:.3g} um, "
                  f"PID {p['band']:.3g} um; common band {band_c:.3g} um")
    print("(paper, hardware, PID/DSMC: ts 0.095/0.048 s, ssRMSE 0.042/0.031 um, sin MAXE% 7.26/1.48, "
          "RMSE% 4.00/0.62, arb MAXE% 18.86/2.86, RMSE% 9.99/1.29, Emax 27.67/4.75 um, recovery 0.30/0.18 s)")
    print(f"force: {force.force_mN:g} mN step at {force.t_on:g} s -> static deflection "
          f"{force.static_deflection_um:.2f} um, p = {force.p_amplitude(D2.plant):.3g} um/s^2")

    print("\n== 5. PID gain conventions, set-point (PID #1) ==")
    for conv in ("ki_T", "per_sample", "continuous"):
        cells = []
        for pname in ("(5)", "ZOH", "ZOH+BWraw"):
            tr = run(PidReference(D1, convention=conv), plants(D1)[pname], sp)
            ts = M.settling_time(tr.t, tr.x, t_step=1.0, x_start=0.0, x_final=20.0)
            cells.append(f"{pname} ts={fmt(ts)}{'!' if diverged(tr, 20.0) else ''}")
        print(f"  {conv:11s} " + "   ".join(cells))

    print("\n== 6. T sweep on linear ZOH (gains unchanged; kbar etc. follow T) ==")
    for Ts in (0.004, 0.002, 0.001, 0.0005, 0.00025, 0.0001):
        dT = D1.with_(T=Ts)
        dmT = discretise(dT)
        _, Gam = zoh_matrices(dT.plant, Ts)
        ref = setpoint_step(Ts, t_step=0.1, duration=0.4)
        tr = run_closed_loop(DsmcReference(dT), ZohPlant(dT), ref)
        rho1 = np.abs(eig_cl("DSMC1", ss_zoh, 1.0, design=dT)).max()
        rho2 = np.abs(eig_cl("DSMC2", ss_zoh, 1.0, design=D2.with_(T=Ts))).max()
        print(f"  T = {Ts * 1e3:5.2f} ms (omega_n T = {math.sqrt(dT.plant.k) * Ts:5.2f}): first-sample ratio "
              f"ZOH/(5) = {Gam[0] * dT.plant.d / (dmT.dbar / dmT.kbar):.3f}, DSMC1 overshoot "
              f"{fmt(M.overshoot_pct(tr.x, x_start=0.0, x_final=20.0), 4):>6s} %{'!' if diverged(tr, 20.0) else ' '}, "
              f"rho DSMC1 {rho1:.5f}, DSMC2 {rho2:.5f}")

    print("\n== 7. Sampling zero: plant (5) with an extra input zero, u_eff_k = (u_k + c u_k-1)/(1 + c) ==")
    print("   (ZOH zero of (30): -0.764 at T = 4 ms, -0.949 at 1 ms, -0.996 at 0.1 ms; (5) has none;"
          " limits opened to +-1e9 V)")
    for Ts in (0.004, 0.0001):
        cells = []
        for cz in (0.3, 0.5, 0.7, 0.9):
            for kind in ("DSMC1", "DSMC2"):
                dz = design_of(kind).with_(T=Ts, limits=Limits(-1e9, 1e9))
                ref = np.r_[np.zeros(10), np.ones(3000)]
                tr = run_closed_loop(DsmcReference(dz), ZeroPlant(dz, cz), ref)
                cells.append(f"c={cz} {kind} {'diverges' if np.abs(tr.e[-200:]).max() > 1.0 else 'ok'}")
        print(f"  T = {Ts * 1e3:g} ms: " + ", ".join(cells))
    for Ts in (0.004, 0.001, 0.0001):
        print(f"  ZOH zero of (30) at T = {Ts * 1e3:g} ms: {zoh_zero(D1.plant, Ts):+.4f}")

    print(f"\n{n_runs} closed-loop runs of 1001 steps in {t_runs:.2f} s "
          f"({t_runs / n_runs * 1e3:.1f} ms per run); whole script {time.perf_counter() - t_start:.1f} s")


if __name__ == "__main__":
    main()
