"""LuGre lumped tyre friction model with road factor θ (paper eqs. 8–10, model.md §4).

Sign convention: slip velocity vr = r·ω − v [m/s], vr < 0 when braking; μ is the normalised
longitudinal tyre force F_x / F_n [-], negative when braking.

    g(vr)  = μc + (μs − μc)·exp(−|vr/vs|^a)                       (paper eq. 10)
    dz/dt  = vr − σ0·θ·|vr|·z / g(vr) − κ·r·|ω|·z                 (paper eq. 8, + κ term)
    μ      = σ0·z + σ1·dz/dt + σ2·vr                              (paper eq. 9)

The functions are plain numpy on scalars or arrays (broadcasting). They take the tyre
parameters as any object with the field names of :class:`coopest.config.TyreConfig`
(``TyreConfig`` itself, or :class:`TyreConstants`); those marked ``@jitable`` are also
compiled by numba into the on-board kernel (coopest.onboard), so the kernel runs the very
formulas tested here.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from coopest.physics.numeric import exp_neg, jitable, power, sqrt

if TYPE_CHECKING:
    from coopest.config import TyreConfig


class TyreConstants(NamedTuple):
    """:class:`~coopest.config.TyreConfig` as a tuple that numba kernels accept (same names)."""

    sigma0: float
    sigma1: float
    sigma2: float
    mu_c: float
    mu_s: float
    v_s: float
    stribeck_exponent: float
    kappa: float

    @classmethod
    def of(cls, tyre: TyreConfig) -> TyreConstants:
        return cls(*(float(getattr(tyre, name)) for name in cls._fields))


# The parameter set of Canudas de Wit & Tsiotras (1999): the defaults of `[tyre]`.
DEFAULT_TYRE = TyreConstants(
    sigma0=40.0,  # [1/m]
    sigma1=4.9487,  # [s/m]
    sigma2=0.0018,  # [s/m]
    mu_c=0.5,
    mu_s=0.9,
    v_s=12.5,  # [m/s]
    stribeck_exponent=0.5,
    kappa=0.0,  # [1/m]
)


@jitable
def with_square_root_stribeck(p):
    """`p` with the Stribeck exponent a literal 0.5: compiled code then folds the
    exponent test in :func:`stribeck` away and uses √ (for p.stribeck_exponent == 0.5)."""
    return TyreConstants(p.sigma0, p.sigma1, p.sigma2, p.mu_c, p.mu_s, p.v_s, 0.5, p.kappa)


@jitable
def stribeck(vr, p):
    """g(vr) = μc + (μs − μc)·exp(−|vr/vs|^a) [-], paper eq. 10."""
    return _stribeck_and_slope(vr, p)[0]


@jitable
def _stribeck_and_slope(vr, p):
    """g(vr) and |vr|·dg/d|vr| = −a·|vr/vs|^a·(μs − μc)·exp(−|vr/vs|^a) (finite at vr = 0)."""
    x = np.abs(vr) / p.v_s
    a = p.stribeck_exponent
    s = sqrt(x) if a == 0.5 else power(x, a)
    decay = (p.mu_s - p.mu_c) * exp_neg(s)
    return p.mu_c + decay, -a * s * decay


@jitable
def relaxation(vr, r_omega, theta, p):
    """Bristle relaxation rate c [1/s] and its slope dc/dvr [1/m]: dz/dt = vr − c·z with

        c = θ·σ0·|vr|/g(vr) + κ·|r·ω|

    `r_omega` is the wheel's circumferential speed r·ω = vr + v [m/s] (it enters through κ);
    the slope is taken at constant chassis speed v.
    """
    g, slope = _stribeck_and_slope(vr, p)
    inv_g = 1.0 / g
    stiffness = theta * p.sigma0
    c = stiffness * np.abs(vr) * inv_g + p.kappa * np.abs(r_omega)
    dc = np.sign(vr) * stiffness * inv_g * (1.0 - slope * inv_g) + p.kappa * np.sign(r_omega)
    return c, dc


def relaxation_rate(vr, r_omega, theta, p):
    """c = θ·σ0·|vr|/g(vr) + κ·|r·ω| [1/s] (see :func:`relaxation`)."""
    return relaxation(vr, r_omega, theta, p)[0]


def z_rate(z, vr, theta, p, r_omega=0.0):
    """dz/dt [m/s], paper eq. 8 (with the averaged-lumped κ term when p.kappa > 0)."""
    return vr - relaxation_rate(vr, r_omega, theta, p) * z


def friction(z, vr, theta, p, r_omega=0.0):
    """μ = σ0·z + σ1·dz/dt + σ2·vr [-], paper eq. 9."""
    return p.sigma0 * z + p.sigma1 * z_rate(z, vr, theta, p, r_omega) + p.sigma2 * vr


def z_step(z, vr, theta, h, p, r_omega=0.0):
    """One semi-implicit step of the bristle state [m] (model.md §4).

    z⁺ = (z + h·vr) / (1 + h·c), c = θ·σ0·|vr|/g(vr) + κ·r·|ω| at the given slip (a locked
    wheel: vr held): implicit in z, so it is stable for any h·c (explicit Euler diverges for
    h·c > 2, which a locked wheel on ice reaches at h = 1 ms).
    """
    return (z + h * vr) / (1.0 + h * relaxation_rate(vr, r_omega, theta, p))


def lugre_steady_state(vr, theta, params: TyreConstants | TyreConfig | None = None) -> np.ndarray:
    """Steady-state friction μ_ss = sgn(vr)·g(vr)/θ + σ2·vr [-] at constant slip vr [m/s].

    From dz/dt = 0 without the κ term (model.md §4). Its magnitude tends to the peak
    μs/θ as vr → 0, so θ = μs/μ_max. `params`: tyre parameters (None = DEFAULT_TYRE).
    """
    p = DEFAULT_TYRE if params is None else params
    vr = np.asarray(vr, dtype=float)
    return np.sign(vr) * stribeck(vr, p) / np.asarray(theta, dtype=float) + p.sigma2 * vr


def slip_at_friction_fraction(
    fraction: float, params: TyreConstants | TyreConfig | None = None
) -> float:
    """The slip |vr| [m/s] where the steady-state friction falls to `fraction`·μs/θ (any θ).

    Inverse of g(vr) = fraction·μs, neglecting σ2·vr; inf when the curve never falls that low
    (fraction·μs ≤ μc), 0 for fraction ≥ 1.
    """
    p = DEFAULT_TYRE if params is None else params
    target = fraction * p.mu_s
    if target >= p.mu_s:
        return 0.0
    if target <= p.mu_c:
        return float("inf")
    s = -math.log((target - p.mu_c) / (p.mu_s - p.mu_c))
    return float(p.v_s * s ** (1.0 / p.stribeck_exponent))
