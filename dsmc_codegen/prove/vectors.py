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
from ..errors import DsmcError

# How many vectors a proof runs by default, defined once here (the CLI, the Python API
# and the README say these numbers): ``make_vectors(n)`` makes exactly n, and a run
# reports n plus the controller kind's probe steps.
GENERATE_VECTORS = 20_000  # dsmc-codegen generate, and api.prove()
VERIFY_VECTORS = 100_000  # dsmc-codegen verify DIR, and dsmc_codegen.verify.verify()
TARGET_VECTORS = 2_000  # on a simulated processor: verify --target T, generate --target T, verify_on_target()


@dataclass(frozen=True)
class VectorSet:
    """Inputs of a proof: ``init(x0, u0)``, then one ``step`` per pair, with ``init`` called
    again before step ``k`` for every ``(k, x0, u0)`` of ``inits`` (ascending ``k``)."""

    x_meas: np.ndarray  # um (or input words, once converted)
    x_ref: np.ndarray  # um
    x0: float = 0.0
    u0: float = 0.0  # V (or an output word)
    inits: tuple[tuple[int, float, float], ...] = ()
    probe_steps: int = 0  # of len(): the steps of the kind's probes at the end (``with_probes``)

    def __len__(self) -> int:
        return len(self.x_meas)

    def runs(self):
        """``(start, stop, x0, u0)`` for every call of ``init`` (the first at step 0), in
        order, empty runs included (two inits before the same step leave one empty)."""
        starts = [(0, self.x0, self.u0), *self.inits]
        for j, (a, x0, u0) in enumerate(starts):
            yield a, starts[j + 1][0] if j + 1 < len(starts) else len(self), x0, u0

    def segments(self):
        """``(start, stop, x0, u0)``: the non-empty runs between two calls of ``init``."""
        return ((a, b, x0, u0) for a, b, x0, u0 in self.runs() if b > a)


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


