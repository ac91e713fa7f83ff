"""Probe vectors built from the fixed-point PID plan: the conditional integration at its
threshold, exactly.

Whether the sum takes e depends on ``acc >= U_MAX_ACC`` (e > 0) and ``acc <= U_MIN_ACC``
(e < 0); ordinary vectors almost never land on the bound itself, so a bound one LSB off
would go unseen. Each probe is an init whose preset, with the first step's error, puts
the accumulator exactly on a bound or one LSB beside it, found with the integer
reference by bisection (the terms are monotone in the error and in u0).
"""

from __future__ import annotations

import functools

import numpy as np

from .fixed import PidFixedPlan, PidFixedReference


def _bisect_exact(f, target: int, lo: int, hi: int) -> int | None:
    """An integer v in [lo, hi] with f(v) == target, for f nondecreasing, or None."""
    if f(lo) > target or f(hi) < target:
        return None
    while lo < hi:
        mid = (lo + hi) // 2
        if f(mid) < target:
            lo = mid + 1
        else:
            hi = mid
    return lo if f(lo) == target else None


@functools.lru_cache(maxsize=64)  # a search: the same plan is proved many times in one session
def threshold_probes(plan: PidFixedPlan, span: int = 320) -> tuple[tuple[int, int, tuple[tuple[int, int], ...]], ...]:
    """``[(x0, u0, [(x_meas, x_ref), ...]), ...]`` in words: init(x0, u0), a step whose error
    e1 the sum takes, then a step whose accumulator before the sum takes e2 is exactly
    U_MAX_ACC - 1 or U_MAX_ACC (e2 > 0), U_MIN_ACC or U_MIN_ACC + 1 (e2 < 0).

    With K_I at shift 0 the accumulator is P(e2) + D(e2 - e1) + M_I (S0 + e1), so a pair
    (e1, e2) gives an integer preset S0 when the rest is a multiple of M_I, and a u0 when
    init's preset reaches S0 (bisection). Other plans get no probe (none is needed where
    I(S) is not linear: there the search would be a different one)."""
    if plan.ki is None or plan.ki.shift != 0 or plan.ki.mantissa <= 0:
        return ()
    ref = PidFixedReference(plan)
    lanes = ref.over_lanes()  # every e1 of one e2 at once (a scalar search took 0.2 s a plan)
    f, fmt, m_i = ref._f, plan.fmt, plan.ki.mantissa
    mags = np.arange(1, span, dtype=np.int64)

    def preset(u0: int) -> int:
        return f["clamp"](ref._term(f["mul_s"], u0, plan.kinv), -plan.s_max, plan.s_max)

    def term(v: int, q) -> int:
        return ref._term(f["mul_e"], v, q)

    out = []
    for target, sign in ((plan.u_max_acc - 1, 1), (plan.u_max_acc, 1), (plan.u_min_acc, -1), (plan.u_min_acc + 1, -1)):
        found = None
        for mag2 in range(1, span):
            e2 = sign * mag2
            e1s = -sign * mags  # away from the limit: the first step is never held
            head = target - term(e2, plan.kp)
            d_terms = np.asarray(lanes._term(lanes._f["mul_e"], e2 - e1s, plan.kd), dtype=np.int64) + 0 * e1s
            lanes.ops.check()
            if abs(head) + int(np.abs(d_terms).max()) + abs(m_i) * span >= 2**63:  # beyond int64: exact ints
                d_terms, e1s = d_terms.astype(object), e1s.astype(object)
            rests = head - d_terms - m_i * e1s
            for j in np.flatnonzero(rests % m_i == 0):  # in the order of |e1|, as one at a time
                e1, rest = int(e1s[j]), int(rests[j])
                s0 = rest // m_i
                u0 = _bisect_exact(preset, s0, fmt.min_int, fmt.max_int)
                if u0 is not None and fmt.min_int <= -e1 <= fmt.max_int and fmt.min_int <= -e2 <= fmt.max_int:
                    found = (0, u0, ((-e1, 0), (-e2, 0)))
                    break
            if found:
                break
        if found:
            out.append(found)
    return tuple(out)
