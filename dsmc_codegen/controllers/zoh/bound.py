"""The float64 ZOH law against the float C's arithmetic, one step at a time.

The C's float step is proved bit for bit against its emulation (``emulate.py``); this checks
that the emulation computes the law: before every step the law as the note writes it
(:class:`~dsmc_codegen.controllers.zoh.law.ZohLawReference`: the reconstruction R, the state
prediction, the reaching law solved for u) is put in the emulated state, both take the
step, and the outputs must agree within a bound derived for that one step from that state,
so it never grows with the run.
"""

from __future__ import annotations

import numpy as np

from ...design.model import Design
from ...fixed.floats import limit_offset
from .law import ZohLawReference, coefficients


def law_check(design: Design, unit_roundoff: float, x_meas, x_ref, before: dict) -> tuple[np.ndarray, np.ndarray]:
    """(u of the float64 law from each state in ``before``, the bound on |u_C - u_law| for
    that step). ``before[field][k]`` is the C's state before step k (C field names).

    Two parts, doubled to cover the neglected second-order terms:

    * the C's rounding (unit roundoff uf), by running error analysis in the C's own order of
      operations from the same state: each rounded result contributes uf times its
      magnitude, each literal is off by uf relative, and each error is carried to u by the
      magnitude of its coefficient there; sat() is 1/phi-Lipschitz (plus 4 uf for its two
      literals), the reference clip and the output clamp are 1-Lipschitz (the clamp's
      literals, binary32 values inside the limits, off by ``fixed.floats.limit_offset``);
    * the law's own float64 rounding and the regrouping's (u64 = 2^-53): 64 u64 times the
      sum of the magnitudes of every term of the note's form before it cancels (|R| |z|
      with absolute positions, the predicted state, the sliding variables), each weighted
      by how it reaches u.

    A step with a non-finite input returns u_prev in both, unchanged: bound 0.
    """
    uf, u64 = unit_roundoff, 2.0**-53
    c = coefficients(design)
    ref = ZohLawReference(design)
    m, gains = ref.model, ref.gains
    lim = design.limits
    n = len(x_meas)
    xm, xr = np.asarray(x_meas, float), np.asarray(x_ref, float)
    names = ("xd_prev", "dc_prev", "u_prev") + (("x2", "x3", "u_prev2", "psi", "iota") if c.regime == "A" else ())
    st = {k: np.asarray(before[k][:n], float) for k in names}
    held = ~(np.isfinite(xm) & np.isfinite(xr))
    u_held = st["u_prev"]
    xm, xr = np.where(held, 0.0, xm), np.where(held, 0.0, xr)
    st = {k: np.where(held, 0.0, v) for k, v in st.items()}
    # the law from every state at once: each element of the arrays one step
    law = ref.over_steps()
    law.xd_prev, law.dc_prev, law.u1 = st["xd_prev"], st["dc_prev"], st["u_prev"]
    if c.regime == "A":
        law.x2, law.x3, law.u2 = st["x2"], st["x3"], st["u_prev2"]
        law.f_hat, law.iota = st["x2"] * c.inv_g0 - st["psi"], st["iota"]
    u_law = np.where(held, u_held, law.step(xm, xr))
    a = np.abs
    e, jump, dcp = xm - st["xd_prev"], xr - st["xd_prev"], st["dc_prev"]
    dc = np.clip(jump, dcp - c.kappa, dcp + c.kappa)
    E_e, E_j = uf * a(e), uf * a(jump)
    E_dc = E_j + 2 * uf * (a(dcp) + c.kappa)

    def sat_error(s, E_s):
        return np.minimum(E_s / c.phi + 4 * uf, 2.0)

    def sat(s):
        return np.clip(s / c.phi, -1.0, 1.0)

    if c.regime == "B":
        s = e - (jump - dc)
        E_s = E_e + E_j + E_dc + uf * (a(jump - dc) + a(s))
        sw = sat(s)
        t1 = st["u_prev"] + c.c_f * dc
        un = t1 - c.c_s * sw
        E_un = (abs(c.c_f) * (E_dc + 2 * uf * a(dc)) + uf * a(t1) + abs(c.c_s) * (sat_error(s, E_s) + 2 * uf * a(sw))
                + uf * a(un))
        mag = a(st["u_prev"]) + abs(c.c_f) * (a(jump) + a(dcp) + c.kappa) + abs(c.c_s) * (1.0 + a(s) / c.phi)
        mag = mag + a(e) / m.G0 + a(xm) / m.G0  # the law's f = x/G0 - u form: |x|/G0 before it cancels
    else:
        d1, d2, du = xm - st["x2"], st["x2"] - st["x3"], st["u_prev"] - st["u_prev2"]
        Ed = [uf * a(d1), uf * a(d2), uf * a(du)]
        ds = (d1, d2, du)

        def dot(r):
            p12 = r[0] * d1 + r[1] * d2
            val = p12 + r[2] * du
            err = sum(abs(rj) * (Ej + 2 * uf * a(dj)) for rj, Ej, dj in zip(r, Ed, ds)) + uf * (a(p12) + a(val))
            return val, err

        v, E_v = dot(c.r_v)
        dmu, E_m = dot(c.r_m)
        q = d1 * c.inv_g0
        E_q = abs(c.inv_g0) * (Ed[0] + 2 * uf * a(d1))
        t1 = st["psi"] + q
        w1 = st["u_prev"] - st["psi"]
        w2 = w1 - q
        w3 = w2 - dmu
        psi = t1 + c.gamma_f * w3
        E_w3 = uf * (a(w1) + a(w2) + a(w3)) + E_q + E_m
        E_psi = E_q + uf * a(t1) + abs(c.gamma_f) * (E_w3 + 2 * uf * a(w3)) + uf * a(psi)
        iota1 = st["iota"] + c.lambda_i * e
        E_i1 = abs(c.lambda_i) * (E_e + 2 * uf * a(e)) + uf * a(iota1)
        p1 = c.lambda_v * v - c.lambda_v_t * dcp
        p2 = p1 + c.lambda_p * e
        s = p2 + iota1
        E_s = (abs(c.lambda_v) * (E_v + 2 * uf * a(v)) + 2 * uf * abs(c.lambda_v_t) * a(dcp) + uf * a(p1)
               + abs(c.lambda_p) * (E_e + 2 * uf * a(e)) + uf * a(p2) + E_i1 + uf * a(s))
        sw = sat(s)
        ddc = dc - dcp
        q1 = psi + c.c_v * v
        q2 = q1 - c.c_i * e
        q3 = q2 + c.c_dv * ddc
        q4 = q3 + c.c_f * dc
        un = q4 - c.c_s * sw
        E_un = (E_psi + abs(c.c_v) * (E_v + 2 * uf * a(v)) + abs(c.c_i) * (E_e + 2 * uf * a(e))
                + abs(c.c_dv) * (E_dc + uf * a(dcp) + 3 * uf * a(ddc)) + abs(c.c_f) * (E_dc + 2 * uf * a(dc))
                + abs(c.c_s) * (sat_error(s, E_s) + 2 * uf * a(sw)) + uf * (a(q1) + a(q2) + a(q3) + a(q4) + a(un)))
        # the note's form from the same state, term by term, weighted by how each reaches u
        (p11, p12), (p21, p22) = m.Phi
        g1, g2 = m.Gamma
        z = (a(xm), a(st["x2"]), a(st["x3"]), a(st["u_prev"]), a(st["u_prev2"]))
        V_abs = sum(abs(float(r)) * zj for r, zj in zip(ref.R[0], z))
        F_abs = sum(abs(float(r)) * zj for r, zj in zip(ref.R[1], z))
        fh = a(st["x2"]) * abs(c.inv_g0) + a(st["psi"])
        fh_abs = fh + abs(c.gamma_f) * (F_abs + fh)
        g = abs(gains.g)
        w_v = (abs(c.lambda_v) * (1 + abs(p22)) + abs(c.lambda_a) * abs(p12)) / g + abs(c.lambda_v) * abs(c.c_s) / c.phi
        w_f = (abs(c.lambda_v * g2) + abs(c.lambda_a * g1)) / g
        vd_abs = (a(dcp) + a(dc)) / design.T
        s_terms = abs(c.lambda_v) * (V_abs + vd_abs) + abs(c.lambda_p) * a(e) + a(st["iota"]) + abs(c.lambda_i) * a(e)
        s0_terms = (abs(c.lambda_v) * (abs(p21) * a(xm) + abs(p22) * V_abs + abs(g2) * fh_abs + vd_abs)
                    + abs(c.lambda_a) * (abs(p11) * a(xm) + abs(p12) * V_abs + abs(g1) * fh_abs + a(xr))
                    + a(st["iota"]) + abs(c.lambda_a) * (a(jump) + a(dc)))
        mag = (w_v * V_abs + w_f * fh_abs + (1 + w_f) * a(xm) * abs(c.inv_g0) + s0_terms / g
               + s_terms * (1 / g + abs(c.c_s) / c.phi) + abs(c.c_s) + a(st["u_prev"]) + a(st["psi"]))
    clamp = uf * max(abs(lim.u_min), abs(lim.u_max)) + limit_offset(lim.u_min, lim.u_max)
    bound = 2.0 * (E_un + clamp + 64 * u64 * mag)
    return u_law, np.where(held, 0.0, bound)
