"""How far a float C step of the DSMC may be from the float64 reference, per step."""

from __future__ import annotations

import numpy as np

from ...design.discretise import law_coefficients
from ...design.model import Design
from .reference import FloatTrace


def float_error_bound(design: Design, unit_roundoff: float, vs, trace: FloatTrace) -> np.ndarray:
    """Per-step bound on |u_C - u_ref| for a float C step against the float64 reference.

    A running first-order analysis (Wilkinson) with unit roundoff u_f of the C's float:
    every rounded operation contributes u_f times the magnitude of its result, each
    coefficient is off by u_f relative, and errors carried by the states (eps, u_prev)
    accumulate; sat() is 1/phi-Lipschitz and bounded by 1, the clamp is 1-Lipschitz, so
    the output error of step k is at most the sum of the per-step terms up to k. The
    reference's own error is gamma_12 (float64) times the sum of the magnitudes of the
    terms of eq. (20) before they cancel. The result is doubled to cover the neglected
    second-order terms.
    """
    uf, u64 = unit_roundoff, 2.0**-53
    g = design.gains
    c = law_coefficients(design)
    xm, xr = np.asarray(vs.x_meas, float), np.asarray(vs.x_ref, float)
    x2 = np.concatenate(([vs.x0], xm[:-1]))
    x3 = np.concatenate(([vs.x0, vs.x0], xm[:-2]))[: len(xm)]
    e, eps = np.asarray(trace.e), np.asarray(trace.eps)
    u = np.asarray(trace.u)
    u_prev = np.concatenate(([vs.u0], u[:-1]))
    d_e = uf * np.abs(e)
    d_eps = np.cumsum(d_e + uf * np.abs(eps))
    d_s = g.lambda_p * d_e + g.lambda_i * d_eps + 3 * uf * (g.lambda_p * np.abs(e) + g.lambda_i * np.abs(eps))
    d_sw = np.minimum(d_s / g.phi + 3 * uf, 2.0)
    diffs = (xr - xm, x2 - xm, x3 - x2)
    terms = [abs(c.c_e) * np.abs(e)] + [abs(k) * np.abs(d) for k, d in zip((c.c_d, c.c_b, c.c_m), diffs)]
    terms.append(np.full(len(xm), abs(c.c_s)))
    d_inc = (abs(c.c_e) * d_e + sum(abs(k) * uf * np.abs(d) for k, d in zip((c.c_d, c.c_b, c.c_m), diffs))
             + abs(c.c_s) * d_sw + 2 * uf * sum(terms) + 6 * uf * (np.abs(u_prev) + sum(terms)))
    d_ref = 12 * u64 * np.asarray(trace.literal_magnitude)
    return 2.0 * np.cumsum(d_inc + d_ref)
