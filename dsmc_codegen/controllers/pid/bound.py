"""How far a float C step of the PID may be from its float64 reference, per step.

The float64 law is :class:`~dsmc_codegen.controllers.pid.reference.PidReference` (what the
C implements); :func:`run_pid_traced` records the intermediates the bound needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...design.model import Design
from .reference import PidReference


@dataclass(frozen=True)
class PidTrace:
    """The float64 reference's intermediates, per step."""

    u: np.ndarray  # output, clamped
    e: np.ndarray
    de: np.ndarray  # e - e_prev
    s_old: np.ndarray  # integral before the step
    s_new: np.ndarray  # integral after it
    u_held: np.ndarray  # output without e in the sum (before the clamp)
    u_raw: np.ndarray  # output before the clamp


def run_pid_traced(design: Design, x_meas, x_ref, x0: float, u0: float) -> PidTrace:
    ref = PidReference(design)
    ref.init(x0, u0)
    n = len(x_meas)
    cols = {k: np.empty(n) for k in ("u", "e", "de", "s_old", "s_new", "u_held", "u_raw")}
    st = ref.state
    for j, (a, b) in enumerate(zip(np.asarray(x_meas, float).tolist(), np.asarray(x_ref, float).tolist())):
        s_old, e_prev = st.integral, st.e_prev
        cols["u"][j] = ref.step(a, b)
        e = st.e_prev
        pd = ref.kp * e + ref.kd_s * (e - e_prev)
        cols["e"][j], cols["de"][j], cols["s_old"][j], cols["s_new"][j] = e, e - e_prev, s_old, st.integral
        cols["u_held"][j] = pd + ref.ki_s * s_old
        cols["u_raw"][j] = pd + ref.ki_s * st.integral
    return PidTrace(**cols)


def pid_float_error_bound(design: Design, unit_roundoff: float, vs, tr: PidTrace) -> np.ndarray:
    """Per-step bound on |u_C - u_ref| for a float PID step against the float64 reference.

    Running first-order (Wilkinson) analysis with the unit roundoffs uf of the C format and
    u64 of the reference (both compute from the same inputs, the ones the C saw), w = uf + u64:

    * e = xd_prev - x_meas: |de_e| <= w|e|, and its sign is exact in both (a rounded
      difference of two floats has the sign of the exact one); e_prev carries the previous
      step's error, de = e - e_prev adds w|de|;
    * every coefficient literal is off by uf relative; each product and sum rounds once, so
      pd and the output of Kp e + Kd de + Ki' S are off by the propagated input errors plus
      5 w (Kp|e| + Kd|de| + Ki'|S|);
    * the integral S carries its own error dS: +dE + w|S| whenever e is taken;
    * the branch: when the reference's u_held lies within 2 d(u_held) + uf |limit| of the
      limit it tests (and e points beyond it) the C may decide the other way, so the
      integrals may differ by e: dS grows by |e| + dE there (this covers both outcomes);
    * init: S0 = u0 / Ki' is off by 2 w |S0|;
    * the clamp is 1-Lipschitz; its limit literal adds uf |limit| when either side clamps.

    The result is doubled to cover the neglected second-order terms.
    """
    uf, u64 = unit_roundoff, 2.0**-53
    w = uf + u64
    ref = PidReference(design)
    kp, ki, kd = abs(ref.kp), abs(ref.ki_s), abs(ref.kd_s)
    lim = design.limits
    n = len(tr.u)
    e, de, s_old, s_new = (np.abs(a) for a in (tr.e, tr.de, tr.s_old, tr.s_new))
    d_e = w * e
    d_ep = np.concatenate(([0.0], d_e[:-1]))
    d_de = d_e + d_ep + w * de
    d_pd = kp * d_e + kd * d_de + 5 * w * (kp * e + kd * de)
    s0 = float(s_old[0]) if n else 0.0
    d_s = 2 * w * s0  # integral error before step 0
    sign_e = np.sign(tr.e)
    uh, ur = tr.u_held.tolist(), tr.u_raw.tolist()
    taken = (tr.s_new != tr.s_old).tolist()
    out = np.empty(n)
    for j in range(n):
        d_uh = d_pd[j] + ki * d_s + 5 * w * ki * s_old[j]
        window = 2 * d_uh
        ambiguous = ((sign_e[j] > 0 and abs(uh[j] - lim.u_max) <= window + uf * abs(lim.u_max))
                     or (sign_e[j] < 0 and abs(uh[j] - lim.u_min) <= window + uf * abs(lim.u_min)))
        if ambiguous:
            d_s = d_s + e[j] + d_e[j] + w * (s_old[j] + s_new[j] + e[j])
        elif taken[j]:
            d_s = d_s + d_e[j] + w * s_new[j]
        d_u = d_pd[j] + ki * d_s + 5 * w * ki * s_new[j]
        near = ur[j] >= lim.u_max - d_u or ur[j] <= lim.u_min + d_u
        out[j] = d_u + (uf * max(abs(lim.u_max), abs(lim.u_min)) if near else 0.0)
    return 2.0 * out
