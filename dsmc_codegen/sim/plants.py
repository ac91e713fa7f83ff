"""Plant simulators and the closed-loop runner behind ``dsmc-codegen simulate``.

Units: position um, voltage V, time s, perturbation p in um/s^2 (the units of eq. 2,
p = P/M, and of p_k in eq. 5).

Timing (one convention for every plant and controller here)
------------------------------------------------------------
Samples are taken at t_j = j T, j = 0, 1, ...  At t_j the loop

1. reads the measurement of x(t_j),
2. calls ``controller.step(x_meas=x(t_j), x_ref=xd(t_{j+1}))``, which returns u,
3. holds that u (zero-order hold) over the period [t_j, t_{j+1}) and advances the plant
   to x(t_{j+1}) with ``plant.advance(u)``; computation time is taken as zero.

In the paper's indices (k = j + 1) this is: the controller gets x_k-1 and xd_k and returns
u_k; u_k is the input over the period *ending* at t_k, and so it is the input that
produces x_k. That is exactly what the backward-Euler model (5) says,

    mbar x_k-2 + bbar x_k-1 + kbar x_k = dbar u_k + p_k,

in which u_k acts on x_k: backward Euler evaluates the ODE at the right end t_k of the
period, where the held input is u_k. It is also the only reading under which the
perturbation estimate (7) is causal (it uses u_k-1 and x_k-1, both known at t_k-1) and
under which the control law (20) makes s_k - s_k-1 = -(lambda_A/kbar)(lambda_S sat(s_k-1)
- p~_k) on plant (5) -- the result the proof of Theorem 1 relies on (checked in
tests/test_plant_sim.py). On a physical plant the same reading is the usual ZOH one:
u computed right after sampling x(t_j) acts over the next period and is first seen in
x(t_{j+1}); there is no direct feed-through, and the one-sample lag of the ZOH is part of
the exact discretisation in :class:`ZohPlant`.

An external perturbation p is treated like u: an input held over each period. The
period [t_j, t_{j+1}) uses p(t_j) (or ``p[j]`` if given as an array). For plant (5)
that value is p_k of the step producing x_k, k = j + 1. A force step at a sample
instant t_d therefore first shows in x(t_d + T) on both plants.

Trace layout: index j of every array of :class:`Trace` belongs to t_j: ``x[j]`` is the
true x(t_j), ``x_meas[j]`` its measurement, ``x_ref[j]`` = xd(t_j) (aligned with x, so
``e = x - x_ref`` is the error at t_j), ``u[j]`` the input over [t_j, t_{j+1}) (computed
at t_j from x_meas[j] and xd(t_{j+1})), ``s[j]`` the controller's s after that call, which
for the DSMC is s_k-1 = s at t_j, and ``p[j]`` the perturbation over the same period.

Hysteresis and creep
--------------------
:class:`ZohPlant` can put a rate-independent Bouc-Wen hysteresis (n = 1) in series
with the linear dynamics (the common piezo form, e.g. Low & Guo 1995, Goldfarb &
Celanovic 1997, Rakotondrabe 2011):

    x'' + b x' + k x = d_h (u - h) + p(t)
    h' = alpha u' - beta |u'| h - gamma u' |h|          (h in V)

Because the model is rate independent, h depends only on the path of u, and under a
zero-order hold u moves only at the sample instants (by a jump). So h is constant over
each period and jumps together with u; the jump is integrated *exactly* as the ODE in u,
dh/du = alpha - beta sgn(du) h - gamma |h|, which is linear in h on each side of h = 0
and has a closed-form exponential solution (:meth:`BoucWen.jump`). The input u - h is
then constant over the period and the linear part is again discretised exactly. No
time-stepping error at all; the closed form is checked against a 20 000-step RK4
integration of the same ODE in tests (agreement < 1e-9 V).

Optional creep (off by default) is a first-order (linear) creep element added to the
output: x_out = x + x_c with tau_c x_c' = c (d_h/k)(u - h) - x_c; exact per period.

External force
--------------
The paper hangs a 25 mN weight on the bimorph at about 1.7 s (section 4.3.4) but gives
no mass M, so P/M cannot be computed from it directly. The mapping used here goes
through the static compliance: a force F deflects the actuator statically by
F/K, and since k = K/M, p = F/M = k (F/K). The compliance 1/K is derived from the
beam geometry the paper gives (L x H x W = 26 x 5 x 0.86 mm, bending about the
0.86 mm thickness): K = 3 E I / L^3 with I = H W^3 / 12 = 2.65e-13 m^4 and E = 66 GPa
(PZT-5A class ceramics, the brass shim and the bonds are ignored), so K = 2.99 N/mm
= 2.99 mN/um, 1/K = 0.335 um/mN: 25 mN -> 8.37 um static deflection,
p = 5.943e6 * 8.37 = 4.97e7 um/s^2 (0.436 V of equivalent input). Use
:meth:`ForceStep.from_deflection` to set the static deflection directly. The paper's
PID error peak of 27.7 um suggests the real disturbance was larger (an impact of the
hanging weight, a shorter free length); this is stated, not tuned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional, Protocol, Sequence, Union

import numpy as np

from ..design.discretise import discretise, expm, state_matrices, zoh_matrices  # noqa: F401 (re-exported)
from ..errors import DsmcError
from ..design.model import Design, Plant

Perturbation = Union[None, Callable[[float], float], Sequence[float], np.ndarray]


# ----------------------------------------------------------------------------------------
# Exact discretisation of the linear part
# ----------------------------------------------------------------------------------------

# state_matrices, expm and zoh_matrices live in design/discretise.py (the report's stability
# analysis needs the ZOH model on a lower floor); imported above, and kept importable from here.


# ----------------------------------------------------------------------------------------
# Hysteresis, creep, force, sensor, DAC
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class BoucWen:
    """Rate-independent Bouc-Wen hysteresis, n = 1, h in V:

        h' = alpha u' - beta |u'| h - gamma u' |h|,   i.e. dh/du = alpha - beta sgn(du) h - gamma |h|

    Default (alpha, beta, gamma) = (0.35, 0.06 1/V, 0.01 1/V): for a quasi-static +-10 V
    sinusoid the x-vs-u loop is 13.1 % of the stroke wide at its widest (measured in
    tests/test_plant_sim.py, band 10-15 %); the largest |h| on that loop is 2.97 V.
    Requires alpha > 0 and beta >= |gamma| (bounded h; dh/du > 0 at h = 0).

    ``normalise_gain``: the identified model (30) comes from a 0.5 V sine sweep, where
    the Bouc-Wen element acts as a gain of about (1 - alpha) (minor loops around h ~ 0
    have slope dh/du ~ alpha). With normalisation on (default) the linear part uses
    d_h = d / (1 - alpha), so the small-signal gain of the hysteretic plant equals that of
    eq. (30) and the hysteresis adds the loop (phase lag, dissipation, gain changes with
    amplitude and history) rather than a 35 % gain error. Off: d_h = d.
    """

    alpha: float = 0.35
    beta: float = 0.06
    gamma: float = 0.01
    normalise_gain: bool = True

    def __post_init__(self) -> None:
        for name in ("alpha", "beta", "gamma"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise DsmcError(f"hysteresis.{name}: not finite; got {v!r}; expected a finite number")
        for name in ("beta", "gamma"):  # beyond it beta +- gamma overflows; h would be < alpha 1e-6 V anyway
            if abs(getattr(self, name)) > 1e6:
                raise DsmcError(f"hysteresis.{name}: out of range; got {getattr(self, name):g} 1/V; expected "
                                "|v| <= 1e6 1/V")
        if not 0.0 < self.alpha < 1.0:
            raise DsmcError(f"hysteresis.alpha: out of range; got {self.alpha:g}; expected 0 < alpha < 1")
        if self.beta < abs(self.gamma) or self.beta <= 0.0:
            raise DsmcError(f"hysteresis.beta: must be > 0 and >= |gamma|; got beta={self.beta:g}, "
                            f"gamma={self.gamma:g}; expected beta >= |gamma| (bounded h)")

    def gain_factor(self) -> float:
        return 1.0 / (1.0 - self.alpha) if self.normalise_gain else 1.0

    def jump(self, h: float, u0: float, u1: float) -> float:
        """h after u moves monotonically from u0 to u1 (exact, closed form).

        With sigma = sgn(u1 - u0), g = sigma h and w = |u - u0| the ODE becomes
        dg/dw = alpha - c g with c = beta + gamma (g >= 0) or beta - gamma (g < 0); its
        solution is g = alpha/c + (g0 - alpha/c) e^{-c w} (g0 + alpha w if c = 0). g can
        only cross 0 upwards (dg/dw = alpha > 0 there); the crossing point is found in
        closed form and the solution continued with the other c.
        """
        du = u1 - u0
        if du == 0.0:
            return h
        sigma = 1.0 if du > 0.0 else -1.0
        w = abs(du)
        g = sigma * h
        a = self.alpha
        if g < 0.0:
            c = self.beta - self.gamma
            # distance in w for g to reach 0 from g < 0
            w0 = -g / a if c == 0.0 else math.log((a - c * g) / a) / c
            if w0 >= w:
                g = g + a * w if c == 0.0 else a / c + (g - a / c) * math.exp(-c * w)
                return sigma * g
            w -= w0
            g = 0.0
        c = self.beta + self.gamma  # 0 where gamma = -beta (allowed): then h grows linearly
        g = g + a * w if c == 0.0 else a / c + (g - a / c) * math.exp(-c * w)
        return sigma * g


@dataclass(frozen=True)
class Creep:
    """First-order creep added to the output: tau x_c' = fraction (d_h/k) (u - h) - x_c.

    ``fraction`` is the creep as a fraction of the static displacement after it has
    settled (e.g. 0.05); 0 (default) turns creep off. ``tau`` in s.
    """

    fraction: float = 0.0
    tau: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.fraction) and 0.0 <= self.fraction <= 1.0):  # a part of the displacement
            raise DsmcError(f"creep.fraction: out of range; got {self.fraction!r}; expected 0 <= fraction <= 1, "
                            "e.g. 0.05")
        if not (math.isfinite(self.tau) and 1e-12 <= self.tau <= 1e12):
            raise DsmcError(f"creep.tau: out of range; got {self.tau!r} s; expected 1e-12 <= tau <= 1e12 s, e.g. 1.0 s")


# K = 3 E I / L^3 of the paper's bimorph, see the module docstring.
BIMORPH_E = 66e9  # Pa
BIMORPH_L, BIMORPH_H, BIMORPH_W = 26e-3, 5e-3, 0.86e-3  # m
BIMORPH_K_N_PER_M = 3.0 * BIMORPH_E * (BIMORPH_H * BIMORPH_W**3 / 12.0) / BIMORPH_L**3  # 2.99e3 N/m
COMPLIANCE_UM_PER_MN = 1e-3 / BIMORPH_K_N_PER_M * 1e6  # um per mN: 0.335


@dataclass(frozen=True)
class ForceStep:
    """An external force step F switched on at ``t_on`` (linear ramp over ``rise_time``),
    mapped to p(t) = k * (F / K) um/s^2 (see the module docstring). A positive force
    pushes x in the positive direction.

    Defaults: the paper's 25 mN at 1.7 s, compliance 1/K = 0.335 um/mN (8.37 um static
    deflection), applied as a step.
    """

    force_mN: float = 25.0
    t_on: float = 1.7
    compliance_um_per_mN: float = COMPLIANCE_UM_PER_MN
    rise_time: float = 0.0

    @property
    def static_deflection_um(self) -> float:
        return self.force_mN * self.compliance_um_per_mN

    def p_amplitude(self, plant: Plant) -> float:
        return plant.k * self.static_deflection_um

    def perturbation(self, plant: Plant) -> Callable[[float], float]:
        """p(t) in um/s^2 for the given plant, ready for DiscretePlant / ZohPlant."""
        amp = self.p_amplitude(plant)
        t_on, rise = self.t_on, self.rise_time

        def p(t: float) -> float:
            if t < t_on - 1e-12:  # j*T rounds either side of a sample instant t_on
                return 0.0
            if rise > 0.0 and t < t_on + rise:
                return amp * (t - t_on) / rise
            return amp

        return p


@dataclass(frozen=True)
class Sensor:
    """Position sensor: optional Gaussian noise (std ``noise_std`` um, from a seeded
    numpy Generator) then quantisation to ``resolution`` um (round half up; the paper's
    Keyence LK-H055: 25 nm). ``resolution=0`` turns quantisation off. Every run draws
    the same noise sequence (a fresh Generator from ``seed``), so runs are comparable."""

    resolution: float = 0.025
    noise_std: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.resolution) and self.resolution >= 0.0):
            raise DsmcError(f"sensor.resolution: must be >= 0; got {self.resolution!r} um; expected e.g. 0.025")
        if not (math.isfinite(self.noise_std) and self.noise_std >= 0.0):
            raise DsmcError(f"sensor.noise_std: must be >= 0; got {self.noise_std!r} um; expected e.g. 0.01")

    def noise(self, n: int) -> np.ndarray:
        if self.noise_std == 0.0:
            return np.zeros(n)
        return np.random.default_rng(self.seed).normal(0.0, self.noise_std, n)

    def quantise(self, x: float) -> float:
        r = self.resolution
        return r * math.floor(x / r + 0.5) if r > 0.0 else x


@dataclass(frozen=True)
class Dac:
    """Bipolar DAC: u -> round(u / lsb) codes clamped to [-2^(bits-1), 2^(bits-1) - 1],
    lsb = (2 full_scale) / 2^bits. Default: the NI-9263, 16 bits over +-10 V
    (lsb = 305 uV, 0 V exact, top code 9.99969 V)."""

    bits: int = 16
    full_scale: float = 10.0

    def __post_init__(self) -> None:
        if not (isinstance(self.bits, int) and 2 <= self.bits <= 32):
            raise DsmcError(f"dac.bits: out of range; got {self.bits!r}; expected an integer 2..32")
        if not (math.isfinite(self.full_scale) and self.full_scale > 0.0):
            raise DsmcError(f"dac.full_scale: must be positive; got {self.full_scale!r} V; expected e.g. 10")

    @property
    def lsb(self) -> float:
        return 2.0 * self.full_scale / 2 ** self.bits

    def convert(self, u: float) -> float:
        lsb = self.lsb
        code = math.floor(u / lsb + 0.5)
        hi = 2 ** (self.bits - 1)
        code = min(max(code, -hi), hi - 1)
        return code * lsb


# ----------------------------------------------------------------------------------------
# Plants
# ----------------------------------------------------------------------------------------

def _perturbation_fn(perturbation: Perturbation, T: float) -> Optional[Callable[[int], float]]:
    """p for period j (the period [t_j, t_{j+1})): callable of t evaluated at t_j, or p[j]
    of an array (0 past its end)."""
    if perturbation is None:
        return None
    if callable(perturbation):
        f = perturbation
        return lambda j: float(f(j * T))
    arr = np.asarray(perturbation, dtype=float)
    if arr.ndim != 1:
        raise DsmcError(f"perturbation: expected a 1-D array of p per sample (um/s^2); got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise DsmcError("perturbation: contains NaN or inf; expected finite values in um/s^2")
    vals = arr.tolist()
    n = len(vals)
    return lambda j: vals[j] if j < n else 0.0


class SampledPlant(Protocol):
    T: float

    def reset(self, x0: float = 0.0) -> None: ...

    def advance(self, u: float) -> float: ...

    def rest_input(self, x0: float) -> float: ...

    def p_at(self, j: int) -> float: ...


class DiscretePlant:
    """Exactly eq. (5): x_k = (dbar u_k + p_k - mbar x_k-2 - bbar x_k-1) / kbar.

    ``advance(u)`` takes u_k (held over [t_k-1, t_k)) and returns x_k; p_k is the
    perturbation of that period (see the module docstring). ``reset(x0)`` puts the plant
    at rest at x0: x_k-1 = x_k-2 = x0.
    """

    def __init__(self, design: Design, perturbation: Perturbation = None):
        self.design = design
        self.T = design.T
        self.dm = discretise(design)
        self._p = _perturbation_fn(perturbation, self.T)
        self.reset(0.0)

    def reset(self, x0: float = 0.0) -> None:
        self.x1 = float(x0)  # x_k-1
        self.x2 = float(x0)  # x_k-2
        self.j = 0

    def p_at(self, j: int) -> float:
        """The perturbation of period j (um/s^2), 0 without one."""
        return self._p(j) if self._p is not None else 0.0

    def rest_input(self, x0: float) -> float:
        """The u that holds the plant at rest at x0 (no perturbation): (kbar+bbar+mbar) x0/dbar."""
        dm = self.dm
        return (dm.kbar + dm.bbar + dm.mbar) * x0 / dm.dbar

    def advance(self, u: float) -> float:
        dm = self.dm
        p = self._p(self.j) if self._p is not None else 0.0
        x = (dm.dbar * u + p - dm.mbar * self.x2 - dm.bbar * self.x1) / dm.kbar
        self.x2, self.x1 = self.x1, x
        self.j += 1
        return x


class ZohPlant:
    """Continuous eq. (2) under zero-order hold, integrated exactly between samples,
    optionally with Bouc-Wen hysteresis in series, first-order creep on the output and a
    piecewise-constant external perturbation p (um/s^2).

        x'' + b x' + k x = d_h (u - h) + p,   x_out = x + x_c

    ``advance(u)`` holds u over one period T and returns x_out at its end.
    """

    def __init__(self, design: Design, perturbation: Perturbation = None,
                 hysteresis: Optional[BoucWen] = None, creep: Optional[Creep] = None):
        self.design = design
        self.T = design.T
        plant = design.plant
        self.hysteresis = hysteresis
        self.creep = creep if (creep is not None and creep.fraction > 0.0) else None
        self.d_h = plant.d * (hysteresis.gain_factor() if hysteresis is not None else 1.0)
        Phi, Gamma = zoh_matrices(plant, self.T)
        self.Phi, self.Gamma = Phi, Gamma
        # plain floats: a 2x2 update in Python floats is ~10x faster than numpy calls
        self._f = (float(Phi[0, 0]), float(Phi[0, 1]), float(Phi[1, 0]), float(Phi[1, 1]),
                   float(Gamma[0]), float(Gamma[1]))
        if self.creep is not None:
            self._ca = math.exp(-self.T / self.creep.tau)
            self._cg = self.creep.fraction * self.d_h / plant.k
        self._p = _perturbation_fn(perturbation, self.T)
        self.reset(0.0)

    def p_at(self, j: int) -> float:
        """The perturbation of period j (um/s^2), 0 without one."""
        return self._p(j) if self._p is not None else 0.0

    def rest_input(self, x0: float) -> float:
        """The u that holds the plant at rest at x0 with h = 0: k x0 / d_h."""
        return self.design.plant.k * x0 / self.d_h

    def reset(self, x0: float = 0.0) -> None:
        """At rest at x0 (x' = 0), h = 0, creep settled at 0, last input = rest_input(x0).

        With creep on, x0 is the output including creep, which is taken as not yet
        started (x_c = 0)."""
        self.x = float(x0)
        self.v = 0.0
        self.h = 0.0
        self.xc = 0.0
        self.u_last = self.rest_input(x0)
        self.j = 0

    def advance(self, u: float) -> float:
        f00, f01, f10, f11, g0, g1 = self._f
        h = self.h
        if self.hysteresis is not None:
            h = self.hysteresis.jump(h, self.u_last, u)
            self.h = h
        self.u_last = u
        v_in = u - h
        f = self.d_h * v_in
        if self._p is not None:
            f += self._p(self.j)
        x, v = self.x, self.v
        self.x = f00 * x + f01 * v + g0 * f
        self.v = f10 * x + f11 * v + g1 * f
        self.j += 1
        if self.creep is not None:
            self.xc = self._ca * self.xc + (1.0 - self._ca) * self._cg * v_in
            return self.x + self.xc
        return self.x


# ----------------------------------------------------------------------------------------
# Closed loop
# ----------------------------------------------------------------------------------------

class Controller(Protocol):
    def init(self, x0: float, u0: float) -> None: ...

    def step(self, x_meas: float, x_ref: float) -> float: ...


@dataclass
class Trace:
    """One closed-loop run; index j belongs to t_j = j T (see the module docstring).

    t, x_ref (= xd(t_j)), x (true), x_meas, u (over [t_j, t_{j+1}), as applied after the
    DAC), u_cmd (the controller's output before the DAC), s (controller's s after the
    call, if it exposes ``.state.s``), p (perturbation of the period, um/s^2).
    """

    t: np.ndarray
    x_ref: np.ndarray
    x: np.ndarray
    x_meas: np.ndarray
    u: np.ndarray
    u_cmd: np.ndarray
    s: Optional[np.ndarray] = None
    p: Optional[np.ndarray] = None

    @property
    def e(self) -> np.ndarray:
        """Position error x - xd at each t_j (the DSMC's sign; the PID's e is -e)."""
        return self.x - self.x_ref

    @property
    def T(self) -> float:
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else float("nan")


def _ref_array(reference: object) -> np.ndarray:
    x = getattr(reference, "x", reference)
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1 or arr.size < 2:
        raise DsmcError(f"reference: expected at least 2 samples of xd at t_j = j T; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise DsmcError("reference: contains NaN or inf; expected finite positions in um")
    return arr


def run_closed_loop(controller: Controller, plant: SampledPlant, reference: object, *,
                    sensor: Optional[Sensor] = None, dac: Optional[Dac] = None,
                    x0: float = 0.0, u0: Optional[float] = None) -> Trace:
    """Run ``controller`` against ``plant`` over the reference samples xd(t_j).

    ``reference`` is an array of xd at t_j = j T (or an object with such an ``x``
    attribute, e.g. trajectories.Reference). One step per sample: at t_j the controller
    gets x_meas(t_j) and xd(t_{j+1}) (the last sample is repeated at the end) and its
    output, through the DAC, is held over [t_j, t_{j+1}).

    The plant starts at rest at x0 and the controller is initialised with
    ``init(x0, u0)``, u0 defaulting to the plant's rest input for x0 (0 for x0 = 0).
    Sensor and DAC are optional (None = ideal).
    """
    xr = _ref_array(reference)
    n = xr.size
    T = float(plant.T)
    plant.reset(x0)
    if u0 is None:
        u0 = plant.rest_input(x0)
    controller.init(float(x0), float(u0))
    state = getattr(controller, "state", None)
    has_s = state is not None and hasattr(state, "s")
    noise = sensor.noise(n).tolist() if sensor is not None else None
    quant = sensor.quantise if (sensor is not None and sensor.resolution > 0.0) else None
    conv = dac.convert if dac is not None else None
    p_at = getattr(plant, "p_at", None)

    xs = [0.0] * n
    xm = [0.0] * n
    us = [0.0] * n
    uc = [0.0] * n
    ss = [0.0] * n if has_s else None
    ref = xr.tolist()
    ref.append(ref[-1])
    x = float(x0)
    step = controller.step
    advance = plant.advance
    for j in range(n):
        xs[j] = x
        m = x
        if noise is not None:
            m += noise[j]
        if quant is not None:
            m = quant(m)
        xm[j] = m
        u = float(step(m, ref[j + 1]))
        uc[j] = u
        if conv is not None:
            u = conv(u)
        us[j] = u
        if ss is not None:
            ss[j] = controller.state.s  # type: ignore[attr-defined]
        x = advance(u)
    p = np.array([p_at(j) for j in range(n)]) if p_at is not None else None
    return Trace(t=np.arange(n) * T, x_ref=xr.copy(), x=np.array(xs), x_meas=np.array(xm),
                 u=np.array(us), u_cmd=np.array(uc), s=np.array(ss) if ss is not None else None, p=p)