def make_vectors(design: Design, n: int = GENERATE_VECTORS, seed: int = 0, x_range: float | None = None) -> VectorSet:
    """A mixed set of exactly ``n`` vectors over [-x_range, x_range] um (default: full
    scale): six parts of ``n // 6`` vectors each, the last (the closed loop) taking the
    remainder too."""
    n = int(n)
    if n < 1:
        raise DsmcError(f"vectors: must be at least 1; got {n}; expected e.g. {TARGET_VECTORS}")
    rng = np.random.default_rng(seed)
    r = design.scaling.x_fullscale if x_range is None else x_range
    parts_m, parts_r = [], []
    m = n // 6

    def add(a, b):
        parts_m.append(np.asarray(a, dtype=float))
        parts_r.append(np.asarray(b, dtype=float))

    add(rng.uniform(-r, r, m), rng.uniform(-r, r, m))  # anything in range
    steps = np.repeat(rng.uniform(-r, r, max(-(-m // 50), 1)), 50)[:m]
    add(np.roll(steps, 3) * 0.9, steps)  # set-point changes, lagging measurement
    t = np.arange(m)
    add(r * np.sin(2 * np.pi * t / 97.0 + 0.3), r * np.sin(2 * np.pi * (t + 1) / 97.0 + 0.3))
    ext = np.where(rng.integers(0, 2, m) == 1, r, -r)
    add(ext, -ext)  # full-scale extremes and sign flips every step
    # Long pushes against each limit, held, then unwound at rest: the output, the integral
    # states and their anti-windup bounds reach their clamps and leave them again
    # (q + q/2 + q + the rest = m vectors).
    q = m // 3
    for sign, rest in ((1.0, q // 2), (-1.0, m - 2 * q - q // 2)):
        add(np.full(q, sign * r), np.full(q, -sign * r))
        add(np.zeros(rest), np.zeros(rest))
    xm, xr = closed_loop_trajectory(design, n - 5 * m, rng)
    add(xm, xr)
    x_meas, x_ref = np.concatenate(parts_m), np.concatenate(parts_r)
    assert len(x_meas) == n
    return VectorSet(x_meas, x_ref, inits=_inits(design, len(x_meas), rng))


def _inits(design: Design, n: int, rng: np.random.Generator) -> tuple[tuple[int, float, float], ...]:
    """``init`` again at points spread over the set, with u0 across the whole output range,
    at both limits and beyond them (init clamps), and x0 across the input range."""
    lim, sc = design.limits, design.scaling
    u0s = [lim.u_min, lim.u_max, 0.0, 1.5 * lim.u_min, 1.5 * lim.u_max, -sc.u_fullscale, sc.u_fullscale,
           *rng.uniform(lim.u_min, lim.u_max, 9).tolist()]
    where = np.linspace(0, n, len(u0s) + 2)[1:-1].astype(int).tolist()
    x0s = rng.uniform(-sc.x_fullscale, sc.x_fullscale, len(u0s)).tolist()
    return tuple((int(k), float(x0), float(u0)) for k, x0, u0 in zip(where, x0s, u0s))


def proof_vectors(design: Design, fmt, n: int = GENERATE_VECTORS, seed: int = 0, probes=(),
                  nonfinite: bool = True) -> VectorSet:
    """:func:`make_vectors` (exactly ``n`` vectors) over all that the format's inputs can carry (a Qm.n input
    reaches 2^m full scales, and the extremes of that range are part of the proof), then
    the controller kind's ``probes`` (``kind.probes``), each after its own init; their steps
    are counted in ``probe_steps``. For a float format the probes begin with
    :func:`nonfinite_runs`, unless ``nonfinite`` is False (a float library without IEEE NaN
    and infinities: sdcc's)."""
    x_range = design.scaling.x_fullscale * 2.0 ** (fmt.int_bits if fmt.is_fixed else 0)
    if nonfinite and not fmt.is_fixed:  # a float step takes NaN and +-inf as they come; the proof covers them
        probes = (*nonfinite_runs(design), *probes)
    return with_probes(make_vectors(design, n=n, seed=seed, x_range=x_range), probes)


def nonfinite_runs(design: Design) -> tuple[tuple[float, float, tuple[tuple[float, float], ...]], ...]:
    """Runs ``(x0, u0, steps)`` with NaN and +-inf (float formats only: a fixed-point step
    takes words, and the header's conversions map these to words): in init, in x_meas, in
    x_ref, in both, one at a time between finite steps, and in the middle of a push that
    holds the output at a limit, so that holding the state and the last output is proved
    bit for bit like every other step."""
    fs, nan, inf = design.scaling.x_fullscale, float("nan"), float("inf")
    mixed = ((0.1 * fs, 0.2 * fs), (nan, 0.2 * fs), (0.1 * fs, nan), (0.15 * fs, 0.2 * fs), (inf, 0.0),
             (0.0, -inf), (-inf, inf), (nan, nan), (0.3 * fs, 0.1 * fs), (-inf, 0.1 * fs), (0.2 * fs, inf),
             (0.25 * fs, 0.1 * fs))
    push = ((fs, -fs),) * 40 + ((nan, -fs), (fs, inf), (-inf, -fs)) + ((fs, -fs),) * 5 + ((-fs, fs),) * 10
    return ((nan, inf, mixed), (inf, nan, mixed[::-1]), (-inf, -inf, push), (0.0, 0.0, push))


def with_probes(vs: VectorSet, probes) -> VectorSet:
    """``vs`` followed by runs ``(x0, u0, [(x_meas, x_ref), ...])``, each after an init
    (``probe_steps`` counts their steps)."""
    xm, xr, inits = [vs.x_meas], [vs.x_ref], list(vs.inits)
    at = len(vs)
    for x0, u0, steps in probes:
        inits.append((at, float(x0), float(u0)))
        xm.append(np.array([a for a, _ in steps], dtype=float))
        xr.append(np.array([b for _, b in steps], dtype=float))
        at += len(steps)
    return VectorSet(np.concatenate(xm), np.concatenate(xr), vs.x0, vs.u0, tuple(inits),
                     vs.probe_steps + at - len(vs))
