"""The DSMC's loop on the real plant: its float64 law as the linear map that
``design.stability`` linearises (the kind's hook, and the report's section)."""

from __future__ import annotations

import numpy as np

from ...design.model import Design
from ...design.stability import LoopAnalysis, analyse
from ..base import open_limits
from .reference import DsmcReference, DsmcState


def loop_law(design: Design):
    """(law, state size, perturbation size): the state is [x2, x3, u_prev, eps] at xd = 0,
    the limits opened; the perturbation keeps |s| <= (|lambda_p| + 2 |lambda_i|) scale far
    inside the boundary layer, where sat(s/phi) = s/phi and the law is linear."""
    ref = DsmcReference(open_limits(design))

    def law(z, x_meas):
        ref.state = DsmcState(x2=z[0], x3=z[1], xd_prev=0.0, u_prev=z[2], eps=z[3])
        u = ref.step(x_meas, 0.0)
        st = ref.state
        return u, np.array([st.x2, st.x3, st.u_prev, st.eps])

    g = design.gains
    return law, 4, 1e-3 * g.phi / (abs(g.lambda_p) + 2 * abs(g.lambda_i) + 1.0)


def closed_loop(design: Design) -> LoopAnalysis:
    law, n, scale = loop_law(design)
    return analyse(design, law, n, scale, DsmcReference(design))
