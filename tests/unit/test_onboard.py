"""Plant + sensors + estimator through the facade the co-simulation calls (model.md §4, §5,
§9, §11): one consistent plant, the estimator on scripted manoeuvres, change detection,
uncertainty, and the facade's bookkeeping."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from coopest import config
from coopest.checks import load_experiment
from coopest.errors import BadInput
from coopest.estimation.rls import RlsBank
from coopest.fleet import append_rows, take_rows
from coopest.onboard import Onboard
from coopest.physics import lugre, wheel
from coopest.physics.wheel import GRAVITY
from tests.onboard_drives import DT, MU_S, braking, column, drive, experiment

SNOW, ICE = 3.0, 9.0  # θ for μ_max = 0.3 and 0.1
CALM = ["sensors.speed_source=exact", "sensors.accel_sigma=0"]  # noise-free sensors


def theta_local(history):
    return column(history, "theta_local")


def test_braking_on_snow_identifies_theta_within_one_second():
    times, history = drive(experiment(), braking(0.9, SNOW), SNOW, 2.0)
    estimate = theta_local(history)
    within = np.abs(estimate / SNOW - 1) < 0.05
    first = np.argmax(within.all(axis=1))
    assert within.all(axis=1)[first] and times[first] - 0.5 <= 1.0
    assert within[first:].all()  # and it stays there while braking
    assert np.all(estimate[times <= 0.5] == 1.0)  # nothing learnt while cruising
    np.testing.assert_array_equal(estimate, column(history, "theta_coop"))


def test_paper_preset_freezes_the_estimate():
    # model.md §9: the paper's P0 = 1e-9 with its forgetting in time alone (β = 0.96, no
    # information memory, no change detection) holds θ̂ at the prior
    exp = experiment(["estimator.preset=paper", "estimator.beta=0.96"])
    onboard = Onboard(exp)
    onboard.estimator = onboard.estimator._replace(memory=0.0, cusum_threshold=math.inf)
    _, history = drive(exp, braking(0.9, SNOW), SNOW, 2.0, onboard=onboard)
    np.testing.assert_allclose(theta_local(history), 1.0, atol=1e-3)


def test_cruising_vehicle_holds_its_prior():
    exp = experiment()
    _, history = drive(exp, lambda t0: 0.0, SNOW, 10.0, n=20)
    last = history[-1]
    assert np.all(last["theta_local"] == 1.0) and np.all(last["p_local"] == exp.estimator.p0)
    assert np.mean(column(history, "excited")) < 0.05


@pytest.mark.parametrize(("in_model", "biased"), [(False, True), (True, False)])
def test_kappa_term_in_the_plant_must_be_in_the_model(in_model, biased):
    exp = experiment(["tyre.kappa=4.7", f"estimator.kappa_in_model={str(in_model).lower()}"])
    _, history = drive(exp, braking(0.9, SNOW), SNOW, 2.0)
    error = np.abs(theta_local(history)[-1] / SNOW - 1)
    assert np.all(error > 0.2) if biased else np.all(error < 0.05)


def test_speed_bias_ruins_the_estimate():
    # model.md §4: a slip error of +10 mm/s (v measured 10 mm/s low) pins θ̂ at its lower bound
    exp = experiment(["sensors.speed_source=reference_wheel", "sensors.speed_bias=-0.01"])
    _, history = drive(exp, braking(0.9, SNOW), SNOW, 3.5)
    assert np.all(theta_local(history)[-1] < 1.0)


# ------------------------------------------------------------------ one consistent plant


def test_kernel_plant_is_the_wheel_step_on_a_chassis_that_moves_with_the_tyre_force():
    # noise-free sensors: every 1 ms wheel.wheel_step with the chassis gain, v⁺ = v + h·g·μ⁺,
    # the chassis re-anchored to SUMO's speed at every step with the slip carried over
    exp = experiment(CALM)
    _, history = drive(exp, braking(0.9, SNOW), SNOW, 1.0, n=1)
    p = lugre.TyreConstants.of(exp.tyre)
    w = wheel.with_chassis(wheel.WheelConstants.of(exp.wheel, exp.tyre, exp.road.brake_margin))
    accel, z, vr, mu, v_sumo = braking(0.9, SNOW), 0.0, 0.0, 0.0, 25.0
    for step in range(10):
        a, v = accel(step * DT), v_sumo
        for k in range(100):
            t = step * DT + (k + 1) * 1e-3
            v_pred = v + 1e-3 * GRAVITY * mu
            c, dc = lugre.relaxation(vr, vr + v, SNOW, p)
            z, vr = wheel.wheel_step(
                z, vr, c, dc, v_pred, a, wheel.pe_torque(t, exp.wheel), 1e-3, p, w
            )
            mu = lugre.friction(z, vr, SNOW, p, vr + v_pred)
            v += 1e-3 * GRAVITY * mu
        state = history[step]
        assert state["z"][0] == pytest.approx(z, rel=1e-9, abs=1e-15)
        assert state["vr"][0] == pytest.approx(vr, rel=1e-8, abs=1e-12)
        assert state["v_tyre"][0] == pytest.approx(v, rel=1e-12)
        v_sumo += a * DT


def test_consistent_plant_matches_a_stiff_solver_within_a_step():
    # one SUMO step of braking on snow from rest of the tyre: (z, ω, v) of wheel.chassis_rates
    exp = experiment(CALM)
    p = lugre.TyreConstants.of(exp.tyre)
    w = wheel.WheelConstants.of(exp.wheel, exp.tyre, exp.road.brake_margin)
    a = braking(0.9, SNOW, start=0.0)(0.0)

    def rates(t, y):
        dz, domega, dv, _ = wheel.chassis_rates(
            y[0], y[1], y[2], a, float(wheel.pe_torque(t, exp.wheel)), SNOW, p, w
        )
        return [dz, domega, dv]

    sol = solve_ivp(rates, (0, DT), [0.0, 25.0 / w.radius, 25.0], method="Radau", rtol=1e-10,
                    atol=[1e-13, 1e-9, 1e-10], max_step=1e-3)  # fmt: skip
    z, omega, v = sol.y[:, -1]
    _, history = drive(exp, braking(0.9, SNOW, start=0.0), SNOW, DT, n=1)
    state = history[0]
    assert state["z"][0] == pytest.approx(z, abs=2e-5)
    assert state["vr"][0] == pytest.approx(w.radius * omega - v, abs=5e-4)
    assert state["v_tyre"][0] == pytest.approx(v, abs=1e-5)


def excitation_share(signal, times, exp):
    """Share of the variance of `signal` (time × vehicles) at the PE frequencies (R² of the
    least-squares fit on their sines and cosines, median over the vehicles)."""
    basis = [np.ones_like(times)]
    for f in exp.wheel.pe_frequencies_hz:
        basis += [np.sin(2 * np.pi * f * times), np.cos(2 * np.pi * f * times)]
    basis = np.column_stack(basis)
    fit = basis @ np.linalg.lstsq(basis, signal, rcond=None)[0]
    residual = signal - fit
    centred = signal - signal.mean(axis=0)
    return float(np.median(1 - (residual**2).sum(axis=0) / (centred**2).sum(axis=0)))


@pytest.mark.parametrize("noise", [False, True])
def test_integrated_accelerometer_error_is_not_locked_to_the_excitation(noise):
    # model.md §11: the accelerometer and the wheel describe the same chassis. The chassis
    # oscillates with the excitation against SUMO's speed, but the integrated accelerometer's
    # error does not (wave 1: 99 % of the noise-free error was at the PE frequencies)
    quiet = [] if noise else ["sensors.accel_sigma=0", "sensors.gnss_sigma=0"]
    exp = experiment(["sensors.speed_source=integrated_accel", *quiet])
    onboard = Onboard(exp)
    n, h = 8, onboard.h
    state = onboard.new_rows(np.full(n, 25.0), exp.theta0)
    faults = onboard.new_faults([f"v{i}" for i in range(n)], np.random.default_rng(0))
    accel = np.where(np.arange(n) % 2 == 0, -1.5, 0.5)
    rng = np.random.default_rng(3)
    error, drift, times = [], [], []
    for k in range(3000):  # 1 ms calls, SUMO's speed re-anchoring the chassis every 100
        t0 = k * h
        sumo = 25.0 + accel * t0
        v_start = sumo if k % 100 == 0 else state.v_tyre.copy()
        onboard.advance(state, faults, v_start, accel, np.ones(n), t0, h, rng)
        times.append(t0 + h)
        error.append(state.v_meas - state.v_tyre)
        drift.append(state.v_tyre - (sumo + accel * h))
    times, error, drift = np.array(times), np.array(error), np.array(drift)
    later = times > 0.5
    assert excitation_share(drift[later], times[later], exp) > 0.5
    if noise:
        assert excitation_share(error[later], times[later], exp) < 0.02
    else:
        np.testing.assert_allclose(error, 0.0, atol=1e-9)


# ------------------------------------------------------------------ errors in variables


def fleet_theta(exp, accel, theta, duration, n=60, compensated=True):
    onboard = Onboard(exp)
    if not compensated:
        onboard.estimator = onboard.estimator._replace(slip_var=0.0, slip_cov=0.0)
    _, history = drive(exp, accel, theta, duration, n=n, onboard=onboard)
    estimate = history[-1]["theta_local"]
    return estimate.mean(), estimate.std() / math.sqrt(n)


def test_bias_compensation_removes_the_errors_in_variables_bias_of_ice_braking():
    # 2 mm/s of white wheel-speed noise on a slip of a few mm/s inflates φ (model.md §11):
    # uncompensated, braking on ice at 0.8·μ·g ends ≈ 5 % low
    exp = experiment(["sensors.speed_source=reference_wheel", "estimator.beta=0"])
    mean, se = fleet_theta(exp, braking(0.8, ICE), ICE, 4.0)
    assert abs(mean / ICE - 1) < 0.02 + 4 * se / ICE
    mean, se = fleet_theta(exp, braking(0.8, ICE), ICE, 4.0, compensated=False)
    assert mean / ICE - 1 < -0.04 + 4 * se / ICE


def test_gentle_braking_on_dry_road_stays_within_five_percent():
    # braking at 2 m/s² on the dry road with the default noise: the fused speed keeps the
    # estimate within 5 % of θ = 1; the wave-1 set-up (reference wheel, uncompensated)
    # drifts toward its lower bound
    exp = experiment(["estimator.beta=0"], source="fused")
    gentle = braking(2.0 / (MU_S * GRAVITY), 1.0)
    mean, se = fleet_theta(exp, gentle, 1.0, 8.0)
    assert abs(mean - 1) < 0.05 - 4 * se
    wave1 = experiment(["sensors.speed_source=reference_wheel", "estimator.beta=0"])
    mean, se = fleet_theta(wave1, gentle, 1.0, 8.0, compensated=False)
    assert mean < 0.9 + 4 * se


# ------------------------------------------------------------------ change detection


def dry_to_ice(exp, onboard=None, n=40, change=3.0):
    """Braking at 0.8·μ_ice·g (below the ice's peak) on the dry road, which turns to ice at
    `change` [s]: the times after the change at which each vehicle is within 10 %."""
    times, history = drive(
        exp, braking(0.8, ICE, start=0.5), lambda t0: ICE if t0 >= change else 1.0, 6.0,
        n=n, v0=20.0, onboard=onboard,
    )  # fmt: skip
    after = times > change + 1e-9
    within = np.abs(theta_local(history)[after] / ICE - 1) <= 0.1
    first = np.where(within.any(axis=0), times[after][np.argmax(within, axis=0)] - change, np.inf)
    return first, history


def test_change_detection_learns_the_ice_within_half_a_second():
    exp = experiment(["estimator.beta=0"], source="fused")
    first, history = dry_to_ice(exp)
    assert np.median(first) <= 0.5
    assert np.all(history[-1]["alarms_local"] >= 1)
    # the step's flag, which restarts a map visit (model.md §12), marks the steps that alarmed
    counts = column(history, "alarms_local")
    grew = np.diff(counts, axis=0, prepend=np.zeros_like(counts[:1])) > 0
    np.testing.assert_array_equal(column(history, "step_alarm"), grew)
    onboard = Onboard(exp)
    onboard.estimator = onboard.estimator._replace(cusum_threshold=math.inf)  # no detection
    slow, history = dry_to_ice(exp, onboard)
    assert np.median(slow) >= np.median(first) + 0.5
    assert np.all(history[-1]["alarms_local"] == 0)
    assert not column(history, "step_alarm").any()


def test_no_alarm_while_the_road_stays_the_same():
    exp = experiment(["estimator.beta=0"], source="fused")
    _, history = drive(exp, braking(0.8, SNOW), SNOW, 10.0, n=40)
    assert history[-1]["alarms_local"].sum() <= 1  # ≈ 4000 informative blocks


# ------------------------------------------------------------------ uncertainty


def test_standard_deviation_covers_the_error_and_follows_the_residuals():
    # ice braking with the default noise: the 95 % interval of θ̂ covers θ for 90–100 % of
    # the vehicles; told that the noise is 4× lower than it is, the estimator's P is 16×
    # too small, and the residual scale κ puts the sd back (model.md §11)
    exp = experiment(["estimator.beta=0"], source="fused")
    for optimism in (1.0, 16.0):
        onboard = Onboard(exp)
        noise_var = onboard.estimator.noise_var / optimism
        onboard.estimator = onboard.estimator._replace(noise_var=noise_var)
        _, history = drive(exp, braking(0.8, ICE), ICE, 3.0, n=200, onboard=onboard)
        last = history[-1]
        covered = np.abs(last["theta_local"] - ICE) <= 1.96 * last["theta_local_sd"]
        assert 0.9 <= covered.mean() <= 1.0
        scale = last["scale_num"] / last["scale_den"]
        assert np.median(scale) == pytest.approx(optimism, rel=0.5)
    assert np.all(history[0]["theta_local_sd"] > 1.0)  # the prior: sd ≈ √P0
    # κ starts at 1 with the weight of 10 blocks (model.md §11, uncertainty)
    rows = Onboard(exp).new_rows(np.full(3, 20.0), 1.0)
    np.testing.assert_array_equal([rows.scale_num, rows.scale_den], np.full((2, 3), 10.0))


def test_step_sums_are_the_used_block():
    # what the map receives (model.md §12): the informative step's I, J, n
    exp = experiment(["estimator.beta=0"], source="fused")
    _, history = drive(exp, braking(0.8, ICE), ICE, 2.0, n=20)
    used = column(history, "excited")
    a, b = column(history, "step_a"), column(history, "step_b")
    assert used[:5].sum() == 0 and used[-5:].all()
    assert np.all(a[~used] == 0) and np.all(column(history, "step_n")[used] == 100)
    assert np.median(b[used] / a[used]) == pytest.approx(ICE, rel=0.02)


# ------------------------------------------------------------------ the facade


def test_vehicles_do_not_interact():
    exp = experiment(CALM)
    _, together = drive(exp, braking(0.9, SNOW), SNOW, 2.0, n=3)
    _, alone = drive(exp, braking(0.9, SNOW), SNOW, 2.0, n=1)
    for joint, single in zip(together, alone, strict=True):
        for name in ("z", "omega", "v_tyre", "theta_local", "p_local", "theta_local_sd"):
            np.testing.assert_allclose(joint[name], single[name][0], rtol=1e-13)


def test_same_seed_gives_bit_identical_results():
    exp = experiment()
    _, first = drive(exp, braking(0.9, SNOW), SNOW, 1.0, seed=7)
    _, second = drive(exp, braking(0.9, SNOW), SNOW, 1.0, seed=7)
    _, other = drive(exp, braking(0.9, SNOW), SNOW, 1.0, seed=8)
    for name in first[-1]:
        np.testing.assert_array_equal(first[-1][name], second[-1][name])
    assert not np.array_equal(first[-1]["theta_local"], other[-1]["theta_local"])


def test_vehicle_braking_to_a_stop_stays_at_rest():
    _, history = drive(experiment(), braking(0.9, 1.0, start=0.0), 1.0, 3.0, n=2, v0=5.0)
    last = history[-1]
    assert np.all(np.isfinite(last["omega"])) and np.all(last["omega"] >= 0.0)
    assert np.all(np.abs(last["omega"]) < 0.05) and np.all(last["v_tyre"] < 0.01)
    assert np.all(np.isfinite(last["theta_local"]))


def test_a_bank_without_a_prior_counts_its_whole_information_as_data():
    # a scheme may lend (θ̂, P) alone: an alarm then restarts it at P0, like the local estimate
    exp = experiment(["estimator.beta=0"], source="fused")
    onboard = Onboard(exp)
    n = 6
    state = onboard.new_rows(np.full(n, 20.0), exp.theta0)
    faults = onboard.new_faults([f"v{i}" for i in range(n)], np.random.default_rng(0))
    bank = RlsBank(np.full(n, exp.theta0), np.full(n, exp.estimator.p0))
    rng, accel, v = np.random.default_rng(1), braking(0.8, ICE, start=0.0), np.full(n, 20.0)
    for k in range(20):
        a = np.full(n, accel(k * DT))
        onboard.advance(state, faults, v, a, np.full(n, ICE), k * DT, DT, rng, bank=bank)
        v += a * DT
    np.testing.assert_allclose(bank.theta, state.theta_local, rtol=0.02)
    assert bank.theta_prior is None and np.all(np.isfinite(state.theta_bank_sd))


def test_state_rows_concatenate_like_the_fleet_table_does():
    exp = config.load(None)
    onboard = Onboard(exp)
    first = onboard.new_rows(np.array([20.0, 30.0]), 1.0)
    second = onboard.new_rows(np.array([10.0]), np.array([1.5]))
    assert all(column.shape == (2,) for column in first)
    assert first.theta_local.dtype == np.float64 and first.excited.dtype == np.bool_
    assert first.alarms_local.dtype == np.int64
    assert first.p_local[0] == exp.estimator.p0 and second.theta_local[0] == 1.5
    joined = append_rows(first, second)
    faults = onboard.new_faults(["a", "b", "c"], np.random.default_rng(0))
    speeds, theta = np.array([20.0, 30.0, 10.0]), np.array([1.0, 3.0, 2.0])
    onboard.advance(joined, faults, speeds, np.zeros(3), theta, 0.0, DT, np.random.default_rng(0))
    assert all(np.all(np.isfinite(getattr(joined, n))) for n in ("omega", "z", "zhat", "v_tyre"))
    empty = onboard.new_rows(np.empty(0), 1.0)
    no_faults = onboard.new_faults([], np.random.default_rng(0))
    onboard.advance(empty, no_faults, [], [], [], 0.1, DT, np.random.default_rng(0))


def test_rows_that_are_not_active_are_held_and_the_others_advance_as_alone():
    """A vehicle on no lane (no road under it) keeps its state; the others are not affected."""
    exp = config.load(None, CALM)
    onboard = Onboard(exp)
    speeds, brake = np.array([25.0, 20.0, 15.0]), np.array([-3.0, -3.0, -3.0])
    theta = np.array([3.0, np.nan, 3.0])
    faults = onboard.new_faults(["a", "b", "c"], np.random.default_rng(0))
    held = onboard.new_rows(speeds, 1.0)
    alone, alone_faults = onboard.new_rows(speeds[[0, 2]], 1.0), take_rows(faults, [0, 2])
    bank = RlsBank(np.ones(3), np.full(3, 1e2), np.ones(3), np.full(3, 1e-2))
    bank_alone = RlsBank(np.ones(2), np.full(2, 1e2), np.ones(2), np.full(2, 1e-2))
    before = held.omega.copy()
    active = np.isfinite(theta)
    for k in range(5):  # noise-free sensors: nothing is drawn, so the two runs see the same
        t0, rng = k * DT, np.random.default_rng(k)
        onboard.advance(held, faults, speeds, brake, theta, t0, DT, rng, bank=bank, active=active)
        onboard.advance(alone, alone_faults, speeds[[0, 2]], brake[[0, 2]], theta[[0, 2]], t0,
                        DT, rng, bank=bank_alone)  # fmt: skip
    assert held.omega[1] == before[1] and held.theta_local[1] == 1.0 and bank.theta[1] == 1.0
    np.testing.assert_array_equal(held.theta_local[[0, 2]], alone.theta_local)
    np.testing.assert_array_equal(bank.theta[[0, 2]], bank_alone.theta)
    np.testing.assert_array_equal(held.z[[0, 2]], alone.z)


def test_new_faults_mark_the_listed_vehicles():
    faults = ['sensors.faults=[{kind = "stuck", vehicles = ["b"], value = 3.0}]']
    onboard = Onboard(config.load(None, faults))
    rows = onboard.new_faults(["a", "b", "c"], np.random.default_rng(0))
    assert np.isnan(rows.speed_stuck[[0, 2]]).all() and rows.speed_stuck[1] == 3.0


def test_rejects_steps_that_are_not_whole_substeps():
    with pytest.raises(BadInput, match=r"^scenario\.step_length_s"):
        load_experiment(None, ["scenario.step_length_s=0.0375"])
    with pytest.raises(ValueError, match="substep"):
        Onboard(config.load(None, ["scenario.step_length_s=0.0375"]))
    onboard = Onboard(config.load(None))
    state = onboard.new_rows(np.array([20.0]), 1.0)
    faults = onboard.new_faults(["a"], np.random.default_rng(0))
    with pytest.raises(ValueError, match="substep"):
        onboard.advance(state, faults, [20.0], [0.0], [1.0], 0.0, 0.0105, np.random.default_rng(0))
