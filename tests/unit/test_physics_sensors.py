"""Sensor models (model.md §4) as the on-board kernel applies them: noise statistics, speed
sources, faults, GNSS schedule."""

import dataclasses
import itertools
import math
from fractions import Fraction

import numpy as np
import pytest

from coopest import config
from coopest.config import SensorFaultConfig
from coopest.onboard import Onboard
from coopest.physics import sensors
from coopest.physics.wheel import GRAVITY

N = 20_000


def cruising(onboard: Onboard, n: int, v0: float = 20.0):
    """State and faults of n identical vehicles cruising at v0 [m/s]."""
    ids = [f"v{i}" for i in range(n)]
    return onboard.new_rows(np.full(n, v0), 1.0), onboard.new_faults(ids, np.random.default_rng(0))


def experiment(overrides=(), source=None):
    """The default experiment with `overrides`, and the speed source `source` if given (any
    source of sensors.SPEED_SOURCES, whether the config lists it yet)."""
    exp = config.load(None, list(overrides))
    if source is None:
        return exp
    return dataclasses.replace(exp, sensors=dataclasses.replace(exp.sensors, speed_source=source))


def one_substep(overrides=(), seed=0, v0=20.0):
    """A fleet of N identical cruising vehicles after one 1 ms substep."""
    onboard = Onboard(config.load(None, list(overrides)))
    state, faults = cruising(onboard, N, v0)
    rng = np.random.default_rng(seed)
    onboard.advance(state, faults, np.full(N, v0), np.zeros(N), np.ones(N), 0.0, 1e-3, rng)
    return state


def assert_white(errors, sigma):
    """Mean 0 and standard deviation sigma, each within 4 standard errors."""
    assert abs(errors.mean()) < 4 * sigma / np.sqrt(errors.size)
    assert errors.std() == pytest.approx(sigma, abs=4 * sigma / np.sqrt(2 * errors.size))


@pytest.mark.parametrize(("accel_sigma", "speed_sigma"), [(0.05, 0.002), (0.5, 0.02)])
def test_accelerometer_and_reference_wheel_noise_have_the_configured_sigma(
    accel_sigma, speed_sigma
):
    state = one_substep(
        [
            "sensors.speed_source=reference_wheel",
            f"sensors.accel_sigma={accel_sigma}",
            f"sensors.speed_sigma={speed_sigma}",
        ]
    )
    accel_error = GRAVITY * (state.mu_meas - state.mu_tyre)  # a_meas − F_n·μ/m
    speed_error = state.v_meas - state.v_tyre
    assert_white(accel_error, accel_sigma)
    assert_white(speed_error, speed_sigma)
    assert abs(np.corrcoef(accel_error, speed_error)[0, 1]) < 4 / np.sqrt(N)


def test_exact_source_and_noise_off_measure_the_truth():
    state = one_substep(["sensors.speed_source=exact", "sensors.accel_sigma=0"])
    np.testing.assert_array_equal(state.v_meas, state.v_tyre)
    np.testing.assert_array_equal(state.mu_meas, state.mu_tyre)


def test_reference_wheel_bias_and_faults():
    overrides = ["sensors.speed_source=reference_wheel", "sensors.speed_sigma=0"]
    onboard = Onboard(config.load(None, [*overrides, "sensors.speed_bias=0.01"]))
    state, faults = cruising(onboard, 3)
    faults.speed_bias[1] += 0.5  # a biased sensor on top of the configured bias
    faults.speed_stuck[2] = 7.0  # a stuck one
    rng = np.random.default_rng(0)
    onboard.advance(state, faults, np.full(3, 20.0), np.zeros(3), np.ones(3), 0.0, 0.01, rng)
    bias = np.array([0.01, 0.51])
    np.testing.assert_allclose(state.v_meas[:2], state.v_tyre[:2] + bias, rtol=1e-15)
    assert state.v_meas[2] == 7.0


def test_integrated_accelerometer_is_pulled_back_by_the_gnss_fixes():
    overrides = [
        "sensors.speed_source=integrated_accel",
        "sensors.accel_sigma=0",
        "sensors.gnss_sigma=0",
        "wheel.pe_enabled=false",
    ]
    exp = config.load(None, overrides)
    onboard = Onboard(exp)
    state, faults = cruising(onboard, 1)
    state.v_hat[:] += 1.0  # start 1 m/s off
    rng = np.random.default_rng(0)
    for k in range(10):  # 1 s: ten fixes at 10 Hz, each removing 20 % of the error
        v, a, theta = np.full(1, 20.0), np.zeros(1), np.ones(1)
        onboard.advance(state, faults, v, a, theta, 0.1 * k, 0.1, rng)
    assert state.v_meas[0] - 20.0 == pytest.approx((1 - exp.sensors.gnss_gain) ** 10, rel=1e-6)


