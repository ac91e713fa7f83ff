"""The ZOH law's loop on the real plant: its float64 law as the linear map that
``design.stability`` linearises, on the nominal plant and on the corners of its uncertainty."""

from __future__ import annotations

import functools

import numpy as np

from ...design.model import Design, Plant
from ...design.stability import LoopAnalysis, analyse, worst_corner
from ..base import open_limits
from .law import ZohLawReference


def loop_law(design: Design):
    """(law, state size, perturbation size) at xd = 0 with the limits opened: the state is
    [x2, x3, u_prev, u_prev2, f_hat, iota] in regime A, [u_prev] in regime B (the reference
    does not move, so dc stays 0). The perturbation keeps |s| far inside the boundary layer,
    where sat(s/phi) = s/phi and the law is linear."""
    ref = ZohLawReference(open_limits(design))
    g = ref.gains
    if g.regime == "B":
        def law_b(z, x_meas):
            ref.init(0.0, 0.0)
            ref.u1 = z[0]
            u = ref.step(x_meas, 0.0)
            return u, np.array([ref.u1])

        return law_b, 1, 1e-3 * g.phi

    def law_a(z, x_meas):
        ref.init(0.0, 0.0)
        ref.x2, ref.x3, ref.u1, ref.u2, ref.f_hat, ref.iota = (float(v) for v in z)
        u = ref.step(x_meas, 0.0)
        return u, np.array([ref.x2, ref.x3, ref.u1, ref.u2, ref.f_hat, ref.iota])

    reach = abs(g.lambda_v) * float(np.abs(ref.R[0]).sum()) + abs(g.lambda_p) + abs(g.lambda_i) + 1.0
    return law_a, 6, 1e-3 * g.phi / reach


# One generation asks for the loop's analysis from its summary, its warnings, its report and
# (through the paper's law's warning) its way forward: each design is analysed once.
@functools.lru_cache(maxsize=16)
def closed_loop(design: Design) -> LoopAnalysis:
    law, n, scale = loop_law(design)
    return analyse(design, law, n, scale, ZohLawReference(design))


@functools.lru_cache(maxsize=16)
def corners_worst(design: Design) -> tuple[float, Plant]:
    """The largest |z| of the loop over the 8 corners k +-20 %, d +-20 %, b +-50 % (the law
    designed on the nominal plant), and the corner where it is."""
    law, n, scale = loop_law(design)
    return worst_corner(design, law, n, scale)


def corner_line(design: Design) -> str:
    """:func:`corners_worst` as the summary and the report say it."""
    radius, plant = corners_worst(design)
    return (f"closed loop on the ZOH model, worst of the 8 corners k +-20 %, d +-20 %, b +-50 %: |z|max {radius:.4f} "
            f"(at b = {plant.b:.6g}, k = {plant.k:.6g}, d = {plant.d:.6g})"
            + (" -- UNSTABLE" if radius > 1.0 + 1e-9 else ""))
