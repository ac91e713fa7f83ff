"""The float64 PID law against the float C's arithmetic, one step at a time.

The C's float step is proved bit for bit against its emulation (``emulate.py``); this
checks that the emulation computes the law of
:class:`~dsmc_codegen.controllers.pid.reference.PidReference`: before every step the law
is put in the emulated state, both take the step, and the outputs must agree within a
bound derived for that one step, so it never grows with the run.
"""

from __future__ import annotations

import numpy as np

from ...design.model import Design
from ...fixed.floats import limit_offset
from .reference import PidReference


def law_check(design: Design, unit_roundoff: float, x_meas, x_ref, before: dict) -> tuple[np.ndarray, np.ndarray]:
    """(u of the float64 PID law from each state in ``before``, the bound on |u_C - u_law|
    for that step). ``before[field][k]`` is the C's state before step k (C field names).

    One step of first-order (Wilkinson) analysis from the same state, with the unit
    roundoffs uf of the C's float and u64 of the law, w = uf + u64:

    * e = xd_prev - x_meas: |de_e| <= w|e|, and its sign is exact in both (a rounded
      difference has the sign of the exact one); de = e - e_prev adds w|de|;
    * every coefficient literal is off by uf relative; each product and sum rounds once,
      so pd and Kp e + Kd de + Ki' S are off by the propagated input errors plus
      5 w (Kp|e| + Kd|de| + Ki'|S|);
    * the branch: when the law's u_held lies within 2 d(u_held) + uf |limit| of the limit
      it tests (and e points beyond it) the C may decide the other way, so the sums may
      differ by e there (this covers both outcomes); otherwise S + e adds d_e + w|S|;
    * the clamp is 1-Lipschitz; its limit literal (a binary32 inside the limit) adds
      uf |limit| and its offset from the limit when either side clamps.

    Doubled to cover the neglected second-order terms. A step with a non-finite input
    returns u_prev in both: bound 0.
    """
    uf, u64 = unit_roundoff, 2.0**-53
    w = uf + u64
    ref = PidReference(design)
    kp, ki, kd = abs(ref.kp), abs(ref.ki_s), abs(ref.kd_s)
    lim = design.limits
    offset = limit_offset(lim.u_min, lim.u_max)  # the C's limits: binary32 values inside these
    n = len(x_meas)
    xs = (np.asarray(x_meas, float).tolist(), np.asarray(x_ref, float).tolist())
    out_u, bound = np.empty(n), np.empty(n)
    for j, (a, b) in enumerate(zip(*xs)):
        st = ref.state
        st.integral, st.e_prev, st.xd_prev, st.u_prev = (float(before[k][j]) for k in
                                                         ("integral", "e_prev", "xd_prev", "u_prev"))
        if not (np.isfinite(a) and np.isfinite(b)):  # both hold: u = u_prev exactly, the state as it was
            out_u[j], bound[j] = ref.step(a, b), 0.0
            continue
        s_old, e_prev = st.integral, st.e_prev
        out_u[j] = ref.step(a, b)
        e = st.e_prev
        de = e - e_prev
        pd = ref.kp * e + ref.kd_s * de
        u_held, u_raw = pd + ref.ki_s * s_old, pd + ref.ki_s * st.integral
        d_e = w * abs(e)
        d_pd = kp * d_e + kd * (d_e + w * abs(de)) + 5 * w * (kp * abs(e) + kd * abs(de))
        d_uh = d_pd + 5 * w * ki * abs(s_old)
        window = 2 * d_uh
        ambiguous = ((e > 0 and abs(u_held - lim.u_max) <= window + uf * abs(lim.u_max))
                     or (e < 0 and abs(u_held - lim.u_min) <= window + uf * abs(lim.u_min)))
        if ambiguous:
            d_s = abs(e) + d_e + w * (abs(s_old) + abs(st.integral) + abs(e))
        elif st.integral != s_old:
            d_s = d_e + w * abs(st.integral)
        else:
            d_s = 0.0
        d_u = d_pd + ki * d_s + 5 * w * ki * abs(st.integral)
        near = u_raw >= lim.u_max - d_u or u_raw <= lim.u_min + d_u
        bound[j] = 2.0 * (d_u + (uf * max(abs(lim.u_max), abs(lim.u_min)) + offset if near else 0.0))
    return out_u, bound
