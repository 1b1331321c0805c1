"""Quarter-car wheel driven so that its tyre force follows SUMO's acceleration (model.md §4).

    J·dω/dt = T − r·F_n·μ − σ_w·ω,      T = T_track + T_e,      F_n = m·g

SUMO's speed v_sumo(t) = v0 + a_sumo·(t − t0) within a SUMO step, held at 0 once the vehicle
stops, gives the demanded acceleration a (the one that stops it, then 0). The tracking torque
makes the tyre force F_n·μ follow m·a:

    T_track = r·m·a + J·a/r + σ_w·ω                 feed-forward (exact at constant slip)
            + K_F·r·(m·a − F_n·μ)                   feedback on the force error
            − (J/r)·k_s·(vr − clip(vr, ±vr_lim))    slip limiter (ABS-like)

so that the slip velocity vr = r·ω − v obeys, on a chassis that moves at v_sumo,

    dvr/dt = G·(a/g − μ) + (r/J)·(T_e + T_lim),     G = (1 + K_F)·r²·F_n/J.

One consistent plant (model.md §11): the chassis the tyre pushes moves with the tyre force,
dv/dt = F_x/m = g·μ (excitation included), and is re-anchored to SUMO's speed at the start of
every SUMO step; the slip then obeys the same equation with G + g in place of G
(:func:`with_chassis`; :func:`chassis_rates` is the reference of that plant).

The lumped LuGre friction curve falls beyond its peak (μs/θ at vr → 0), so a wheel whose slip
passes the point where the curve has dropped to the demanded friction would lock; the slip
limiter pulls |vr| back to vr_lim, by default the slip where the steady-state curve is at
η·μ_max (η = road.brake_margin), so below that demand the wheel never locks. A brake can lock
the wheel but not turn it backwards: ω ≥ 0.

T_e is the persistent-excitation torque Σ A_i·sin(2π·f_i·t) (paper eq. 35: 8·sin(16πt) +
20·sin(20πt) N·m).

Like :mod:`coopest.physics.lugre`, the functions are numpy on scalars or arrays; those marked
``@jitable`` are compiled into the on-board kernel.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from coopest.physics.lugre import slip_at_friction_fraction, z_rate
from coopest.physics.numeric import c_sin, clip, jitable, where

if TYPE_CHECKING:
    from coopest.config import TyreConfig, WheelConfig

GRAVITY = 9.81  # [m/s²]


class WheelConstants(NamedTuple):
    """Wheel and tracking-controller constants in the form the kernels take."""

    mass: float  # m [kg]
    inertia: float  # J [kg·m²]
    radius: float  # r [m]
    damping: float  # σ_w [N·m·s]
    normal_force: float  # F_n = m·g [N]
    feedback_gain: float  # K_F [-]
    slip_limit: float  # vr_lim [m/s] (inf = no limiter)
    limiter_rate: float  # k_s [1/s]
    force_gain: float  # G = (1 + K_F)·r²·F_n/J [1/s]: dvr/dt per unit friction error

    @classmethod
    def of(cls, wheel: WheelConfig, tyre: TyreConfig, brake_margin: float) -> WheelConstants:
        """From the config; the default slip limit comes from η = `brake_margin` (module doc)."""
        limit = wheel.slip_limit_mps
        if limit is None:
            limit = slip_at_friction_fraction(brake_margin, tyre)
        normal_force = wheel.mass_kg * GRAVITY
        gain = (1.0 + wheel.force_feedback_gain) * wheel.radius_m**2 * normal_force
        return cls(
            mass=wheel.mass_kg,
            inertia=wheel.inertia_kgm2,
            radius=wheel.radius_m,
            damping=wheel.damping_nms,
            normal_force=normal_force,
            feedback_gain=wheel.force_feedback_gain,
            slip_limit=limit,
            limiter_rate=wheel.slip_limiter_rate,
            force_gain=gain / wheel.inertia_kgm2,
        )


def pe_torque(t, wheel: WheelConfig) -> np.ndarray:
    """Persistent-excitation torque T_e(t) = Σ A_i·sin(2π·f_i·t) [N·m] (0 when disabled)."""
    t = np.asarray(t, dtype=float)
    torque = np.zeros_like(t)
    if wheel.pe_enabled:
        for amplitude, freq in zip(wheel.pe_amplitudes_nm, wheel.pe_frequencies_hz, strict=True):
            torque += amplitude * c_sin(2.0 * np.pi * freq * t)
    return torque


@jitable
def chassis_speed(v0, a, tau):
    """SUMO's speed v0 + a·τ [m/s] a time τ [s] into the step, never below standstill."""
    v = v0 + a * tau
    return where(v > 0.0, v, 0.0)


