"""The float C step of the ZOH law (``templates/zoh_float.c.j2``), operation by operation.

The same rules as the DSMC's emulation (``controllers/dsmc/emulate.py``): every operation
of the C in the same IEEE type and order, no contraction, the constants as the C literals
become them (``fixed.floats.number``), non-finite values tested the C's way. ``bits`` is the
width the target gives the C type.
"""

from __future__ import annotations

import numpy as np

from ...design.model import Design
from ...fixed.floats import TYPES, bound_at_least, c_finite, init_inputs, limits, number
from .law import ZohCoefficients, coefficients

# The constants of the float C, by macro name (without the prefix), from the regrouped law;
# regime B uses only the ones it names (:func:`constants`).
_A = ("R_V1", "R_V2", "R_V3", "R_M1", "R_M2", "R_M3", "INV_G0", "GAMMA_F", "LAMBDA_V", "LAMBDA_V_T",
      "LAMBDA_P", "LAMBDA_I", "LAMBDA_A", "C_V", "C_I", "C_DV", "C_F", "C_S", "G", "PHI", "INV_PHI", "KAPPA")
_B = ("C_F", "C_S", "PHI", "INV_PHI", "KAPPA")


def constants(c: ZohCoefficients) -> dict[str, float]:
    """``{macro: float64 value}`` of the float C's coefficients (the limits and the iota bound
    are rounded inward/upward by ``fixed.floats``, separately)."""
    every = {"R_V1": c.r_v[0], "R_V2": c.r_v[1], "R_V3": c.r_v[2], "R_M1": c.r_m[0], "R_M2": c.r_m[1],
             "R_M3": c.r_m[2], "INV_G0": c.inv_g0, "GAMMA_F": c.gamma_f, "LAMBDA_V": c.lambda_v,
             "LAMBDA_V_T": c.lambda_v_t, "LAMBDA_P": c.lambda_p, "LAMBDA_I": c.lambda_i, "LAMBDA_A": c.lambda_a,
             "C_V": c.c_v, "C_I": c.c_i, "C_DV": c.c_dv, "C_F": c.c_f, "C_S": c.c_s, "G": c.g, "PHI": c.phi,
             "INV_PHI": 1.0 / c.phi, "KAPPA": c.kappa}
    return {k: every[k] for k in (_A if c.regime == "A" else _B)}


# The C's state, in struct order, per regime (C field names; all of the format's one type, so
# the header's order by size, render.c_text.by_size, is this one)
STATE_A = ("x2", "x3", "xd_prev", "dc_prev", "u_prev", "u_prev2", "psi", "iota")
STATE_B = ("xd_prev", "dc_prev", "u_prev")


class ZohFloatEmulation:
    def __init__(self, design: Design, bits: int):
        self.t = TYPES[bits]
        self.c = coefficients(design)
        self.regime = self.c.regime
        self.k = {name: number(v, bits) for name, v in constants(self.c).items()}
        self.k["U_MIN"], self.k["U_MAX"] = limits(design.limits.u_min, design.limits.u_max, bits)
        self.k["IOTA_MAX"] = bound_at_least(self.c.iota_max, bits)
        self.k["PSI_MAX"] = bound_at_least(self.c.psi_max, bits)
        self.zero, self.one = self.t(0.0), self.t(1.0)
        self.s = self.zero  # the last step's sliding variable (not state: for the probes)
        self.init(0.0, 0.0)

    def init(self, x0, u0) -> None:
        t, k = self.t, self.k
        x0, u0 = init_inputs(t, x0, u0, k["U_MIN"], k["U_MAX"])
        self.xd_prev, self.dc_prev, self.u_prev = x0, self.zero, u0
        if self.regime == "A":
            self.x2 = self.x3 = x0
            self.u_prev2 = self.psi = u0  # at rest at x0 under u0: psi = x0/G0 - f_hat = u0
            self.iota = self.zero

    def _sat(self, s):
        k = self.k
        if s > k["PHI"]:
            return self.one
        if s < -k["PHI"]:
            return -self.one
        return s * k["INV_PHI"]

    def step(self, x_meas, x_ref):
        t, k = self.t, self.k
        xm, xr = t(x_meas), t(x_ref)
        with np.errstate(invalid="ignore", over="ignore"):  # a non-finite value: the C holds (below)
            e = xm - self.xd_prev
            jump = xr - self.xd_prev
            lo, hi = self.dc_prev - k["KAPPA"], self.dc_prev + k["KAPPA"]
            dc = jump
            if dc > hi:
                dc = hi
            elif dc < lo:
                dc = lo
            if self.regime == "B":
                s = self.s = e - (jump - dc)
                u = self.u_prev + k["C_F"] * dc
                u = u - k["C_S"] * self._sat(s)
                fin = c_finite(u) and c_finite(xm) and c_finite(xr)
            else:
                d1, d2, du = xm - self.x2, self.x2 - self.x3, self.u_prev - self.u_prev2
                v = k["R_V1"] * d1 + k["R_V2"] * d2
                v = v + k["R_V3"] * du
                dmu = k["R_M1"] * d1 + k["R_M2"] * d2
                dmu = dmu + k["R_M3"] * du
                q = d1 * k["INV_G0"]
                psi = self.psi + q
                psi = psi + k["GAMMA_F"] * (((self.u_prev - self.psi) - q) - dmu)
                if psi > k["PSI_MAX"]:
                    psi = k["PSI_MAX"]
                elif psi < -k["PSI_MAX"]:
                    psi = -k["PSI_MAX"]
                iota = self.iota + k["LAMBDA_I"] * e
                s = k["LAMBDA_V"] * v - k["LAMBDA_V_T"] * self.dc_prev
                s = s + k["LAMBDA_P"] * e
                s = self.s = s + iota
                iota = iota + k["LAMBDA_A"] * (jump - dc)
                u = psi + k["C_V"] * v
                u = u - k["C_I"] * e
                u = u + k["C_DV"] * (dc - self.dc_prev)
                u = u + k["C_F"] * dc
                u = u - k["C_S"] * self._sat(s)
                fin = (c_finite(u) and c_finite(xm) and c_finite(xr) and c_finite(psi)
                       and c_finite(iota))
        if not fin:
            return self.u_prev
        un = u
        if u > k["U_MAX"]:
            u = k["U_MAX"]
        elif u < k["U_MIN"]:
            u = k["U_MIN"]
        if self.regime == "A":
            if u != un:  # bumpless: what the clamp removed goes into the integral
                iota = iota + k["G"] * (un - u)
            if iota > k["IOTA_MAX"]:
                iota = k["IOTA_MAX"]
            elif iota < -k["IOTA_MAX"]:
                iota = -k["IOTA_MAX"]
            self.x3, self.x2, self.u_prev2, self.psi, self.iota = self.x2, xm, self.u_prev, psi, iota
        self.xd_prev, self.dc_prev, self.u_prev = xr, dc, u
        return u

    def c_state(self) -> dict:
        return {name: getattr(self, name) for name in (STATE_A if self.regime == "A" else STATE_B)}
