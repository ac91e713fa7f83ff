"""The ZOH-aware sliding-mode law and its gain rule, in float64: the reference a generated
step will be proved against, and what ``bench/law_table.py`` measures on the exact sampled
plant.

The paper's law inverts its backward-Euler model in one step, which puts the ZOH zero of the
real sampled plant (-0.76 at 4 ms, -0.998 at 50 us) among the closed-loop poles; no choice of
its gains moves it. This law keeps the paper's structure (a sliding variable with P and I of
the error, a boundary layer, a reaching term, a perturbation estimate from the last samples,
the position alone measured) and is designed on the exact ZOH model X_k = Phi X_k-1 +
Gamma (u_k + f_k), X = [x, v] (um, um/s), f a matched perturbation in volts:

* regime A (omega_n T < 1.5): the sliding variable holds the velocity, reconstructed exactly
  from the last three positions and two inputs (``R``), so s_k = g u_k + known terms with
  g = lambda_v Gamma2 + lambda_A Gamma1 and the ZOH zero stays a zero of the loop; the
  perturbation estimate is low-passed (gamma_f); the sliding poles z_a, z_b are placed exactly.
* regime B (omega_n T >= 1.5, the resonance near or past Nyquist): the DC-gain model
  x_k = G0 (u_k + f_k), an integral controller with a bounded rate.

Both feed smooth reference motion forward (its second difference within kappa) and absorb
what exceeds it into the integral, so a set-point jump starts the loop on the surface; the
+-u clamp is bumpless (what it removed goes into the integral). The call convention is the
project's: ``step(x_meas, x_ref)`` gets x_k-1 and x_d,k and returns u_k, held over the next
period.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from ...design.discretise import zoh_matrices
from ...design.model import DEFAULT_BANDWIDTH_HZ, Design
from ...errors import DsmcError

REGIME_BOUNDARY = 1.5  # omega_n T: regime A below, B at and above
# multiples of the slow sliding pole f1 (a robustness scan's choice over the k +-20 %,
# d +-20 %, b +-50 % corners from 20 us to 4 ms): second sliding pole, reaching pole,
# perturbation low-pass; regime B's bandwidth as a fraction of 2 zeta f_n
SECOND_POLE, REACHING_POLE, LOWPASS_POLE, REGIME_B_FRACTION = 3.0, 6.0, 4.0, 0.3
MIN_POLE_ANGLE = 1e-6  # 2 pi f1 T below this: the poles are 1 to float precision, nothing to place
REACHING_FRACTION = 0.25  # outside the boundary layer the reaching term is this part of u_max
FEEDFORWARD_FRACTION = 0.1  # reference acceleration fed forward: up to this times (2 pi f1)^2 x_fs
# The integral iota = lambda_i eps (um) is held within +-IOTA_FULLSCALES x_fullscale: beyond
# it only saturates sat(s/phi) harder. A full-scale set-point jump (2 x_fs) absorbed into it
# stays inside, so the hold never acts on motion within the full scale; it keeps the state
# finite and bounded (the fixed-point range proof's bound) whatever the inputs.
IOTA_FULLSCALES = 4.0
# psi = x/G0 - f_hat (V), what the perturbation estimate leaves of the position's DC input, is
# held within +-PSI_LIMITS times the larger output limit: at rest it is u, in motion it stays
# near the output's range; beyond, the output is at its limit anyway. Like iota's, the hold
# keeps the state bounded (the fixed-point proof's bound and its coefficients' precision).
PSI_LIMITS = 4.0


@dataclass(frozen=True)
class ZohGains:
    """What the gain rule derives (every field of the law), from the model, T, the limits and
    the full scale, and the one knob ``bandwidth_hz``."""

    regime: str  # "A" or "B"
    f1: float  # Hz: the slow sliding pole (A), the loop's bandwidth (B)
    lambda_v: float  # s (weight of the velocity error in s; 0 in B)
    lambda_p: float
    lambda_i: float  # lambda_p + lambda_i = 1 (s in um)
    sigma: float  # the reaching pole inside the boundary layer
    gamma_f: float  # the perturbation estimate's low-pass (1: the raw estimate)
    g: float  # um/V: d s_k / d u_k
    eta: float  # um: the reaching step outside the boundary layer
    phi: float  # um: the boundary layer
    kappa: float  # um: the largest second difference of the reference fed forward

    @property
    def lambda_a(self) -> float:
        return self.lambda_p + self.lambda_i


@dataclass(frozen=True)
class ZohModel:
    """The exact ZOH model at T and what the law reads of it: Phi, Gamma (um and um/s per
    volt held over T), the ARX numerator b1, b2 and the DC gain G0."""

    Phi: np.ndarray
    Gamma: np.ndarray
    b1: float
    b2: float
    G0: float
    omega_n: float
    zeta: float

    @classmethod
    def of(cls, design: Design) -> "ZohModel":
        p = design.plant
        if p.k <= 0.0:
            raise DsmcError(f"law zoh: the plant needs a spring (k > 0) for its DC gain; got k = {p.k!r}; expected "
                            "k > 0")
        Phi, Gamma = zoh_matrices(p, design.T)
        Gamma = Gamma * p.d
        a1 = -float(np.trace(Phi))
        b1 = float(Gamma[0])
        b2 = float(Phi[0] @ Gamma) + a1 * b1
        omega_n = math.sqrt(p.k)
        return cls(Phi, Gamma, b1, b2, p.d / p.k, omega_n, p.b / (2.0 * omega_n))


def gain_rule(design: Design, bandwidth_hz: float | None = None) -> ZohGains:
    """The gains of ``design``'s plant at its T, with the knob ``bandwidth_hz`` (default: the
    design's, ``--bandwidth``): nothing tuned by hand; a change of T changes only the discrete
    numbers that map the same continuous-time targets."""
    bandwidth_hz = design.bandwidth if bandwidth_hz is None else bandwidth_hz
    if not (math.isfinite(bandwidth_hz) and bandwidth_hz > 0.0):
        raise DsmcError(f"--bandwidth: must be positive; got {bandwidth_hz!r} Hz; expected e.g. "
                        f"{DEFAULT_BANDWIDTH_HZ:g}")
    m, T = ZohModel.of(design), design.T
    u_max = min(abs(design.limits.u_min), abs(design.limits.u_max)) or max(abs(design.limits.u_min),
                                                                            abs(design.limits.u_max))
    x_fs = design.scaling.x_fullscale
    if m.omega_n * T < REGIME_BOUNDARY:
        f1 = min(bandwidth_hz, 1.0 / (10.0 * T))
        if 2 * math.pi * f1 * T < MIN_POLE_ANGLE:  # the poles at 1 to float precision: nothing to place
            raise DsmcError(f"--bandwidth: too low for T = {T:g} s; got {bandwidth_hz:g} Hz (2 pi f1 T = "
                            f"{2 * math.pi * f1 * T:.3g}); expected at least {MIN_POLE_ANGLE / (2 * math.pi * T):.3g} "
                            f"Hz, e.g. the default {DEFAULT_BANDWIDTH_HZ:g}")
        za, zb = math.exp(-2 * math.pi * f1 * T), math.exp(-2 * math.pi * SECOND_POLE * f1 * T)
        c1, c0 = za + zb, za * zb
        try:
            w, lambda_p = np.linalg.solve(np.array([[c1 - 2.0, -m.b1], [1.0 - c0, -m.b2]]),
                                          np.array([-(c1 * m.b1 + m.b2), c0 * m.b1]))
        except np.linalg.LinAlgError:  # b1 z + b2 and the placed poles share a root: no gains place them
            raise DsmcError(f"law zoh: the sliding poles cannot be placed on this plant at T = {T:g} s; got b1 = "
                            f"{m.b1:.3g}, b2 = {m.b2:.3g} (the ZOH numerator) and f1 = {f1:g} Hz; expected a "
                            "numerator apart from the placed poles. hint: another --bandwidth or T") from None
        if not (math.isfinite(float(w)) and math.isfinite(float(lambda_p))):
            raise DsmcError(f"law zoh: the sliding poles cannot be placed on this plant at T = {T:g} s; got "
                            f"non-finite gains for f1 = {f1:g} Hz; expected finite ones. hint: another --bandwidth or T")
        lambda_v, lambda_i = float(w) / float(m.Gamma[1]), 1.0 - float(lambda_p)
        sigma = math.exp(-2 * math.pi * REACHING_POLE * f1 * T)
        gamma_f = 1.0 - math.exp(-2 * math.pi * LOWPASS_POLE * f1 * T)
        g = lambda_v * float(m.Gamma[1]) + (float(lambda_p) + lambda_i) * m.b1
        regime = "A"
    else:
        f_n = m.omega_n / (2 * math.pi)
        f1 = min(1.0 / (10.0 * T), REGIME_B_FRACTION * 2.0 * m.zeta * f_n)
        if not f1 > 0.0 or math.exp(-2 * math.pi * f1 * T) >= 1.0:
            raise DsmcError(f"law zoh: regime B (omega_n T = {m.omega_n * T:.3g} >= {REGIME_BOUNDARY:g}) sets its "
                            f"bandwidth from the plant's damping, and this plant has none to speak of; got b = "
                            f"{design.plant.b:g} 1/s (zeta = {m.zeta:.3g}); expected b > 0. hint: sample faster "
                            f"(T < {REGIME_BOUNDARY / m.omega_n:.3g} s puts the law in regime A)")
        lambda_v, lambda_p, lambda_i = 0.0, 1.0, 0.0
        sigma, gamma_f, g = math.exp(-2 * math.pi * f1 * T), 1.0, m.G0
        regime = "B"
    o = design.zoh  # gains given by hand replace the derived ones; what depends on them follows
    if regime == "B":
        for name in ("lambda_v", "lambda_p", "lambda_i", "gamma_f"):
            if getattr(o, name) is not None:
                raise DsmcError(f"zoh.{name}: regime B (omega_n T = {m.omega_n * T:.3g} >= {REGIME_BOUNDARY:g}) has no "
                                f"such gain; got {name} = {getattr(o, name):g}; expected only sigma, eta, phi, kappa")
    else:
        lambda_v = lambda_v if o.lambda_v is None else o.lambda_v
        lambda_p = float(lambda_p) if o.lambda_p is None else o.lambda_p
        lambda_i = (1.0 - float(lambda_p) if o.lambda_p is not None else lambda_i) if o.lambda_i is None else o.lambda_i
        gamma_f = gamma_f if o.gamma_f is None else o.gamma_f
        g = lambda_v * float(m.Gamma[1]) + (float(lambda_p) + lambda_i) * m.b1
        if not (math.isfinite(g) and g != 0.0):
            raise DsmcError(f"zoh: the gains leave u no hold on s (g = lambda_v Gamma2 + lambda_A Gamma1 = {g:g}); "
                            "got those gains; expected g != 0 (lambda_v or lambda_p + lambda_i positive)")
    sigma = sigma if o.sigma is None else o.sigma
    eta = REACHING_FRACTION * u_max * abs(g) if o.eta is None else o.eta  # g < 0 for an input gain d < 0
    phi = eta / (1.0 - sigma) if o.phi is None else o.phi
    kappa = FEEDFORWARD_FRACTION * x_fs * (2 * math.pi * f1 * T) ** 2 if o.kappa is None else o.kappa
    return ZohGains(regime, f1, lambda_v, float(lambda_p), lambda_i, sigma, gamma_f, g, eta, phi, kappa)


def _clip(v: float, lo: float, hi: float) -> float:
    """v within [lo, hi] (sat is _clip(v, -1, 1)); NaN stays NaN."""
    return min(max(v, lo), hi)


def _clip_arrays(v, lo, hi):
    return np.minimum(np.maximum(v, lo), hi)


def reconstruction(m: ZohModel) -> np.ndarray:
    """R (2 x 5): [v_k-1, f] from [x_k-1, x_k-2, x_k-3, u_k-1, u_k-2] on the ZOH model, f
    constant over the last two periods: the two position rows give v_k-3 and f, then v is
    carried to k-1."""
    (p11, p12), (p21, p22) = m.Phi
    g1, g2 = m.Gamma
    # unknowns (v3, f); columns of the knowns z = (x1, x2, x3, u1, u2)
    # x2 = p11 x3 + p12 v3 + g1 (u2 + f)
    # x1 = p11 x2 + p12 v2 + g1 (u1 + f), v2 = p21 x3 + p22 v3 + g2 (u2 + f)
    M = np.array([[p12, g1], [p12 * p22, p12 * g2 + g1]])
    N = np.array([[0.0, 1.0, -p11, 0.0, -g1],
                  [1.0, -p11, -p12 * p21, -g1, -p12 * g2]])
    sol = np.linalg.solve(M, N)  # rows: v3, f
    v3, f = sol[0], sol[1]
    v2 = np.array([0.0, 0.0, p21, 0.0, g2]) + p22 * v3 + g2 * f
    v1 = np.array([0.0, p21, 0.0, g2, 0.0]) + p22 * v2 + g2 * f
    return np.vstack([v1, f])


def psi_max(design: Design) -> float:
    """The bound (V) psi = x/G0 - f_hat is held within."""
    return PSI_LIMITS * max(abs(design.limits.u_min), abs(design.limits.u_max))


def iota_max(design: Design) -> float:
    """The bound (um) the integral iota = lambda_i eps is held within."""
    return IOTA_FULLSCALES * design.scaling.x_fullscale


@dataclass(frozen=True)
class ZohCoefficients:
    """The law regrouped as the generated step computes it (the note's psi form), in float64:
    with D1 = x_k-1 - x_k-2, D2 = x_k-2 - x_k-3, du = u_k-1 - u_k-2,

        v      = r_v . (D1, D2, du)                        (the reconstructed velocity, um/s)
        dmu    = r_m . (D1, D2, du)                        (= u_k-1 + f_k-1 - x_k-1/G0, V)
        psi   += D1/G0 + gamma_f (u_k-1 - psi - D1/G0 - dmu)   (psi = x/G0 - f_hat, V)
        s      = lambda_v v - (lambda_v/T) dc_k-1 + lambda_p e + iota + lambda_i e
        u      = psi + c_v v - c_i e + c_dv (dc - dc_k-1) + c_f dc - c_s sat(s/phi)

    Every position enters as a difference, so at rest nothing survives: u_k-1 = psi is kept
    exactly, whatever the coefficients round to. Regime B: s = e - (jump - dc),
    u = u_k-1 + c_f dc - c_s sat(s/phi)."""

    regime: str
    r_v: tuple[float, float, float]
    r_m: tuple[float, float, float]
    inv_g0: float
    gamma_f: float
    lambda_v: float
    lambda_v_t: float  # lambda_v / T: the weight of dc_k-1 (v_d,k-1 = dc_k-1 / T) in s
    lambda_p: float
    lambda_i: float
    lambda_a: float
    c_v: float
    c_i: float
    c_dv: float  # lambda_v / (g T)
    c_f: float  # lambda_A / g
    c_s: float  # eta / g
    g: float
    phi: float
    kappa: float
    iota_max: float
    psi_max: float


def coefficients(design: Design, gains: ZohGains | None = None) -> ZohCoefficients:
    g = gains or gain_rule(design)
    m, T = ZohModel.of(design), design.T
    R = reconstruction(m) if g.regime == "A" else np.zeros((2, 5))  # regime B reconstructs nothing
    # dmu = f + u1 - x1/G0: its position coefficients sum to 0 (as v's do), so both are sums of
    # differences: a x1 + b x2 + c x3 = a D1 - c D2 when a + b + c = 0, and r u1 - r u2 = r du
    rows = (R[0], R[1] + np.array([-1.0 / m.G0, 0.0, 0.0, 1.0, 0.0]))
    r_v, r_m = ((float(r[0]), float(-r[2]), float(r[3])) for r in rows)
    (_, p12), (_, p22) = m.Phi
    if g.regime == "A":
        c_v = (g.lambda_v * (1.0 - p22) - g.lambda_a * p12) / g.g
    else:
        c_v = 0.0
    return ZohCoefficients(g.regime, r_v, r_m, 1.0 / m.G0, g.gamma_f, g.lambda_v, g.lambda_v / T, g.lambda_p,
                           g.lambda_i, g.lambda_a, c_v, g.lambda_i / g.g, g.lambda_v / (g.g * T), g.lambda_a / g.g,
                           g.eta / g.g, g.g, g.phi, g.kappa, iota_max(design), psi_max(design))


class ZohLawReference:
    """The ZOH-aware law in float64 as the note writes it (eqs. 1-9: the reconstruction R,
    the state prediction, the reaching law solved for u), in the project's call convention
    (``init`` / ``step``): the independent statement of the law that the generated step,
    computed in the regrouped form of :class:`ZohCoefficients`, is checked against. The
    integral is kept as iota = lambda_i eps (um), held within +-:func:`iota_max`."""

    def __init__(self, design: Design, gains: ZohGains | None = None):
        self.design = design
        self.gains = gains or gain_rule(design)
        self.model = ZohModel.of(design)
        # regime B reconstructs nothing (and R is singular where the resonance aliases to
        # Nyquist, omega_d T = pi, which only regime B's T reach)
        self.R = reconstruction(self.model) if self.gains.regime == "A" else np.zeros((2, 5))
        self.iota_max, self.psi_max = iota_max(design), psi_max(design)
        self._num, self._clip = float, _clip
        self.init(0.0, 0.0)

    def over_steps(self) -> "ZohLawReference":
        """The same law on arrays, each element one independent step: set the state fields to
        arrays of n states and :meth:`step` takes n inputs and gives n outputs (the law from
        every state of a trace at once, for ``bound.law_check``)."""
        other = copy.copy(self)
        other._num, other._clip = (lambda v: np.asarray(v, float)), _clip_arrays
        return other

    def init(self, x0: float, u0: float) -> None:
        lim = self.design.limits
        u0 = min(max(float(u0), lim.u_min), lim.u_max)
        self.x2 = self.x3 = float(x0)  # x_k-2, x_k-3 (x_k-1 comes with each call)
        self.u1 = self.u2 = u0
        self.f_hat = float(x0) / self.model.G0 - u0  # at rest at x0 under u0
        self.iota = 0.0
        self.xd_prev = float(x0)
        self.dc_prev = 0.0
        self.s = 0.0

    def step(self, x_meas: float, x_ref: float) -> float:
        g, m, T = self.gains, self.model, self.design.T
        lim = self.design.limits
        num, clip = self._num, self._clip
        x_meas, x_ref = num(x_meas), num(x_ref)
        e = x_meas - self.xd_prev
        jump = x_ref - self.xd_prev
        dc = clip(jump, self.dc_prev - g.kappa, self.dc_prev + g.kappa)
        vd_prev, vd = self.dc_prev / T, dc / T
        iota = self.iota
        if g.regime == "B":
            s = e - (jump - dc)
            u_un = self.u1 + (dc - g.eta * clip(s / g.phi, -1.0, 1.0)) / m.G0
        else:
            z = np.array([x_meas, self.x2, self.x3, self.u1, self.u2])
            v1, f = (num(r) for r in self.R @ z)
            self.f_hat += g.gamma_f * (f - self.f_hat)
            # psi = x/G0 - f_hat held within +-psi_max
            self.f_hat = clip(self.f_hat, x_meas / m.G0 - self.psi_max, x_meas / m.G0 + self.psi_max)
            iota += g.lambda_i * e
            s = g.lambda_v * (v1 - vd_prev) + g.lambda_p * e + iota
            iota += g.lambda_a * (jump - dc)  # the unfed jump: the loop stays on the surface
            s_star = s - g.eta * clip(s / g.phi, -1.0, 1.0)
            (p11, p12), (p21, p22) = m.Phi
            xh = p11 * x_meas + p12 * v1 + m.Gamma[0] * self.f_hat
            vh = p21 * x_meas + p22 * v1 + m.Gamma[1] * self.f_hat
            s0 = g.lambda_v * (vh - vd) + g.lambda_a * (xh - x_ref) + iota
            u_un = (s_star - s0) / g.g
        u = clip(u_un, lim.u_min, lim.u_max)
        if g.regime == "A":
            iota += g.g * (u_un - u)  # bumpless: what the clamp removed
            self.iota = clip(iota, -self.iota_max, self.iota_max)
        self.s = s
        self.x3, self.x2 = self.x2, x_meas
        self.u2, self.u1 = self.u1, u
        self.xd_prev, self.dc_prev = x_ref, dc
        return u