@jitable
def excess_slip(vr, w):
    """vr − clip(vr, −vr_lim, vr_lim) [m/s]: how far the slip is beyond the limiter's band."""
    return vr - clip(vr, -w.slip_limit, w.slip_limit)


def tracking_torque(omega, vr, a, mu, w):
    """T_track [N·m]: feed-forward + force-error feedback + slip limiter (module doc)."""
    feed_forward = w.radius * w.mass * a + w.inertia * a / w.radius + w.damping * omega
    feedback = w.feedback_gain * w.radius * (w.mass * a - w.normal_force * mu)
    limiter = -(w.inertia / w.radius) * w.limiter_rate * excess_slip(vr, w)
    return feed_forward + feedback + limiter


def with_chassis(w: WheelConstants) -> WheelConstants:
    """The constants of :func:`wheel_step` for a chassis that moves with the tyre force:
    dv/dt = g·μ adds g to the slip's gain on the friction error (module doc)."""
    return w._replace(force_gain=w.force_gain + GRAVITY)


def chassis_rates(z, omega, v, a, t_e, theta, p, w):
    """(dz/dt, dω/dt, dv/dt, μ) of the consistent plant: the wheel of :func:`wheel_rates` on a
    chassis with dv/dt = F_n·μ/m = g·μ. The reference the kernel's plant is tested against."""
    dz, domega, mu = wheel_rates(z, omega, v, a, t_e, theta, p, w)
    return dz, domega, GRAVITY * mu, mu


def wheel_rates(z, omega, v, a, t_e, theta, p, w):
    """Right-hand side of the wheel in its original form: (dz/dt [m/s], dω/dt [rad/s²], μ).

    The reference the discrete step is tested against (with a stiff ODE solver).
    """
    vr = w.radius * omega - v
    dz = z_rate(z, vr, theta, p, w.radius * omega)
    mu = p.sigma0 * z + p.sigma1 * dz + p.sigma2 * vr
    torque = tracking_torque(omega, vr, a, mu, w) + t_e
    domega = (torque - w.radius * w.normal_force * mu - w.damping * omega) / w.inertia
    return dz, domega, mu


@jitable
def wheel_step(z, vr, c, dc, v_next, a, t_e, h, p, w):
    """One step h [s] of the bristle state z [m] and slip vr [m/s]; returns (z⁺, vr⁺).

    `c`, `dc` are the relaxation rate and its slope (lugre.relaxation) at the start of the
    step, `a` the chassis acceleration over the step, `t_e` the PE torque at its end.
    Linearly implicit (Rosenbrock) Euler on (z, vr) with the exact Jacobian, the limiter's
    on/off state frozen at the start of the step: L-stable, so it stays stable for the stiff
    tyre (h·r²·F_n·σ1/J ≈ 1.7 at the defaults, at the explicit limit), for any J, and for a
    locked wheel on ice (h·c ≈ 24 at θ = 18). The z update is semi-implicit one of model.md §4
    plus the first-order change of c over the step:

        z⁺ = (z + h·vr⁺ − h·z·dc·Δvr) / (1 + h·c)
    """
    gain = w.force_gain
    limiting = where(np.abs(vr) > w.slip_limit, w.limiter_rate, 0.0)
    z_dot = vr - c * z
    mu = p.sigma0 * z + p.sigma1 * z_dot + p.sigma2 * vr
    vr_dot = (
        gain * (a / GRAVITY - mu) + (w.radius / w.inertia) * t_e - limiting * excess_slip(vr, w)
    )
    dz_dvr = 1.0 - dc * z  # ∂(dz/dt)/∂vr
    dmu_dz = p.sigma0 - p.sigma1 * c
    dmu_dvr = p.sigma1 * dz_dvr + p.sigma2
    # (I − h·Jac)·(Δz, Δvr) = h·(dz/dt, dvr/dt), eliminating Δz:
    m11 = 1.0 + h * c
    m22 = 1.0 + h * (gain * dmu_dvr + limiting)
    det = m11 * m22 + h * h * dz_dvr * gain * dmu_dz
    delta_vr = h * (m11 * vr_dot - h * gain * dmu_dz * z_dot) / det
    delta_vr = where(vr + delta_vr > -v_next, delta_vr, -v_next - vr)  # ω⁺ ≥ 0
    z_next = z + h * (z_dot + dz_dvr * delta_vr) / m11
    return z_next, vr + delta_vr