def test_gnss_noise_enters_through_the_fixes():
    overrides = [
        "sensors.speed_source=integrated_accel",
        "sensors.accel_sigma=0",
        "sensors.gnss_sigma=0.5",
        "sensors.gnss_gain=1",
        "wheel.pe_enabled=false",
    ]
    onboard = Onboard(config.load(None, overrides))
    state, faults = cruising(onboard, N)
    rng = np.random.default_rng(0)
    onboard.advance(state, faults, np.full(N, 20.0), np.zeros(N), np.ones(N), 0.0, 0.1, rng)
    assert_white(state.v_meas - 20.0, 0.5)  # the last substep is a fix with gain 1


def test_encoder_noise_reaches_the_estimator():
    quiet = one_substep(["sensors.accel_sigma=0", "sensors.speed_source=exact"])
    noisy = one_substep(
        ["sensors.accel_sigma=0", "sensors.speed_source=exact", "sensors.encoder_sigma=0.1"]
    )
    np.testing.assert_array_equal(noisy.z, quiet.z)  # the plant does not see it
    assert np.std(noisy.zhat) > 0 and np.all(quiet.zhat == quiet.zhat[0])
    np.testing.assert_array_equal(noisy.v_hat, 20.0)  # only integrated_accel moves it


def test_same_seed_same_measurements():
    a, b, c = (one_substep(seed=s).mu_meas for s in (3, 3, 4))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize(
    ("t0", "rate", "expected"),
    [(0.0, 10.0, [99]), (0.05, 10.0, [49]), (0.0, 50.0, [19, 39, 59, 79, 99])],
)
def test_gnss_fixes_fall_on_the_rate_grid(t0, rate, expected):
    assert list(np.flatnonzero(sensors.gnss_fixes(t0, 100, 1e-3, rate))) == expected


# 999.999996 Hz: ticks 4 ns (in t·rate) short of substep ends, a real gap that the rounding
# which absorbs the float error of t·rate (≈ 1e-13) must not close
@pytest.mark.parametrize("rate", [1.0, 2.5, 7.7, 10.0, 40.0, 1000.0, 999.999996])
@pytest.mark.parametrize("n_sub", [1, 99, 100, 250])
def test_gnss_fixes_are_the_ticks_crossed_in_exact_arithmetic(rate, n_sub):
    # substep k (ending at t0 + (k+1)·h) carries a fix iff a tick k'/rate lies in (t0 + k·h,
    # t0 + (k+1)·h]: brute force with exact fractions on the millisecond grid
    h = Fraction(1, 1000)
    for t0_ms in (0, 1, 37, 100, 999, 12_300):
        t0 = Fraction(t0_ms, 1000)
        ticks = [math.floor((t0 + k * h) * Fraction(rate)) for k in range(n_sub + 1)]
        expected = [after > before for before, after in itertools.pairwise(ticks)]
        got = sensors.gnss_fixes(float(t0), n_sub, 1e-3, rate)
        assert got.tolist() == expected, t0_ms


def test_fault_rows_pick_listed_and_random_vehicles():
    ids = [f"v{i}" for i in range(2000)]
    faults = (
        SensorFaultConfig(kind="stuck", vehicles=("v3",), value=12.0),
        SensorFaultConfig(kind="bias", fraction=0.25, value=0.02),
        SensorFaultConfig(kind="lying", vehicles=("v5", "v6"), value=4.0),
    )
    rows = sensors.fault_rows(ids, faults, np.random.default_rng(0))
    assert np.flatnonzero(~np.isnan(rows.speed_stuck)).tolist() == [3]
    assert rows.speed_stuck[3] == 12.0
    biased = rows.speed_bias == 0.02
    assert biased.mean() == pytest.approx(0.25, abs=4 * np.sqrt(0.25 * 0.75 / 2000))
    assert np.all(rows.speed_bias[~biased] == 0.0)
    assert np.flatnonzero(~np.isnan(rows.lying_theta)).tolist() == [5, 6]
    again = sensors.fault_rows(ids, faults, np.random.default_rng(0))
    np.testing.assert_array_equal(again.speed_bias, rows.speed_bias)


