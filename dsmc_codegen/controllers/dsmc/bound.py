"""The float64 law against the float C's arithmetic, one step at a time.

The C's float step is proved bit for bit against its emulation (``emulate.py``); this
checks that the emulation computes the paper's law: before every step the float64 literal
law of eqs. (12)-(14), (20), (29) (``reference.DsmcReference``) is put in the emulated
state, both take the step, and the outputs must agree within a bound derived for that one
step. Resynchronised every step, the bound never grows with the run.
"""

from __future__ import annotations

import numpy as np

from ...design.discretise import eps_max, law_coefficients
from ...design.model import Design
from ...fixed.floats import bound_at_least, limit_offset
from .reference import DsmcReference, DsmcState


def law_check(design: Design, unit_roundoff: float, x_meas, x_ref, before: dict) -> tuple[np.ndarray, np.ndarray]:
    """(u of the float64 law from each state in ``before``, the bound on |u_C - u_law| for
    that step). ``before[field][k]`` is the C's state before step k (C field names).

    One step of first-order (Wilkinson) analysis with unit roundoff u_f of the C's float,
    from the same state: every rounded operation contributes u_f times the magnitude of
    its result, each coefficient literal is off by u_f relative; sat() is 1/phi-Lipschitz
    and bounded by 1 and the clamp is 1-Lipschitz (its literals, binary32 values inside the
    limits, off by their rounding, ``fixed.floats.limit_offset``). The
    law's own error is gamma_12 (float64) times the sum of the magnitudes of the terms of
    eq. (20) before they cancel. Doubled to cover the neglected second-order terms. The
    anti-windup clamp is 1-Lipschitz, its literal (a binary32 at or above eps_max) off by its
    rounding. A step with a non-finite input returns u_prev in both, unchanged: bound 0.
    """
    uf, u64 = unit_roundoff, 2.0**-53
    g, c, lim = design.gains, law_coefficients(design), design.limits
    ref = DsmcReference(design)
    dm, kl = ref.dm, ref.dm.kbar / g.lambda_a
    n = len(x_meas)
    xm, xr = np.asarray(x_meas, float), np.asarray(x_ref, float)
    cols = {k: np.asarray(before[k][:n], float) for k in ("x2", "x3", "xd_prev", "u_prev", "eps")}
    u, e, eps, mag = (np.empty(n) for _ in range(4))
    with np.errstate(invalid="ignore", over="ignore"):  # a non-finite input: masked (held) below
        for j, (a, b) in enumerate(zip(xm.tolist(), xr.tolist())):
            ref.state = DsmcState(*(float(cols[k][j]) for k in ("x2", "x3", "xd_prev", "u_prev", "eps")))
            u[j] = ref.step(a, b)
            st = ref.state
            e[j], eps[j] = a - cols["xd_prev"][j], st.eps
            terms = (kl * st.s, kl * g.lambda_i * st.eps, dm.kbar * b, dm.mbar * cols["x3"][j],
                     (dm.bbar - dm.mbar) * cols["x2"][j], (dm.kbar - dm.bbar) * a)
            mag[j] = sum(abs(t) for t in terms) / abs(dm.dbar) + abs(cols["u_prev"][j]) + g.lambda_s / abs(dm.dbar)
        held = ~(np.isfinite(xm) & np.isfinite(xr))  # both hold: the state as it was, u = u_prev exactly
        e, eps = np.where(held, 0.0, e), np.where(held, 0.0, eps)
        xm, xr = np.where(held, 0.0, xm), np.where(held, 0.0, xr)
        d_e = uf * np.abs(e)
        d_eps = d_e + uf * np.abs(eps) + (float(bound_at_least(eps_max(design), 64)) - eps_max(design))
        d_s = g.lambda_p * d_e + g.lambda_i * d_eps + 3 * uf * (g.lambda_p * np.abs(e) + g.lambda_i * np.abs(eps))
        d_sw = np.minimum(d_s / g.phi + 3 * uf, 2.0)
        diffs = (xr - xm, cols["x2"] - xm, cols["x3"] - cols["x2"])
        terms = [abs(c.c_e) * np.abs(e)] + [abs(k) * np.abs(d) for k, d in zip((c.c_d, c.c_b, c.c_m), diffs)]
        terms.append(np.full(n, abs(c.c_s)))
        d_inc = (abs(c.c_e) * d_e + sum(abs(k) * uf * np.abs(d) for k, d in zip((c.c_d, c.c_b, c.c_m), diffs))
                 + abs(c.c_s) * d_sw + 2 * uf * sum(terms) + 6 * uf * (np.abs(cols["u_prev"]) + sum(terms))
                 + uf * max(abs(lim.u_min), abs(lim.u_max)) + limit_offset(lim.u_min, lim.u_max))
        return u, np.where(held, 0.0, 2.0 * (d_inc + 12 * u64 * mag))
