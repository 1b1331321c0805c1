"""Least squares in information form (model.md §5, §11): the block update against batch
weighted least squares, errors-in-variables compensation, the information gate, the CUSUM,
the residual scale and the standard deviation, against theory and brute force."""

import math

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopest import config
from coopest.estimation import lspi, rls
from coopest.estimation.rls import RlsBank, RlsConstants
from coopest.physics import sensors
from coopest.physics.wheel import GRAVITY

H = 1e-3


def constants(**changes) -> RlsConstants:
    exp = config.load(None)
    k = lspi.LspiConstants.of(exp.estimator, exp.tyre, H)
    sen = sensors.SensorConstants.of(exp.sensors, H)
    slip = sensors.slip_noise(sen, exp.wheel.radius_m, H)
    base = RlsConstants.of(exp.estimator, exp.tyre, k, slip, exp.sensors.accel_sigma)
    return base._replace(**changes)


UNBOUNDED = constants(
    theta_min=-1e12, theta_max=1e12, p_min=1e-300, p_max=1e300, memory=0.0, info_gate=0.0
)


def run_blocks(theta, p, theta_prior, omega_prior, blocks, forgetting, k):
    """Apply `update` over a sequence of (I, J) blocks, all used, no alarm."""
    for info, cross in blocks:
        theta, p, theta_prior, omega_prior = rls.update(
            theta, p, theta_prior, omega_prior, info, cross, True, False, forgetting, k
        )
    return theta, p, theta_prior, omega_prior


@settings(max_examples=60, deadline=None)
@given(
    blocks=st.lists(st.tuples(st.floats(0.0, 1e3), st.floats(-1e4, 1e4)), min_size=1, max_size=40),
    forgetting=st.floats(0.5, 1.0),
    p0=st.floats(1e-2, 1e3),
    theta0=st.floats(-5.0, 5.0),
)
def test_update_is_batch_least_squares_with_a_forgotten_prior(blocks, forgetting, p0, theta0):
    # argmin ℓ^N·(θ − θ0)²/P0 + Σ_b ℓ^(N−b)·(I_b·θ² − 2·J_b·θ), P = 1/curvature
    theta, p, _, omega_prior = run_blocks(
        theta0, p0, theta0, 1.0 / p0, blocks, forgetting, UNBOUNDED
    )
    info, cross = (np.array(column) for column in zip(*blocks, strict=True))
    weight = forgetting ** np.arange(len(blocks) - 1, -1, -1)
    prior = forgetting ** len(blocks) / p0
    curvature = prior + np.sum(weight * info)
    assert theta == pytest.approx((prior * theta0 + np.sum(weight * cross)) / curvature, rel=1e-9)
    assert p == pytest.approx(1.0 / curvature, rel=1e-9)
    assert omega_prior == pytest.approx(prior, rel=1e-9)


@pytest.mark.parametrize(("memory", "info"), [(1.0, 10.0), (1000.0, 10.0), (1.0, 0.5)])
def test_information_memory_keeps_about_m_units(memory, info):
    k = UNBOUNDED._replace(memory=memory)
    _, p, _, _ = run_blocks(1.0, 1e2, 1.0, 1e-2, [(info, info)] * 5000, 1.0, k)
    assert 1.0 / p == pytest.approx(memory + info, rel=1e-6)  # Ω = M + I at the fixed point


def test_a_prior_weight_outside_zero_to_the_whole_information_is_clipped_into_it():
    k = constants()
    for weight, within in ((-0.5, 0.0), (3.0, 2.0)):  # the whole information 1/P = 2
        got = rls.update(2.0, 0.5, 1.0, weight, 50.0, 120.0, True, False, 0.9, k)
        assert got == rls.update(2.0, 0.5, 1.0, within, 50.0, 120.0, True, False, 0.9, k)


def test_unused_blocks_and_alarms():
    k = constants()
    held = rls.update(2.0, 0.5, 1.0, 0.01, 50.0, 500.0, False, False, 0.9, k)
    assert held == pytest.approx((2.0, 0.5, 1.0, 0.01))  # nothing learnt, nothing forgotten
    theta, p, theta_prior, omega_prior = rls.update(
        2.0, 0.5, 1.0, 0.01, 0.0, 0.0, False, True, 1, k
    )
    assert (theta, p, theta_prior, omega_prior) == pytest.approx((2.0, k.p0, 2.0, 1.0 / k.p0))


