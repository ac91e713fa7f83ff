"""The float C step of the DSMC (``templates/float.c.j2``), operation by operation.

Every operation of the C is done here in the same IEEE type, in the same order, with no
contraction (the proof compiles with ``-ffp-contract=off`` and requires
``FLT_EVAL_METHOD == 0``), so where the target's float rounds correctly the C's outputs
and states equal these bit for bit. The constants are what the C literals become
(``fixed.floats.number``); ``bits`` is the width the target gives the C type (a ``double``
has 32 bits on AVR and STM8). The template's rules for non-finite values (a step whose
unclamped u is not finite leaves the state as it was and returns u_prev; init takes a
non-finite x0 or u0 as 0 and clamps u0 into the limits) are done here the C's way, by
``(v - v) == 0``, so the proof covers them.
"""

from __future__ import annotations

import numpy as np

from ...design.discretise import eps_max, law_coefficients
from ...design.model import Design
from ...fixed.floats import TYPES, bound_at_least, c_finite, init_inputs, limits, number


class DsmcFloatEmulation:
    def __init__(self, design: Design, bits: int):
        self.t = TYPES[bits]
        c, g, lim = law_coefficients(design), design.gains, design.limits
        k = {name: number(v, bits) for name, v in (
            ("lambda_p", g.lambda_p), ("lambda_i", g.lambda_i), ("phi", g.phi), ("inv_phi", c.inv_phi),
            ("c_e", c.c_e), ("c_d", c.c_d), ("c_b", c.c_b), ("c_m", c.c_m), ("c_s", c.c_s))}
        k["u_min"], k["u_max"] = limits(lim.u_min, lim.u_max, bits)
        k["eps_max"] = bound_at_least(eps_max(design), bits)
        self.k = k
        self.zero, self.one = self.t(0.0), self.t(1.0)
        self.init(0.0, 0.0)

    def init(self, x0, u0) -> None:
        t, k = self.t, self.k
        x0, u0 = init_inputs(t, x0, u0, k["u_min"], k["u_max"])
        self.x2 = self.x3 = self.xd_prev = x0
        self.u_prev = u0
        self.eps = self.zero

    def step(self, x_meas, x_ref):
        t, k = self.t, self.k
        xm, xr = t(x_meas), t(x_ref)
        with np.errstate(invalid="ignore", over="ignore"):  # a non-finite input: the C holds (below)
            e = xm - self.xd_prev
            eps = self.eps + e
            if eps > k["eps_max"]:
                eps = k["eps_max"]
            elif eps < -k["eps_max"]:
                eps = -k["eps_max"]
            s = k["lambda_p"] * e + k["lambda_i"] * eps
            if s > k["phi"]:
                sw = self.one
            elif s < -k["phi"]:
                sw = -self.one
            else:
                sw = s * k["inv_phi"]
            u = self.u_prev + k["c_e"] * e
            u = u + k["c_d"] * (xr - xm)
            u = u - k["c_b"] * (self.x2 - xm)
            u = u - k["c_m"] * (self.x3 - self.x2)
            u = u - k["c_s"] * sw
        if not c_finite(u):
            return self.u_prev
        if u > k["u_max"]:
            u = k["u_max"]
        elif u < k["u_min"]:
            u = k["u_min"]
        self.x3, self.x2, self.xd_prev, self.u_prev, self.eps = self.x2, xm, xr, u, eps
        return u

    def c_state(self) -> dict:
        return {"x2": self.x2, "x3": self.x3, "xd_prev": self.xd_prev, "u_prev": self.u_prev, "eps": self.eps}
