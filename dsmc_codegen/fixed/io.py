"""Physical values to fixed-point words: the one rule, shared by verification, PIL and
simulation, and written in C as the header's ``P_X_FROM_PHYS`` (render.c_text)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np


def phys_to_q(v: float, scale: float, lo: int, hi: int) -> int:
    """The header's P_X_FROM_PHYS in Python, for one value: saturate (+-inf included), else
    round half away from zero, NaN to 0, in the same double arithmetic as the C macro (``int()`` truncates
    toward zero like the C cast). ``scale`` is LSB per physical unit."""
    y = v * scale
    if y >= hi:
        return hi
    if y > lo:
        return int(y + 0.5) if v >= 0.0 else int(y - 0.5)
    if y <= lo:
        return lo
    return 0  # NaN: every comparison is false (the C macro's last branch, never a cast of NaN)


def x_from_phys(values, fmt, x_fullscale: float) -> np.ndarray:
    """:func:`phys_to_q` over an array of physical values (um, or V with u_fullscale): the
    same double operations, branch by branch, over the whole array (numpy's float64 is the
    same binary64, and ``np.trunc`` truncates as ``int()`` does)."""
    scale = 2.0**fmt.frac_bits / x_fullscale
    lo, hi = fmt.min_int, fmt.max_int
    v = np.asarray(values, dtype=float)
    y = v * scale
    with np.errstate(invalid="ignore"):  # NaN compares false, as in phys_to_q
        inside = (y > lo) & (y < hi)
        rounded = np.trunc(np.where(v >= 0.0, y + 0.5, y - 0.5), where=inside, out=np.zeros_like(y))
        q = np.where(y >= hi, hi, np.where(inside, rounded, np.where(y <= lo, lo, 0)))
    return q.astype(np.int64)


def to_words(design, fmt, vs):
    """A physical vector set (``prove.vectors.VectorSet``) as the fixed-point step sees it:
    the same set with every position and every init value converted to words."""
    sc = design.scaling

    def xw(v: float) -> int:
        return int(x_from_phys([v], fmt, sc.x_fullscale)[0])

    def uw(v: float) -> int:
        return int(x_from_phys([v], fmt, sc.u_fullscale)[0])

    return replace(vs, x_meas=x_from_phys(vs.x_meas, fmt, sc.x_fullscale), x_ref=x_from_phys(vs.x_ref, fmt, sc.x_fullscale),
                   x0=xw(vs.x0), u0=uw(vs.u0), inits=tuple((k, xw(a), uw(b)) for k, a, b in vs.inits))
