"""Backward-Euler discretisation (eqs. 3-6) and the control-law coefficients it implies.

Stage two of the pipeline. Pure functions of a :class:`~dsmc_codegen.model.Design`.
"""

from __future__ import annotations

from dataclasses import dataclass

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
    return LawCoefficients(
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
