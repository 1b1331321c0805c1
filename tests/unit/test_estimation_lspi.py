"""LSPI regression (model.md §5, §9): f = θ·φ, the θ-free z filter, the 1/(s+λ) filter."""

import dataclasses
import math

import numpy as np
import pytest

from coopest import config
from coopest.estimation import lspi
from coopest.physics import lugre, wheel
from coopest.physics.wheel import GRAVITY

H = 1e-3


def constants(overrides=()):
    exp = config.load(None, list(overrides))
    return exp, lugre.TyreConstants.of(exp.tyre), lspi.LspiConstants.of(exp.estimator, exp.tyre, H)


@pytest.mark.parametrize("kappa", [0.0, 4.7])
def test_regression_is_exactly_linear_in_theta_on_the_lugre_state(kappa):
    # with ẑ = z and μ from LuGre, f = θ·φ holds identically (|vr| in φ, model.md §9)
    exp, _, k = constants([f"tyre.kappa={kappa}"])
    p = exp.tyre
    rng = np.random.default_rng(0)
    z, vr = rng.uniform(-0.02, 0.02, 200), rng.uniform(-5, 5, 200)
    r_omega, theta = rng.uniform(0, 40, 200), rng.uniform(0.8, 20, 200)
    mu = lugre.friction(z, vr, theta, p, r_omega)
    f, phi, sensitivity = lspi.regression(z, mu, vr, r_omega, p, k)
    np.testing.assert_allclose(f, theta * phi, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(phi, sensitivity * np.abs(vr), rtol=1e-12)
    if kappa:  # leaving the plant's κ term out of the model breaks the identity
        _, _, unmodelled = constants([f"tyre.kappa={kappa}", "estimator.kappa_in_model=false"])
        f_wrong, _, _ = lspi.regression(z, mu, vr, r_omega, p, unmodelled)
        np.testing.assert_allclose(f_wrong - f, p.sigma1 * kappa * r_omega * z, rtol=1e-9)


def test_theta_free_filter_recovers_the_bristle_state_of_a_braking_wheel():
    exp, p, k = constants()
    w = wheel.WheelConstants.of(exp.wheel, exp.tyre, exp.road.brake_margin)
    theta, a, v0 = 3.0, -0.9 * 0.3 * GRAVITY, 25.0
    z = vr = zhat = 0.0
    ratios = []
    for step in range(1500):
        v = wheel.chassis_speed(v0, a, step * H)
        v_next = wheel.chassis_speed(v0, a, (step + 1) * H)
        c, dc = lugre.relaxation(vr, vr + v, theta, p)
        t_e = wheel.pe_torque((step + 1) * H, exp.wheel)
        z, vr = wheel.wheel_step(z, vr, c, dc, v_next, a, t_e, H, p, w)
        mu = lugre.friction(z, vr, theta, p, vr + v_next)
        zhat = lspi.zfilter_step(zhat, mu, vr, p, k)
        f, phi, _ = lspi.regression(zhat, mu, vr, vr + v_next, p, k)
        if step > 300 and abs(phi) > 1e-3:
            ratios.append(f / phi)
    assert zhat == pytest.approx(z, rel=2e-3)
    assert np.median(ratios) == pytest.approx(theta, rel=0.01)


@pytest.mark.parametrize("vr", [0.0, -2.0])
def test_zfilter_is_the_exact_discretisation_of_its_ode(vr):
    # constant input u = μ − σ2·vr: ẑ(t) = u/σ0·(1 − exp(−σ0·t/σ1))
    _, p, k = constants()
    zhat, mu = 0.0, 0.3
    for _ in range(50):
        zhat = lspi.zfilter_step(zhat, mu, vr, p, k)
    u = mu - p.sigma2 * vr
    assert zhat == pytest.approx(
        u / p.sigma0 * -math.expm1(-p.sigma0 * 50 * H / p.sigma1), rel=1e-12
    )


@pytest.mark.parametrize("lam", [0.5, 5.0])
def test_lowpass_filter_is_exact_and_off_at_lambda_zero(lam):
    _, _, k = constants([f"estimator.filter_lambda={lam}"])
    y = 0.0
    for _ in range(300):
        y = lspi.lowpass(y, 1.0, k)
    assert y == pytest.approx(-math.expm1(-lam * 300 * H) / lam, rel=1e-12)
    _, _, off = constants()
    assert lspi.lowpass(123.0, 0.25, off) == 0.25


def test_constants_follow_the_config():
    exp, _, k = constants(["estimator.filter_lambda=2", "tyre.kappa=3"])
    assert k.kappa_model == 3.0 and k.lowpass_decay == pytest.approx(math.exp(-2e-3))
    tyre = dataclasses.replace(exp.tyre, kappa=3.0)
    est = dataclasses.replace(exp.estimator, kappa_in_model=False)
    assert lspi.LspiConstants.of(est, tyre, H).kappa_model == 0.0


def test_slip_sensitivity_is_the_derivative_of_phi_in_the_slip_magnitude():
    # φ = s·|vr| with s independent of the sign of vr: a slip error moves φ by s·Δ|vr| + the
    # (small) change of g(vr); the estimator's noise model uses s (model.md §11)
    _, p, k = constants()
    zhat, vr = 2.5e-3, np.array([-0.02, -0.005, 0.005, 0.02])
    s = lspi.slip_sensitivity(zhat, vr, p)
    np.testing.assert_allclose(s, p.sigma0 * p.sigma1 * zhat / lugre.stribeck(vr, p))
    _, phi, _ = lspi.regression(zhat, 0.0, vr, 0.0, p, k)
    _, phi_moved, _ = lspi.regression(zhat, 0.0, vr * (1 + 1e-6), 0.0, p, k)
    np.testing.assert_allclose((phi_moved - phi) / (np.abs(vr) * 1e-6), s, rtol=0.02)


@pytest.mark.parametrize("lam", [0.0, 5.0])
def test_filter_noise_factors_are_those_of_its_impulse_response(lam):
    # ρ = Σ h_j² (variance of filtered white noise per unit variance), dc gain = Σ h_j
    _, _, k = constants([f"estimator.filter_lambda={lam}"])
    impulse, y = [], lspi.lowpass(0.0, 1.0, k)
    for _ in range(20_000):
        impulse.append(y)
        y = lspi.lowpass(y, 0.0, k)
    impulse = np.array(impulse)
    assert k.white_gain == pytest.approx(np.sum(impulse**2), rel=1e-9)
    assert k.dc_gain == pytest.approx(np.sum(impulse), rel=1e-6)