@settings(max_examples=60, deadline=None)
@given(
    blocks=st.lists(st.tuples(st.floats(0.0, 1e6), st.floats(-1e7, 1e7)), min_size=1, max_size=60),
    theta0=st.floats(0.8, 20.0),
)
def test_estimate_and_covariance_never_leave_their_bounds(blocks, theta0):
    k = constants()
    state = (theta0, k.p0, theta0, 1.0 / k.p0)
    for info, cross in blocks:
        state = rls.update(*state, info, cross, True, False, math.exp(-0.96 * 0.1), k)
        assert k.theta_min <= state[0] <= k.theta_max
        assert k.p_min <= state[1] <= k.p_max * (1 + 1e-12)


def test_bias_compensation_removes_the_errors_in_variables_bias():
    # f = θ·s·|vr| + (σ1+σ2)·ε − ε_μ, φ = s·|vr + ε|: plain least squares is attenuated by
    # E[φ²]/E[φ·φ_true]; the compensated moments are unbiased when |vr| ≫ σ_ε
    rng = np.random.default_rng(4)
    theta, n, sigma, s = 9.0, 200_000, 2e-3, 0.44
    vr = -rng.uniform(6e-3, 2e-2, n)
    eps = rng.normal(0.0, sigma, n)
    eps_mu = rng.normal(0.0, 0.005, n)
    f = theta * s * np.abs(vr) + 4.9505 * eps - eps_mu
    phi = s * np.abs(vr + eps)
    k = constants(alpha_n=0.0, slip_var=sigma**2, slip_cov=4.9505 * sigma**2)
    moments = np.array(rls.sample_moments(f, phi, s, vr + eps, k))
    s_pp, s_pf, s_d, s_b, _ = moments.sum(axis=1)
    compensated, plain = (s_pf - s_b) / (s_pp - s_d), s_pf / s_pp
    standard_error = 4 * np.std(f - theta * phi) / np.sqrt(np.sum(phi**2))
    assert abs(compensated - theta) < standard_error
    assert abs(plain - theta) > 10 * standard_error


def test_gate_needs_information_and_significance():
    k = constants(info_gate=1.0, noise_var=1.0)
    info, _, used = rls.block_information(
        np.array([0.5, 5.0, 5.0]), 1.0, np.array([0.0, 0.0, 4.0]), 0.0, np.array([0, 0, 4.0]), k
    )
    np.testing.assert_allclose(info, [0.5, 5.0, 1.0])
    assert list(used) == [False, True, False]  # too little; enough; within 3 noise sd of 0


def test_the_gate_is_strictly_three_noise_sd():
    """Σ w·(φ² − d) > 3·√(2·Σ w²·d²): with Σ w²·d² = 2 the noise sd is 2, the bound 6."""
    k = constants(info_gate=0.0, noise_var=1.0)
    _, _, used = rls.block_information(np.array([5.9, 6.0, 6.1, 7.9]), 0.0, 0.0, 0.0, 2.0, k)
    assert list(used) == [False, False, True, True]


def test_forgetting_stops_where_the_covariance_would_pass_its_maximum():
    """Forgetting everything (ℓ → 0) keeps exactly 1/P_max of the old information: the block
    then adds to it, P = 1/(1/P_max + I), and θ̂ weighs the old estimate by 1/P_max."""
    k = constants(memory=0.0, p_max=100.0)
    theta, p = 2.0, 0.1  # the whole information 10, prior and data
    info, cross = 0.5, 0.5 * 3.0
    new_theta, new_p, *_ = rls.update(theta, p, 1.0, 4.0, info, cross, True, False, 1e-12, k)
    kept = 1.0 / k.p_max
    assert new_p == pytest.approx(1.0 / (kept + info), rel=1e-12)
    assert new_theta == pytest.approx((theta * kept + cross) / (kept + info), rel=1e-12)
    # with the information memory too: ℓ·M/(M + I) = 0.002·0.25 is below the floor 0.001
    k = constants(memory=1.0, p_max=100.0)
    _, new_p, *_ = rls.update(theta, p, 1.0, 4.0, 3.0, 9.0, True, False, 0.002, k)
    assert new_p == pytest.approx(1.0 / (kept + 3.0), rel=1e-12)