@pytest.mark.parametrize(("accel_sigma", "speed_sigma"), [(0.05, 0.002), (0.5, 0.002), (0.05, 0.0)])
def test_fused_gain_is_the_fixed_point_of_the_riccati_recursion(accel_sigma, speed_sigma):
    h = 1e-3
    gain, variance = sensors.fused_filter(accel_sigma, speed_sigma, h)
    posterior = 1.0
    for _ in range(200_000):  # P⁻ = P + q, K = P⁻/(P⁻ + r), P = (1 − K)·P⁻
        prior = posterior + (h * accel_sigma) ** 2
        k = prior / (prior + speed_sigma**2) if prior + speed_sigma**2 else 1.0
        posterior = (1 - k) * prior
    assert gain == pytest.approx(k, rel=1e-6) and variance == pytest.approx(posterior, abs=1e-15)


def speed_errors(source, overrides=(), n=4000, steps=5, v0=20.0):
    """(slip error ε, friction error ε_μ) of n cruising vehicles at the last substep of each of
    `steps` SUMO steps after 0.3 s of warm-up, with the speed source `source`."""
    exp = experiment(overrides, source)
    onboard = Onboard(exp)
    state, faults = cruising(onboard, n, v0)
    rng = np.random.default_rng(1)
    slip, friction = [], []
    for k in range(3 + steps):
        v = state.v_tyre.copy()  # SUMO agrees with the chassis: no re-anchoring jump
        onboard.advance(state, faults, v, np.zeros(n), np.ones(n), 0.1 * k, 0.1, rng)
        if k >= 3:
            slip.append(state.v_tyre - state.v_meas)  # ε = vr_meas − vr (exact encoder)
            friction.append(state.mu_meas - state.mu_tyre)
    return np.concatenate(slip), np.concatenate(friction)


@pytest.mark.parametrize(
    ("source", "overrides"),
    [
        ("reference_wheel", ()),
        ("fused", ()),
        # a loud accelerometer: K ≈ 0.39, so the (1 − K) of the covariance is seen
        ("fused", ("sensors.accel_sigma=1.0",)),
    ],
)
def test_slip_noise_statistics_are_those_the_kernel_produces(source, overrides):
    exp = experiment(overrides, source)
    constants = sensors.SensorConstants.of(exp.sensors, 1e-3)
    variance, covariance = sensors.slip_noise(constants, exp.wheel.radius_m, 1e-3)
    slip, friction = speed_errors(source, overrides)
    assert_white(slip, math.sqrt(variance))
    cov = np.mean(slip * friction)
    standard_error = 4 * np.std(slip) * np.std(friction) / np.sqrt(slip.size)
    assert cov == pytest.approx(covariance, abs=standard_error)


def test_fused_speed_is_six_times_quieter_than_the_wheel():
    # model.md §11: σ_v of the fused speed at the defaults (σ_a = 0.05 m/s², σ_v = 2 mm/s)
    exp = experiment((), "fused")
    gain, variance = sensors.fused_filter(exp.sensors.accel_sigma, exp.sensors.speed_sigma, 1e-3)
    assert math.sqrt(variance) == pytest.approx(3.14e-4, rel=0.01) and gain == pytest.approx(
        0.0247, rel=0.01
    )
    slip, _ = speed_errors("fused")
    assert np.std(slip) < exp.sensors.speed_sigma / 6


# a loud accelerometer, a precise GNSS, half-gain fixes: what the integrator gathers between
# fixes dominates (the (1 − k)²·N·h²·σ_a² term of model.md §11)
LOUD_ACCELEROMETER = (
    "sensors.accel_sigma=1.0",
    "sensors.gnss_sigma=0.001",
    "sensors.gnss_gain=0.5",
)


@pytest.mark.parametrize(
    "noise",
    [
        (),  # the defaults: the GNSS noise of the fixes dominates
        LOUD_ACCELEROMETER,  # a fix every 100 substeps (N = 100)
        # … with a fix every other substep (N = 2): the average over the N samples of a
        # period, V_fix + (N − 1)·h²·σ_a²/2, counts the sample at the fix itself
        (*LOUD_ACCELEROMETER, "sensors.gnss_rate_hz=500"),
        # … with fixes faster than the substeps: one fix per substep (N = 1)
        (*LOUD_ACCELEROMETER, "sensors.gnss_rate_hz=2000"),
    ],
)
def test_integrated_accelerometer_slip_noise_over_a_fix_period(noise):
    overrides = ["sensors.speed_source=integrated_accel", "wheel.pe_enabled=false", *noise]
    exp = experiment(overrides)
    constants = sensors.SensorConstants.of(exp.sensors, 1e-3)
    variance, covariance = sensors.slip_noise(constants, exp.wheel.radius_m, 1e-3)
    onboard = Onboard(exp)
    n = 4000
    state, faults = cruising(onboard, n)
    rng = np.random.default_rng(2)
    errors = []
    for k in range(3000):  # 1 ms calls: every substep of 3 s, a fix every 100
        onboard.advance(state, faults, state.v_tyre.copy(), np.zeros(n), np.ones(n), k * 1e-3,
                        1e-3, rng)  # fmt: skip
        if k >= 2000:  # 1 s after the integrator's variance settled (≈ 0.2 s per fix)
            errors.append(state.v_tyre - state.v_meas)
    errors = np.array(errors)
    # steady state, averaged over the fix period: the samples of one vehicle are correlated
    assert np.mean(errors**2) == pytest.approx(variance, rel=0.1)
    assert covariance == pytest.approx(-1e-3 * exp.sensors.accel_sigma**2 / GRAVITY)


