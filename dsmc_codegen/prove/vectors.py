"""Input vector sets for proving a generated step: the same set for every format and target.

A vector set is a pair of arrays (x_meas, x_ref) in um, fed open loop to ``init(x0, u0)``
followed by one ``step`` per pair. It mixes what breaks fixed-point code: uniform random
values over the whole input range, set-point steps, sinusoids, full-scale extremes with
sign flips, long rests (exercising the integral and the output clamp), and a closed-loop
trajectory of the reference controller on the discrete plant (5) with a perturbation, so
the regime the controller really runs in is covered too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controllers.dsmc.reference import DsmcReference  # the regime the paper's controller runs in
from ..design.discretise import discretise
from ..design.model import Design


@dataclass(frozen=True)
class VectorSet:
    x_meas: np.ndarray  # um
    x_ref: np.ndarray  # um
    x0: float = 0.0
    u0: float = 0.0

    def __len__(self) -> int:
        return len(self.x_meas)


def closed_loop_trajectory(design: Design, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """x_meas seen by the float reference controlling the discrete plant (5) with a
    random-walk perturbation, while tracking steps and a sinusoid."""
    dm = discretise(design)
    ctrl = DsmcReference(design)
    ctrl.init(0.0, 0.0)
    fs = design.scaling.x_fullscale
    t = np.arange(n)
    ref = 0.4 * fs * np.sin(2 * np.pi * t / max(n / 3, 8)) + np.where((t // max(n // 4, 1)) % 2 == 0, 0.2, -0.2) * fs
    p = np.cumsum(rng.normal(0.0, 0.01 * abs(dm.kbar) * fs / 1e3, n))
    x = [0.0, 0.0, 0.0]  # x_k-3, x_k-2, x_k-1 of the plant
    xm = np.empty(n)
    for k in range(n):
        xm[k] = x[-1]
        u = ctrl.step(x[-1], ref[k])
        xk = (dm.dbar * u + p[k] - dm.mbar * x[-2] - dm.bbar * x[-1]) / dm.kbar
        xk = float(np.clip(xk, -fs, fs))
        x = [x[1], x[2], xk]
    return xm, ref


def make_vectors(design: Design, n: int = 20_000, seed: int = 0, x_range: float | None = None) -> VectorSet:
    """A mixed set of about ``n`` vectors over [-x_range, x_range] um (default: full scale)."""
    rng = np.random.default_rng(seed)
    r = design.scaling.x_fullscale if x_range is None else x_range
    parts_m, parts_r = [], []
    m = max(n // 6, 4)

    def add(a, b):
        parts_m.append(np.asarray(a, dtype=float))
        parts_r.append(np.asarray(b, dtype=float))

    add(rng.uniform(-r, r, m), rng.uniform(-r, r, m))  # anything in range
    steps = np.repeat(rng.uniform(-r, r, max(m // 50, 1)), 50)[:m]
    add(np.roll(steps, 3) * 0.9, steps)  # set-point changes, lagging measurement
    t = np.arange(m)
    add(r * np.sin(2 * np.pi * t / 97.0 + 0.3), r * np.sin(2 * np.pi * (t + 1) / 97.0 + 0.3))
    ext = np.where(rng.integers(0, 2, m) == 1, r, -r)
    add(ext, -ext)  # full-scale extremes and sign flips every step
    add(np.full(m, r), np.full(m, -r))  # a long push against a limit: integral and output saturate
    xm, xr = closed_loop_trajectory(design, m, rng)
    add(xm, xr)
    return VectorSet(np.concatenate(parts_m), np.concatenate(parts_r))


def proof_vectors(design: Design, fmt, n: int = 20_000, seed: int = 0) -> VectorSet:
    """:func:`make_vectors` over all that the format's inputs can carry: a Qm.n input
    reaches 2^m full scales, and the extremes of that range are part of the proof."""
    x_range = design.scaling.x_fullscale * 2.0 ** (fmt.int_bits if fmt.is_fixed else 0)
    return make_vectors(design, n=n, seed=seed, x_range=x_range)