def test_cusum_false_alarm_rate_and_detection_delay_follow_theory():
    k = constants()
    rng = np.random.default_rng(5)
    zeta = rng.normal(0.0, 1.0, (20_000, 200))
    g_pos, g_neg = np.zeros(200), np.zeros(200)
    alarms = 0
    for row in zeta:
        g_pos, g_neg, alarm = rls.cusum(g_pos, g_neg, row, True, k)
        alarms += int(alarm.sum())
    # Siegmund: one-sided ARL ≈ (e^(2kb) − 2kb − 1)/(2k²), b = H + 1.166; two sides halve it
    b = k.cusum_threshold + 1.166
    arl = (math.exp(2 * k.cusum_drift * b) - 2 * k.cusum_drift * b - 1) / (2 * k.cusum_drift**2)
    assert alarms / zeta.size < 4 * 2 / arl + 3 / zeta.size
    # a shift of 5σ (clipped at 5) crosses H = 8 with k = 1 in the third block
    g_pos, g_neg = 0.0, 0.0
    for block in range(1, 4):
        g_pos, g_neg, alarm = rls.cusum(g_pos, g_neg, 7.0, True, k)
        assert alarm == (block == 3)
    assert g_pos == 0.0  # restarted


def test_residual_scale_converges_to_the_variance_of_the_scores():
    rng = np.random.default_rng(6)
    num, den = rls.SCALE_PRIOR_BLOCKS, rls.SCALE_PRIOR_BLOCKS
    scales = []
    for _ in range(3000):  # scores of variance 2 where the nominal noise says 1
        num, den = rls.residual_scale(num, den, rng.normal(0.0, math.sqrt(2.0)), 1.0, 1e-6, True)
        scales.append(num / den)
    # the fixed point of κ = E[min(ζ², 9·κ)], ζ ~ N(0, 2): κ = 2·E[min(Z², a²)], a² = 4.5·κ,
    # with E[min(Z², a²)] = 1 − (1 − a²)·erfc(a/√2) − 2a·φ(a)
    kappa = 2.0
    for _ in range(50):
        a = math.sqrt(4.5 * kappa)
        density = math.exp(-a * a / 2) / math.sqrt(2 * math.pi)
        kappa = 2.0 * (1 - (1 - a * a) * math.erfc(a / math.sqrt(2)) - 2 * a * density)
    assert np.mean(scales[1000:]) == pytest.approx(kappa, rel=0.05)
    # unused blocks leave it as it is
    assert rls.residual_scale(num, den, 100.0, 1.0, 1e-6, False) == (num, den)
    # one block by the formula: weight 1/(1 + I·P) = 0.5, ζ² = 4 within 9·κ, memory 0.99
    got = rls.residual_scale(10.0, 10.0, 2.0, 1.0, 1.0, True)
    assert got == pytest.approx((0.99 * 10.0 + 0.5 * 4.0, 0.99 * 10.0 + 0.5), rel=1e-12)


def test_standard_deviation_of_mu_is_the_propagated_one():
    rng = np.random.default_rng(7)
    theta, sd = 4.0, 0.05
    draws = 0.9 / rng.normal(theta, sd, 400_000)
    assert rls.mu_sd(theta, sd, 0.9) == pytest.approx(np.std(draws), rel=0.01)
    k = constants(model_sd=0.02)
    assert rls.theta_sd(9.0, 0.01, 4.0, k) == pytest.approx(math.sqrt(0.04 + 0.18**2))