def test_noise_free_sources_add_only_the_encoders_noise():
    """σ_ε² is r²·σ_ω² for the exact speed and for a noise-free wheel and accelerometer fused
    (K = 1: the wheel is believed), with no covariance."""
    assert sensors.fused_filter(0.0, 0.0, 1e-3) == (1.0, 0.0)
    assert sensors.fused_filter(0.05, 0.0, 1e-3) == (1.0, 0.0)
    noisy_encoder = ["sensors.encoder_sigma=0.01", "sensors.accel_sigma=0.0",
                     "sensors.speed_sigma=0.0"]  # fmt: skip
    for source in ("exact", "fused"):
        exp = experiment(noisy_encoder, source)
        constants = sensors.SensorConstants.of(exp.sensors, 1e-3)
        radius = exp.wheel.radius_m
        assert sensors.slip_noise(constants, radius, 1e-3) == pytest.approx(
            ((radius * 0.01) ** 2, 0.0), abs=1e-18
        )


def test_each_measurement_is_the_truth_plus_its_sigma_times_the_draw():
    """model.md §4: a_meas = g·μ + σ_a·n, ω_meas = ω + σ_ω·n, the reference wheel v + σ_v·n,
    a GNSS fix v̂ + k·(v + σ_gnss·n − v̂), for given draws n (the sign of the noise fixes which
    draw gives which measurement)."""
    exp = experiment(["sensors.accel_sigma=0.3", "sensors.gnss_sigma=0.2",
                      "sensors.encoder_sigma=0.1", "sensors.gnss_gain=0.25",
                      "sensors.speed_sigma=0.05"])  # fmt: skip
    s = sensors.SensorConstants.of(exp.sensors, 1e-3)
    noise = np.array([-1.5, 0.0, 2.0])
    np.testing.assert_allclose(sensors.accelerometer(0.5, noise, s), GRAVITY * 0.5 + 0.3 * noise)
    np.testing.assert_allclose(sensors.encoder(60.0, noise, s), 60.0 + s.encoder_sigma * noise)
    np.testing.assert_allclose(sensors.reference_wheel_speed(20.0, noise, s), 20.0 + 0.05 * noise)
    np.testing.assert_allclose(
        sensors.gnss_correction(19.0, 20.0, noise, s), 19.0 + 0.25 * (20.0 + 0.2 * noise - 19.0)
    )


@pytest.mark.parametrize(
    ("accel_sigma", "speed_sigma", "h"),
    [(0.05, -0.002, 1e-3), (0.05, 0.002, 0.0), (0.05, 0.002, -1e-3)],
)
def test_negative_noise_or_a_step_that_is_not_positive_is_refused(accel_sigma, speed_sigma, h):
    with pytest.raises(ValueError):
        sensors.fused_filter(accel_sigma, speed_sigma, h)


def test_unknown_speed_source_is_refused():
    exp = config.load(None)
    with pytest.raises(ValueError, match="speed source"):
        sensors.SensorConstants.of(dataclasses.replace(exp.sensors, speed_source="radar"), 1e-3)
    with pytest.raises(ValueError, match="≥ 0"):
        sensors.fused_filter(-0.05, 0.002, 1e-3)


def test_integrated_accelerometer_follows_a_braking_vehicle_between_fixes():
    # v̂ = v0 + ∫a_meas dt, and the wheel makes the tyre force follow m·a: without fixes
    # (gain 0) and noise, v̂ follows SUMO's speed up to the integral of the force transient
    overrides = [
        "sensors.speed_source=integrated_accel",
        "sensors.accel_sigma=0",
        "sensors.gnss_gain=0",
        "wheel.pe_enabled=false",
    ]
    onboard = Onboard(config.load(None, overrides))
    state, faults = cruising(onboard, 1)
    rng = np.random.default_rng(0)
    a = -3.0
    for k in range(10):
        v = np.full(1, 20.0 + a * 0.1 * k)
        onboard.advance(state, faults, v, np.full(1, a), np.ones(1), 0.1 * k, 0.1, rng)
    assert state.v_meas[0] == pytest.approx(20.0 + a, abs=1e-3)  # the mutant sign: 6 m/s off
