"""Backward-Euler discretisation (eqs. 3-6) and the control-law coefficients it implies, and the
exact zero-order-hold discretisation of the continuous model (2), the plant the law meets.

Stage two of the pipeline. Pure functions of a :class:`~dsmc_codegen.model.Design`.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, fields

import numpy as np

from ..errors import DsmcError
from .model import Design, Plant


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


# ----------------------------------------------------------------------------------------
# Exact discretisation of the linear part (the plant the law meets, not the one it is built on)
# ----------------------------------------------------------------------------------------

def state_matrices(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    """Continuous state space of eq. (2) with state [x, x']: A = [[0, 1], [-k, -b]],
    B = [0, 1] for a unit forcing term (multiply by d for u, by 1 for p)."""
    A = np.array([[0.0, 1.0], [-plant.k, -plant.b]])
    B = np.array([0.0, 1.0])
    return A, B


def expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a degree-18 Taylor polynomial.

    General (any square matrix); used for the augmented [[A, B], [0, 0]] exponential
    where the closed form below does not apply (k = 0) and as a cross-check in tests.
    After scaling ||M/2^s||_1 <= 0.5, so the truncation error of the series is below
    0.5^19 / 19! ~ 1e-23 relative, far under float64 rounding.
    """
    M = np.asarray(M, dtype=float)
    norm = np.linalg.norm(M, 1)
    s = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    X = M / (2.0 ** s)
    E = np.eye(M.shape[0])
    term = np.eye(M.shape[0])
    for i in range(1, 19):
        term = term @ X / i
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def _grows_past_a_double(plant: Plant, T: float) -> DsmcError:
    return DsmcError(f"plant: a mode of the model grows past what a double carries over one period; got "
                     f"b = {plant.b:g} 1/s, k = {plant.k:g} 1/s^2 at T = {T:g} s; expected a plant whose modes "
                     "grow by less than e^700 per sample. hint: a shorter T")


def zoh_matrices(plant: Plant, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation of eq. (2): X_{j+1} = Phi X_j + Gamma f_j for a forcing
    f (um/s^2) held constant over the period; X = [x, x'].

    Phi = exp(A T) in closed form for a 2x2 matrix,
        exp(A T) = e^{tr T/2} [cosh(mu T) I + sinh(mu T)/mu (A - tr/2 I)],
        mu = sqrt(tr^2/4 - det), complex for an underdamped plant,
    and Gamma = A^{-1} (Phi - I) B (A is invertible whenever k != 0; for k = 0 the
    augmented-matrix exponential is used instead).
    """
    A, B = state_matrices(plant)
    tr = -plant.b
    det = plant.k
    mu = cmath.sqrt(tr * tr / 4.0 - det)
    muT = mu * T
    if abs(muT) < 1e-6:
        shc = T * (1.0 + muT * muT / 6.0)  # sinh(mu T)/mu
        ch = 1.0 + muT * muT / 2.0
    else:
        try:
            shc = cmath.sinh(muT) / mu
            ch = cmath.cosh(muT)
        except OverflowError:  # a strongly overdamped plant (b = 1.3e6, T = 4 ms: mu T = 2536)
            shc = ch = None
    if tr * T / 2.0 > 709.0:  # e^{tr T/2} itself overflows: a mode grows (negative damping)
        raise _grows_past_a_double(plant, T)
    g = math.exp(tr * T / 2.0)
    if shc is None:
        # the same exp(A T) from the two poles' own exponentials, e^{(tr/2 +- mu) T}: each is at
        # most 1 for a stable plant (the fast one underflows to 0), where cosh and sinh overflow
        try:
            ep, em = cmath.exp((tr / 2.0 + mu) * T), cmath.exp((tr / 2.0 - mu) * T)
        except OverflowError:  # an unstable mode: it truly grows past a double in one period
            raise _grows_past_a_double(plant, T) from None
        Phi = ((ep + em) / 2.0).real * np.eye(2) + ((ep - em) / (2.0 * mu)).real * (A - tr / 2.0 * np.eye(2))
    else:
        with np.errstate(over="ignore", invalid="ignore"):  # checked just below
            Phi = g * (ch.real * np.eye(2) + shc.real * (A - tr / 2.0 * np.eye(2)))
    if not np.all(np.isfinite(Phi)):  # e^{tr T/2} finite, cosh(mu T) finite, their product not
        raise _grows_past_a_double(plant, T)
    if plant.k != 0.0:
        Gamma = np.linalg.solve(A, (Phi - np.eye(2)) @ B)
    else:
        aug = np.zeros((3, 3))
        aug[:2, :2] = A
        aug[:2, 2] = B
        E = expm(aug * T)
        Phi, Gamma = E[:2, :2], E[:2, 2]
    return Phi, Gamma


def euler_loop_model(design: Design) -> tuple[np.ndarray, np.ndarray]:
    """Model (5) as the loop sees it: X_k = A X_k-1 + B u_k with X_k = [x_k, x_k-1], um and V;
    the call that returns u_k measures x_k-1 = X_k-1[0] (docs/law.md section 3)."""
    dm = discretise(design)
    A = np.array([[-dm.bbar / dm.kbar, -dm.mbar / dm.kbar], [1.0, 0.0]])
    return A, np.array([dm.dbar / dm.kbar, 0.0])


def zoh_loop_model(design: Design) -> tuple[np.ndarray, np.ndarray]:
    """The continuous model (2) under an exact zero-order hold at the design's T, in the same
    form: X_k = A X_k-1 + B u_k with X = [x, x'] at the sample instants; u_k, computed from
    x_k-1 = X_k-1[0], is held over the period that ends at x_k (the one-sample delay of the
    call convention)."""
    Phi, Gamma = zoh_matrices(design.plant, design.T)
    return Phi, Gamma * design.plant.d