def test_shared_information_leaves_the_prior_and_estimate_puts_it_back():
    k = constants()
    bank = RlsBank(np.array([3.0]), np.array([0.02]), np.array([1.0]), np.array([0.01]))
    omega, q = rls.shared_information(bank)
    assert omega[0] == pytest.approx(50.0 - 0.01) and q[0] == pytest.approx(150.0 - 0.01)
    theta, p = rls.estimate(bank.theta_prior, bank.omega_prior, omega, q, k)
    np.testing.assert_allclose([theta[0], p[0]], [3.0, 0.02], rtol=1e-12)
    whole = rls.shared_information(RlsBank(bank.theta, bank.p))
    np.testing.assert_allclose(whole, [[50.0], [150.0]])
    bank = bank._replace(theta_prior=np.array([2.5]))  # q = θ̂/P − ω_p·θ_p with θ_p ≠ 1
    omega, q = rls.shared_information(bank)
    assert q[0] == pytest.approx(150.0 - 0.025)
    theta, p = rls.estimate(bank.theta_prior, bank.omega_prior, omega, q, k)
    np.testing.assert_allclose([theta[0], p[0]], [3.0, 0.02], rtol=1e-12)


def test_compiled_functions_match_the_numpy_references():
    k = constants()

    @numba.njit
    def compiled(theta, p, info, cross, used, alarm, k):
        out = np.empty((4, theta.size))
        for i in range(theta.size):
            out[:, i] = rls.update(theta[i], p[i], 1.0, 1e-3, info[i], cross[i], used[i],
                                   alarm[i], 0.99, k)  # fmt: skip
        return out

    rng = np.random.default_rng(8)
    n = 1000
    theta, p = rng.uniform(0.8, 20, n), 10 ** rng.uniform(-4, 2, n)
    info, cross = rng.uniform(0, 100, n), rng.normal(0, 300, n)
    used, alarm = rng.random(n) < 0.7, rng.random(n) < 0.1
    expected = np.array(rls.update(theta, p, 1.0, 1e-3, info, cross, used, alarm, 0.99, k))
    np.testing.assert_allclose(compiled(theta, p, info, cross, used, alarm, k), expected,
                               rtol=1e-12)  # fmt: skip


def test_constants_refuse_a_threshold_that_cannot_alarm():
    with pytest.raises(ValueError, match="CUSUM"):
        constants_with_setting("cusum_threshold", 0.0)
    assert constants_with_setting("cusum_threshold", 0.5).cusum_threshold == 0.5
    assert constants_with_setting("change_detection", "none").cusum_threshold == math.inf


def test_the_filtered_noise_variance_scales_with_the_filter_s_dc_gain_squared():
    """The 1/(s+λ) filter passes the noise of f with its gain at zero frequency: σ_f² on the
    filtered f is the unfiltered one times dc_gain² (1/λ² for a λ of 5/s, model.md §5)."""
    plain = constants_with_setting("filter_lambda", 0.0)
    filtered = constants_with_setting("filter_lambda", 5.0)
    exp = config.replace(config.load(None), **{"estimator.filter_lambda": 5.0})
    gain = lspi.LspiConstants.of(exp.estimator, exp.tyre, H).dc_gain
    assert gain == pytest.approx(1.0 / 5.0, rel=1e-2)
    assert filtered.noise_var == pytest.approx(plain.noise_var * gain**2, rel=1e-12)


def test_without_bias_compensation_the_slip_terms_are_zero():
    """d and b of model.md §5 come from ρ·σ_ε² and ρ·c_εf only when compensation is on."""
    on, off = (constants_with_setting("bias_compensation", flag) for flag in (True, False))
    assert on.slip_var > 0 and on.slip_cov != 0
    assert off.slip_var == 0 and off.slip_cov == 0


def constants_with_setting(name, value):
    exp = config.replace(config.load(None), **{f"estimator.{name}": value})
    k = lspi.LspiConstants.of(exp.estimator, exp.tyre, H)
    return RlsConstants.of(exp.estimator, exp.tyre, k, (4e-6, 0.0), 0.05)


def test_the_noise_variance_of_f_is_that_of_its_linear_combination_of_errors():
    """f = … + (σ1 + σ2)·ε − μ_meas with μ's error from the accelerometer: var f = g²·σ_ε²
    − 2·g·c_εμ + (σ_a/G)², g = σ1 + σ2 (model.md §5), here with a non-zero covariance."""
    exp = config.load(None)
    k = lspi.LspiConstants.of(exp.estimator, exp.tyre, H)
    variance, covariance, accel_sigma = 4e-6, 1.5e-6, 0.05
    got = RlsConstants.of(exp.estimator, exp.tyre, k, (variance, covariance), accel_sigma)
    g = exp.tyre.sigma1 + exp.tyre.sigma2
    expected = g**2 * variance - 2 * g * covariance + (accel_sigma / GRAVITY) ** 2
    assert got.noise_var == pytest.approx(expected * k.dc_gain**2, rel=1e-12)


