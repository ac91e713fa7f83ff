"""Backward-Euler discretisation (eqs. 3-6) and the control-law coefficients it implies.

Stage two of the pipeline. Pure functions of a :class:`~dsmc_codegen.model.Design`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ..errors import DsmcError
from .model import Design


@dataclass(frozen=True)
class DiscreteModel:
    """mbar x_k-2 + bbar x_k-1 + kbar x_k = dbar u_k + p_k   (eq. 5, um and V)."""

    mbar: float
    bbar: float
    kbar: float
    dbar: float


@dataclass(frozen=True)
class LawCoefficients:
    """The control law (20) regrouped into the well-conditioned form of docs/law.md section 4:

        u = u_prev + c_e e + c_d (xd - x1) - c_b (x2 - x1) - c_m (x3 - x2) - c_s sat(s)

    Units: c_e, c_d, c_b, c_m in V/um; c_s in V; inv_phi in 1/um. c_i = c_d - c_e is
    the gain of the alternative grouping c_d (xd - xd_prev) - c_i e.
    """

    c_e: float
    c_d: float
    c_b: float
    c_m: float
    c_s: float
    c_i: float
    inv_phi: float


def discretise(design: Design) -> DiscreteModel:
    """Eq. (6): mbar = 1/T^2, bbar = -2/T^2 - b/T, kbar = k + b/T + 1/T^2, dbar = d."""
    T = design.T
    p = design.plant
    kbar = p.k + p.b / T + 1.0 / T**2
    if kbar == 0.0:
        raise DsmcError(f"plant.k: the discrete stiffness kbar = k + b/T + 1/T^2 is zero; got k={p.k:g}, "
                        f"b={p.b:g}, T={T:g}; expected kbar != 0. hint: change T")
    return DiscreteModel(mbar=1.0 / T**2, bbar=-2.0 / T**2 - p.b / T, kbar=kbar, dbar=p.d)


def law_coefficients(design: Design, dm: DiscreteModel | None = None) -> LawCoefficients:
    dm = dm or discretise(design)
    g = design.gains
    c_d = dm.kbar / dm.dbar
    c_e = dm.kbar * g.lambda_p / (g.lambda_a * dm.dbar)
    c = LawCoefficients(
        c_e=c_e,
        c_d=c_d,
        c_b=dm.bbar / dm.dbar,
        c_m=dm.mbar / dm.dbar,
        c_s=g.lambda_s / dm.dbar,
        # Computed directly, not as c_d - c_e, to keep its relative precision when
        # lambda_i << lambda_p (DSMC #1: c_i is 1/31 of c_d).
        c_i=dm.kbar * g.lambda_i / (g.lambda_a * dm.dbar),
        inv_phi=1.0 / g.phi,
    )
    _check_coefficients(design, c)
    return c


# The coefficients that are never zero for a valid design (kbar != 0, mbar = 1/T^2 > 0, phi > 0);
# the others are zero exactly when their gain is (c_e: lambda_p, c_i: lambda_i, c_s: lambda_s) or
# when bbar = -2/T^2 - b/T is (c_b), which the law carries as a zero term.
_NONZERO = ("c_d", "c_m", "inv_phi")


def _check_coefficients(design: Design, c: LawCoefficients) -> None:
    """Every coefficient finite, and nonzero where the law divides by or needs it, before any
    stage uses it: the model's ranges keep them so, this says so where they do not."""
    p = design.plant
    given = f"b={p.b:g}, k={p.k:g}, d={p.d:g}, T={design.T:g}"
    for f in fields(c):
        v = getattr(c, f.name)
        if not math.isfinite(v):
            raise DsmcError(f"plant: the law's coefficient {f.name} is not finite; got {v!r} from {given}; "
                            "expected a finite coefficient. hint: change T or the plant")
        if v == 0.0 and f.name in _NONZERO:
            raise DsmcError(f"plant: the law's coefficient {f.name} underflows to zero; got 0 from {given}; "
                            "expected a nonzero coefficient. hint: change T or the plant")


def eps_max(design: Design, x_top: float | None = None) -> float:
    """The anti-windup bound of eps, in um, that every format clamps eps_k-1 to (docs/law.md,
    DSMC-SPEC "Anti-windup"): eps_max = (phi + lambda_p e_max) / lambda_i with e_max = 2 x_top,
    the largest error two positions of magnitude at most ``x_top`` make (default x_fullscale;
    a fixed-point plan passes what its input word carries, 2^m x_fullscale for Qm.n).

    Beyond it |s| = |lambda_p e + lambda_i eps| > phi for every such e, so sat(s/phi) is
    saturated and the clamp changes nothing while it holds; it only stops eps from winding
    up. With lambda_i = 0, eps never enters the law and is held at 0 (the bound is 0)."""
    g = design.gains
    if g.lambda_i == 0.0:
        return 0.0
    x = design.scaling.x_fullscale if x_top is None else x_top
    return (g.phi + g.lambda_p * 2 * x) / g.lambda_i


def qsd_width(design: Design, dm: DiscreteModel | None = None, delta_p: float | None = None) -> float:
    """Eq. (26): QSD = lambda_a lambda_s / kbar + (lambda_a / kbar) delta_p, in um.

    delta_p bounds the perturbation estimation error |p~_k| (um, in the units of eq. 5).
    With no bound given only the first, perturbation-free part is returned.
    """
    dm = dm or discretise(design)
    g = design.gains
    dp = design.delta_p if delta_p is None else delta_p
    width = g.lambda_a * g.lambda_s / abs(dm.kbar)
    if dp:
        width += g.lambda_a / abs(dm.kbar) * dp
    return width
