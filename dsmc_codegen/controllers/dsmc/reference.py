"""Float64 reference of one DSMC step, written literally from eqs. (12)-(14), (20), (29).

This is the ground truth the generated C is proven against. It deliberately uses the
paper's own grouping of eq. (20), not the regrouped form the C uses, so that a slip in
the algebra of ``discretise.law_coefficients`` cannot hide in both.

Call convention (docs/law.md section 3): ``step(x_meas, x_ref)`` with x_meas = x_k-1 (newest
measurement) and x_ref = xd_k (the target one sample ahead); returns u_k clamped to
[u_min, u_max], and the clamped value is stored as u_k-1. Two rules beyond the paper, the
same in every generated format: eps_k-1 is clamped to +-eps_max (``discretise.eps_max``,
anti-windup) right after it takes e_k-1 and before s is formed; and a step whose unclamped
u is not finite (a NaN or infinite input) leaves the state as it was and returns u_k-1
(``init`` takes a non-finite x0 or u0 as 0 and clamps u0 into the limits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ...design.discretise import discretise, eps_max
from ...design.model import Design


def sat(s: float, phi: float) -> float:
    """Eq. (29): sgn(s) outside the boundary layer |s| > phi, s/phi inside."""
    if s > phi:
        return 1.0
    if s < -phi:
        return -1.0
    return s / phi


@dataclass
class DsmcState:
    """What the controller carries between calls (all physical units, um and V)."""

    x2: float  # x_k-2
    x3: float  # x_k-3
    xd_prev: float  # xd_k-1
    u_prev: float  # u_k-1 (clamped)
    eps: float  # eps_k-2 before the call, eps_k-1 after it
    s: float = 0.0  # s_k-1 of the last call (for plots and the QSD check; not needed by the law)


class DsmcReference:
    """The DSMC step of Xu (2013) in float64."""

    def __init__(self, design: Design):
        self.design = design
        self.dm = discretise(design)
        self.eps_max = eps_max(design)
        self.state = DsmcState(0.0, 0.0, 0.0, 0.0, 0.0)

    def init(self, x0: float, u0: float) -> None:
        x0, u0 = (float(v) if math.isfinite(v) else 0.0 for v in (x0, u0))
        lim = self.design.limits
        self.state = DsmcState(x2=x0, x3=x0, xd_prev=x0, u_prev=min(max(u0, lim.u_min), lim.u_max), eps=0.0)

    def step(self, x_meas: float, x_ref: float) -> float:
        g, dm, st = self.design.gains, self.dm, self.state
        x1 = float(x_meas)
        xd = float(x_ref)
        e = x1 - st.xd_prev  # e_k-1 (eq. 12)
        eps = min(max(e + st.eps, -self.eps_max), self.eps_max)  # eps_k-1 (eq. 13), anti-windup
        s = g.lambda_p * e + g.lambda_i * eps  # s_k-1
        kl = dm.kbar / g.lambda_a
        u = (st.u_prev
             + (kl * s - kl * g.lambda_i * eps + dm.kbar * xd) / dm.dbar
             - (dm.mbar * st.x3 + (dm.bbar - dm.mbar) * st.x2 + (dm.kbar - dm.bbar) * x1) / dm.dbar
             - g.lambda_s / dm.dbar * sat(s, g.phi))  # eq. (20) with (29)
        if not math.isfinite(u):
            return st.u_prev  # a non-finite input: the state as it was
        lim = self.design.limits
        u = min(max(u, lim.u_min), lim.u_max)
        st.x3, st.x2, st.xd_prev, st.u_prev, st.eps, st.s = st.x2, x1, xd, u, eps, s
        return u

    def run(self, x_meas, x_ref, x0: float = 0.0, u0: float = 0.0) -> list[float]:
        """init(x0, u0), then one step per pair of inputs; the outputs as a list."""
        self.init(x0, u0)
        return [self.step(a, b) for a, b in zip(x_meas, x_ref)]