def test_a_sample_s_weight_is_one_over_one_plus_alpha_phi_squared():
    k = constants(alpha_n=1.0, phi_min=0.0, slip_var=0.0, slip_cov=0.0)
    phi, f = 0.5, 0.2
    w_pp, w_pf, *_ = rls.sample_moments(f, phi, 1.0, 0.1, k)
    w = 1.0 / (1.0 + phi**2)
    assert (w_pp, w_pf) == pytest.approx((w * phi**2, w * phi * f), rel=1e-12)


def test_normalised_scores_are_the_formulas_of_the_module():
    """ζ = (J − θ̂·I)/√(κ·I·(1 + I·P) + (I·ε·θ̂)²) and ζ_noise = (J − θ̂·I)/√(I·(1 + I·P)), at
    a small I where the guard against 0/0 must not count."""
    k = constants(model_sd=0.1)
    info, cross, theta, p, scale = 0.5, 1.6, 2.0, 0.1, 1.5
    zeta, zeta_noise = rls.normalised_scores(cross, info, theta, p, scale, True, k)
    score, noise = cross - theta * info, info * (1 + info * p)
    assert zeta == pytest.approx(score / math.sqrt(scale * noise + (info * 0.1 * theta) ** 2))
    assert zeta_noise == pytest.approx(score / math.sqrt(noise), rel=1e-12)
    assert rls.normalised_scores(cross, info, theta, p, scale, False, k) == (0.0, 0.0)  # unused


def test_a_cusum_sum_exactly_at_the_threshold_does_not_alarm():
    """An alarm needs g⁺ > H or g⁻ > H: at H itself neither side alarms, just above it both do."""
    k = constants()
    h, drift = k.cusum_threshold, k.cusum_drift
    alarm = [rls.cusum(h, 0.0, drift + above, True, k)[2] for above in (0.0, 1e-9)]
    alarm += [rls.cusum(0.0, h, -drift - above, True, k)[2] for above in (0.0, 1e-9)]
    assert alarm == [False, True, False, True]


def test_after_an_alarm_both_cusum_sums_restart_at_zero():
    k = constants()
    g_pos, g_neg, alarm = rls.cusum(k.cusum_threshold, 0.5, 5.0, True, k)
    assert alarm and g_pos == 0.0 and g_neg == 0.0
    g_pos, g_neg, alarm = rls.cusum(0.5, k.cusum_threshold, -5.0, True, k)
    assert alarm and g_pos == 0.0 and g_neg == 0.0


def test_samples_at_or_below_phi_min_and_at_zero_slip_carry_nothing():
    k = constants(phi_min=0.1, slip_cov=1e-3)
    for phi in (0.05, 0.1, -0.1):  # |φ| ≤ φ_min: left out
        assert rls.sample_moments(0.3, phi, 1.0, 0.01, k) == (0.0,) * 5
    *_, b, _ = rls.sample_moments(0.3, 0.5, 1.0, 0.0, k)  # vr = 0: no sign, no slip bias
    assert b == 0.0


def test_cusum_sums_start_at_zero_and_never_go_below():
    k = constants()
    assert rls.cusum(0.0, 0.0, 0.0, True, k) == (0.0, 0.0, False)


def test_without_information_the_covariance_is_its_maximum():
    k = constants(p_max=50.0)
    _, p = rls.estimate(2.0, 1e-9, 0.0, 0.0, k)
    assert p == pytest.approx(k.p_max, rel=1e-12)
    # information form θ̂ = P·z, z = ω_p·θ_p + q: with too little information (0.003 < 1/P_max)
    # the projected P = P_max scales z, so θ̂ moves towards θ1 rather than to z's ratio (10)
    theta, p = rls.estimate(10.0, 0.001, 0.002, 0.02, k)
    assert p == pytest.approx(k.p_max) and theta == pytest.approx(50.0 * (0.01 + 0.02))


