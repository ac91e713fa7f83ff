"""Is the loop stable on the real plant? The closed loop of a controller law with the model (5)
it is built on and with the exact zero-order-hold model of the continuous plant (2).

The law inverts (5) in one step, and backward Euler misplaces a lightly damped resonance near
or above the Nyquist frequency (the paper's 388 Hz mode at T = 4 ms), so gains that are
dead-beat on (5) can be unstable on the plant (2) they are meant for: the paper's DSMC #2 at
4 ms (pole -1.36), its DSMC #1 at 1 ms and below (bench/investigate_closed_loop.py). Two
checks, both cheap enough for every ``generate`` (numpy, a few thousand float64 steps):

- the poles of the loop linearised where the law is linear (the DSMC inside its boundary
  layer, no clamp), on (5) and on the ZOH model: the matrix of one sample of the loop, found
  column by column from the controller's own float64 step (``LoopStep``);
- a set-point step simulated through the output limits on the ZOH model with the controller's
  float64 reference law: overshoot, settling and a limit cycle at the limits (u banging from
  one limit to the other), which the linearisation cannot see.

Pure functions of the design and of what a controller kind hands in (``controllers/base.py``
owns the hook; the kinds implement it). Nothing here knows a kind.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

import itertools

from .discretise import euler_loop_model, zoh_loop_model
from .model import Design, Plant
from ..errors import tag_warning

# The controller as a linear map at xd = 0: (its state vector, x_meas) -> (u, next state vector),
# evaluated with the output limits opened (a kind builds it from its float64 reference).
LoopStep = Callable[[np.ndarray, float], tuple[float, np.ndarray]]

STEP_OF_FULLSCALE = 20.0 / 64.0  # the set-point step: 20 um at the paper's 64 um full scale
SETTLE_BAND = 0.05  # settled: within 5 % of the step for the rest of the run
RUN_SECONDS = 0.2  # the step's duration, within the sample counts below
MIN_SAMPLES, MAX_SAMPLES = 200, 5000  # keeps the run under ~50 ms of Python at any T
RADIUS_TOL = 1e-9  # a pole at |z| = 1 up to float rounding (the DSMC's u_prev with lambda_i = 0) is not unstable


class Stepper(Protocol):
    def init(self, x0, u0) -> None: ...

    def step(self, x_meas, x_ref): ...


def _num(v: float) -> str:
    return f"{v:+.4f}" if abs(v) >= 5e-5 else "0"  # no "-0.0000" for a pole at the origin


@dataclass(frozen=True)
class LoopPoles:
    """The closed-loop poles of the linearised loop on one plant model, largest |z| first."""

    model: str  # "(5)" or "ZOH"
    poles: tuple[complex, ...]

    @property
    def radius(self) -> float:
        return max(abs(p) for p in self.poles)

    def text(self, n: int = 3) -> str:
        shown = []
        for p in self.poles:
            if len(shown) == n:
                break
            if p.imag < 0 and any(abs(q - p.conjugate()) < 1e-12 for q in self.poles):
                continue  # a conjugate pair is shown once, as a +- b j
            shown.append(_num(p.real) + (f" +-{abs(p.imag):.4f}j" if abs(p.imag) >= 5e-5 else ""))
        return f"|z|max {self.radius:.4f} ({', '.join(shown)})"


@dataclass(frozen=True)
class StepRun:
    """A set-point step of ``step_um`` through the output limits on the ZOH model."""

    step_um: float
    samples: int
    T: float
    overshoot_pct: float  # (max x - step) / step, 0 if x never passes the step
    settling_s: float | None  # time from the step to the last sample outside the 5 % band; None: never settles
    limit_cycle: bool  # u hits both limits again and again in the last half of the run
    x_tail: tuple[float, float]  # min, max of x in the last half, um
    u_tail: tuple[float, float]  # min, max of u in the last half, V

    def text(self) -> str:
        what = (f"within {SETTLE_BAND:.0%} from {self.settling_s * 1e3:.3g} ms on" if self.settling_s is not None
                else f"not within {SETTLE_BAND:.0%} for the last quarter of {self.samples * self.T * 1e3:.3g} ms")
        # an overshoot of float rounding (1e-13 %) is none: the text is compared by verify's render check
        overshoot = self.overshoot_pct if self.overshoot_pct >= 1e-6 else 0.0
        out = f"{self.step_um:.3g} um step: overshoot {overshoot:.3g} %, {what}"
        if self.limit_cycle:
            out += (f"; limit cycle at the limits (u {self.u_tail[0]:.3g} .. {self.u_tail[1]:.3g} V, "
                    f"x {self.x_tail[0]:.4g} .. {self.x_tail[1]:.4g} um)")
        return out


PAPER_LAW_HINT = ("retune the gains on the ZOH model of the plant at this T, or sample nearer the paper's 4 ms: "
                  "its law inverts a backward-Euler model in one step, which puts the sampled plant's ZOH zero among "
                  "the closed-loop poles at faster T, so no gains may fix it there")


@dataclass(frozen=True)
class LoopAnalysis:
    be: LoopPoles
    zoh: LoopPoles
    step: StepRun

    @property
    def unstable(self) -> bool:
        return self.zoh.radius > 1.0 + RADIUS_TOL

    @property
    def chatters(self) -> bool:
        return self.step.limit_cycle

    def lines(self) -> list[str]:
        """What the console and the report say, one line per check."""
        return [f"closed loop on model (5): {self.be.text()}",
                f"closed loop on the ZOH model of (2): {self.zoh.text()}"
                + (" -- UNSTABLE" if self.unstable else ""),
                f"on the ZOH model, {self.step.text()}"]

    def warning(self, what: str, hint: str | Callable[[], str] | None = None) -> str | None:
        """The one warning line, or None when the loop is stable and does not chatter on ZOH;
        ``hint``: what to do (default: the paper's law's advice), or a function that says it,
        called only when there is a warning (it may measure another law)."""
        if not (self.unstable or self.chatters):
            return None
        why = []
        if self.unstable:
            p = self.zoh.poles[0]
            why.append(f"unstable on the ZOH model of the plant (pole at {p.real:+.3f}"
                       + (f" +-{abs(p.imag):.3f}j" if abs(p.imag) > 1e-12 else "") + f", |z| = {abs(p):.3f})")
        if self.chatters:
            why.append(f"a {self.step.step_um:.3g} um step ends in a limit cycle between the output limits")
        return tag_warning("stability-unstable" if self.unstable else "stability-limit-cycle",
                           f"stability: {what} is {' and '.join(why)}; got |z|max {self.zoh.radius:.4f} on ZOH "
                           f"({self.be.radius:.4f} on the backward-Euler model (5)); expected a stable loop on the "
                           "plant. hint: " + ((hint() if callable(hint) else hint) or PAPER_LAW_HINT))

    def as_dict(self) -> dict:
        def poles(lp: LoopPoles) -> dict:
            return {"radius": lp.radius, "poles": [[p.real, p.imag] for p in lp.poles]}

        def g6(v: float | None) -> float | None:
            # 6 significant digits: the run's last bits differ between BLAS builds and numpy
            # versions, and the report is compared as text by verify DIR's render check
            return None if v is None else float(f"{v:.6g}")

        s = self.step
        return {"model_5": poles(self.be), "zoh": poles(self.zoh), "unstable_on_zoh": self.unstable,
                "step": {"step_um": s.step_um, "samples": s.samples, "overshoot_pct": g6(s.overshoot_pct),
                         "settling_s": g6(s.settling_s), "limit_cycle": s.limit_cycle,
                         "x_tail_um": [g6(v) for v in s.x_tail], "u_tail_V": [g6(v) for v in s.u_tail]},
                "chatters_at_limits": self.chatters}


def loop_matrix(A: np.ndarray, B: np.ndarray, law: LoopStep, n_ctrl: int, scale: float) -> np.ndarray:
    """One sample of the loop (plant state, controller state) -> next, column by column from
    unit perturbations of size ``scale``: exact for a law that is linear there."""
    npl = A.shape[0]
    n = npl + n_ctrl
    M = np.zeros((n, n))
    for i in range(n):
        z = np.zeros(n)
        z[i] = scale
        u, zc = law(z[npl:], float(z[0]))
        M[:, i] = np.concatenate([A @ z[:npl] + B * u, zc]) / scale
    return M


def _sorted_poles(M: np.ndarray) -> tuple[complex, ...]:
    # Rounded to 1e-4 (what the report shows): a multiple pole at 0 (the dead-beat part) comes out of LAPACK scattered
    # by ~1e-5 in directions that depend on the build, and the report must be the same text
    # wherever verify DIR renders it again. Largest |z| first, equal moduli in a fixed order.
    ev = [complex(round(v.real, 4) + 0.0, round(v.imag, 4) + 0.0) for v in np.linalg.eigvals(M)]
    return tuple(sorted(ev, key=lambda v: (-abs(v), -v.real, -v.imag)))


def step_run(design: Design, ctrl: Stepper) -> StepRun:
    """The set-point step on the ZOH model: at rest at 0 (init(0, 0)), the reference steps after
    a tenth of the run; ``ctrl`` is the kind's float64 reference law with the design's limits."""
    A, B = zoh_loop_model(design)
    a00, a01, a10, a11 = (float(v) for v in A.ravel())
    b0, b1 = float(B[0]), float(B[1])
    T = design.T
    n = min(MAX_SAMPLES, max(MIN_SAMPLES, math.ceil(RUN_SECONDS / T)))
    k0 = n // 10
    r = STEP_OF_FULLSCALE * design.scaling.x_fullscale
    ctrl.init(0.0, 0.0)
    x = v = 0.0
    xs, us = np.empty(n), np.empty(n)
    for k in range(n):
        u = float(ctrl.step(x, r if k >= k0 else 0.0))
        if not math.isfinite(u):
            u = 0.0
        x, v = a00 * x + a01 * v + b0 * u, a10 * x + a11 * v + b1 * u
        if not math.isfinite(x) or abs(x) > 1e30:  # diverged without limits to hold it: stop
            xs[k:], us[k:] = math.copysign(1e30, x) if math.isfinite(x) else 1e30, u
            break
        xs[k], us[k] = x, u
    after = xs[k0:]
    overshoot = max(0.0, (float(after.max()) - r) / r * 100.0)
    outside = np.nonzero(np.abs(after - r) > SETTLE_BAND * r)[0]
    last_out = int(outside[-1]) + 1 if outside.size else 0
    settled = last_out < len(after) * 3 // 4
    tail = slice(n // 2, n)
    lim = design.limits
    span = lim.u_max - lim.u_min
    at_max = us[tail] >= lim.u_max - 1e-9 * span
    at_min = us[tail] <= lim.u_min + 1e-9 * span
    # a limit cycle at the limits: u goes from one limit to the other, again and again
    hits = np.nonzero(at_max | at_min)[0]
    flips = int(np.count_nonzero(np.diff(at_max[hits].astype(np.int8)))) if hits.size else 0
    return StepRun(step_um=r, samples=n, T=T, overshoot_pct=overshoot,
                   settling_s=(last_out * T) if settled else None, limit_cycle=flips >= 4,
                   x_tail=(float(xs[tail].min()), float(xs[tail].max())),
                   u_tail=(float(us[tail].min()), float(us[tail].max())))


CORNERS = {"k": 0.2, "d": 0.2, "b": 0.5}  # relative uncertainty of each plant parameter


def corners(plant: Plant) -> list[Plant]:
    """The 8 corners of the box k (1 +-0.2), d (1 +-0.2), b (1 +-0.5) around ``plant``."""
    out = []
    for sk, sd, sb in itertools.product((-1, 1), repeat=3):
        out.append(Plant(b=plant.b * (1 + sb * CORNERS["b"]), k=plant.k * (1 + sk * CORNERS["k"]),
                         d=plant.d * (1 + sd * CORNERS["d"])))
    return out


def worst_corner(design: Design, law: LoopStep, n_ctrl: int, scale: float) -> tuple[float, Plant]:
    """The largest |z| of the loop linearised on the ZOH model of each of the 8 :func:`corners`
    of the plant, the law designed on the nominal one (``law``: as :func:`analyse` takes it),
    and the corner where it is."""
    radii = [(max(abs(p) for p in _sorted_poles(loop_matrix(*zoh_loop_model(design.with_(plant=c)), law, n_ctrl,
                                                              scale))), c) for c in corners(design.plant)]
    return max(radii, key=lambda rc: rc[0])


def analyse(design: Design, law: LoopStep, n_ctrl: int, scale: float, reference: Stepper) -> LoopAnalysis:
    """The linearised loop on (5) and on ZOH (``law``, ``n_ctrl`` state entries, perturbations
    of ``scale`` inside the law's linear region) and the step on ZOH (``reference``)."""
    be = LoopPoles("(5)", _sorted_poles(loop_matrix(*euler_loop_model(design), law, n_ctrl, scale)))
    zoh = LoopPoles("ZOH", _sorted_poles(loop_matrix(*zoh_loop_model(design), law, n_ctrl, scale)))
    return LoopAnalysis(be, zoh, step_run(design, reference))