def test_a_scores_square_enters_the_residual_scale_at_most_nine_times_it():
    got = rls.residual_scale(10.0, 10.0, 10.0, 1.0, 0.0, True)  # ζ² = 100 > 9·κ = 9
    assert got == pytest.approx((0.99 * 10.0 + 9.0, 0.99 * 10.0 + 1.0), rel=1e-12)


def test_a_block_with_exactly_the_minimum_information_is_used():
    k = constants(info_gate=5.0, noise_var=1.0)
    _, _, used = rls.block_information(5.0, 0.0, 0.0, 0.0, 0.0, k)
    assert used


def test_past_p_min_prior_and_data_are_scaled_down_together():
    """P stops at P_min (model.md §11): the prior's weight and the data's shrink by the same
    factor 1/(P_min·total), so θ̂ is the unscaled estimate."""
    k = constants(memory=0.0, p_min=0.01, p0=1.0)
    theta, p, _, omega_prior = rls.update(2.0, 0.5, 1.0, 1.0, 1000.0, 3000.0, True, False, 1.0, k)
    total = 1.0 + 1.0 + 1000.0  # the prior 1, the data's 1 before and 1000 now
    assert p == pytest.approx(k.p_min, rel=1e-12)
    assert omega_prior == pytest.approx(1.0 / (k.p_min * total), rel=1e-12)
    assert theta == pytest.approx((1.0 * 1.0 + (2.0 * 2.0 - 1.0) + 3000.0) / total, rel=1e-12)
    # the same with a whole information below 1 (P_min above 1): scaled by 1/(P_min·total) too
    k = constants(memory=0.0, p_min=4.0, p0=8.0, p_max=100.0)
    _, p, _, omega_prior = rls.update(2.0, 5.0, 1.0, 0.1, 0.4, 1.0, True, False, 1.0, k)
    total = 0.1 + (0.2 - 0.1) + 0.4
    assert p == pytest.approx(k.p_min, rel=1e-12)
    assert omega_prior == pytest.approx(0.1 / (k.p_min * total), rel=1e-12)


def test_noise_free_sensors_get_the_noise_floor():
    exp = config.load(None)
    k = lspi.LspiConstants.of(exp.estimator, exp.tyre, H)
    got = RlsConstants.of(exp.estimator, exp.tyre, k, (0.0, 0.0), 0.0)
    assert got.noise_var == pytest.approx(rls.NOISE_FLOOR * k.dc_gain**2, rel=1e-12)


def test_a_score_enters_the_cusum_at_most_five_sd():
    k = constants()
    g_pos, g_neg, alarm = rls.cusum(0.0, 0.0, 100.0, True, k)  # ζ = 100 enters as 5
    assert g_pos == pytest.approx(5.0 - k.cusum_drift) and g_neg == 0.0 and not alarm


def test_forgetting_never_adds_information():
    """From a bank wider than P_max (P = 2·P_max) the floor of the decay is above 1: the decay
    stays at 1, so the old information is kept, not doubled."""
    k = constants(memory=0.0, p_max=100.0)
    _, p, *_ = rls.update(2.0, 200.0, 1.0, 0.001, 1.0, 3.0, True, False, 1.0, k)
    assert p == pytest.approx(1.0 / (1.0 / 200.0 + 1.0), rel=1e-12)


def test_the_slip_variance_is_scaled_by_the_filter_s_white_gain():
    filtered = constants_with_setting("filter_lambda", 5.0)
    exp = config.replace(config.load(None), **{"estimator.filter_lambda": 5.0})
    gain = lspi.LspiConstants.of(exp.estimator, exp.tyre, H).white_gain
    assert gain != pytest.approx(1.0)
    assert filtered.slip_var == pytest.approx(gain * 4e-6, rel=1e-12)
    # and the covariance term ρ·(g·σ_ε² − c_εμ), g = σ1 + σ2, with a non-zero c_εμ
    k = lspi.LspiConstants.of(exp.estimator, exp.tyre, H)
    got = RlsConstants.of(exp.estimator, exp.tyre, k, (4e-6, 1.5e-6), 0.05)
    g = exp.tyre.sigma1 + exp.tyre.sigma2
    assert got.slip_cov == pytest.approx(gain * (g * 4e-6 - 1.5e-6), rel=1e-12)
