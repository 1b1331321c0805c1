"""Plant + sensors + estimator through the facade the co-simulation calls (SPEC §4, §5, §9)."""

import numpy as np
import pytest

from coopest import config
from coopest.errors import BadInput
from coopest.onboard import Onboard
from coopest.physics import lugre, wheel
from coopest.physics.wheel import GRAVITY

DT = 0.1
SNOW = 3.0  # θ for μ_max = 0.3


def drive(
    overrides=(), theta=SNOW, brake_from=0.5, duration=2.0, fraction=0.9, n=4, seed=1, v0=25.0
):
    """n vehicles on a road of factor θ: cruise, then brake at fraction·μ_max·g from
    `brake_from` on. Returns the times and the state after each SUMO step."""
    exp = config.load(None, list(overrides))
    onboard = Onboard(exp)
    state = onboard.new_state(n, np.full(n, v0), np.full(n, theta), exp.theta0)
    rng = np.random.default_rng(seed)
    v, history = np.full(n, v0), []
    for k in range(round(duration / DT)):
        t0 = k * DT
        a = np.full(n, -fraction * exp.tyre.mu_s / theta * GRAVITY if t0 >= brake_from else 0.0)
        onboard.advance(state, v, a, np.full(n, theta), t0, DT, rng)
        v = np.maximum(v + a * DT, 0.0)
        history.append({name: column.copy() for name, column in state.items()})
    return np.arange(1, len(history) + 1) * DT, history


def theta_local(history):
    return np.array([s["theta_local"] for s in history])


def test_braking_on_snow_identifies_theta_within_one_second():
    times, history = drive()
    estimate = theta_local(history)
    within = np.abs(estimate / SNOW - 1) < 0.05
    first = np.argmax(within.all(axis=1))
    assert within.all(axis=1)[first] and times[first] - 0.5 <= 1.0
    assert within[first:].all()  # and it stays there while braking
    assert np.all(estimate[times <= 0.5] == 1.0)  # nothing learnt while cruising
    np.testing.assert_array_equal(theta_local(history), [s["theta_coop"] for s in history])


def test_paper_preset_freezes_the_estimate():
    _, history = drive(["estimator.preset=paper"])
    np.testing.assert_allclose(theta_local(history), 1.0, atol=1e-3)  # SPEC §9.2


def test_cruising_vehicle_holds_its_prior():
    _, history = drive(brake_from=np.inf, duration=10.0, n=20)
    np.testing.assert_allclose(theta_local(history)[-1], 1.0, atol=1e-3)
    assert np.mean([s["excited"].mean() for s in history]) < 0.05


@pytest.mark.parametrize(("in_model", "biased"), [(False, True), (True, False)])
def test_kappa_term_in_the_plant_must_be_in_the_model(in_model, biased):
    _, history = drive(["tyre.kappa=4.7", f"estimator.kappa_in_model={str(in_model).lower()}"])
    error = np.abs(theta_local(history)[-1] / SNOW - 1)
    assert np.all(error > 0.2) if biased else np.all(error < 0.05)


def test_speed_bias_ruins_the_estimate():
    # SPEC §4: a slip error of +10 mm/s (v measured 10 mm/s low) pins θ̂ at its lower bound
    _, history = drive(["sensors.speed_bias=-0.01"], duration=3.5)
    assert np.all(theta_local(history)[-1] < 1.0)


def test_kernel_plant_is_the_tested_wheel_step():
    # exact sensors: the on-board plant must be wheel.wheel_step applied every 1 ms
    overrides = ["sensors.speed_source=exact", "sensors.accel_sigma=0"]
    _, history = drive(overrides, n=1, duration=1.0)
    exp = config.load(None, overrides)
    p = lugre.TyreConstants.of(exp.tyre)
    w = wheel.WheelConstants.of(exp.wheel, exp.tyre, exp.road.brake_margin)
    a, v0, z, vr = -0.9 * 0.3 * GRAVITY, 25.0, 0.0, 0.0
    for k in range(1000):
        accel = a if k >= 500 else 0.0
        v_start = v0 + (a * (k - 500) * 1e-3 if k >= 500 else 0.0)
        c, dc = lugre.relaxation(vr, vr + v_start, SNOW, p)
        z, vr = wheel.wheel_step(
            z,
            vr,
            c,
            dc,
            v_start + accel * 1e-3,
            accel,
            wheel.pe_torque((k + 1) * 1e-3, exp.wheel),
            1e-3,
            p,
            w,
        )
        if (k + 1) % 100 == 0:
            state = history[(k + 1) // 100 - 1]
            assert state["z"][0] == pytest.approx(z, rel=1e-9, abs=1e-15)
            assert state["vr"][0] == pytest.approx(vr, rel=1e-8, abs=1e-12)


def test_vehicles_do_not_interact():
    overrides = ["sensors.speed_source=exact", "sensors.accel_sigma=0"]
    _, together = drive(overrides, n=3)
    _, alone = drive(overrides, n=1)
    for joint, single in zip(together, alone, strict=True):
        for name in ("z", "omega", "theta_local", "P_local"):
            np.testing.assert_allclose(joint[name], single[name][0], rtol=1e-13)


def test_same_seed_gives_bit_identical_results():
    _, first = drive(seed=7, duration=1.0)
    _, second = drive(seed=7, duration=1.0)
    _, other = drive(seed=8, duration=1.0)
    for name in first[-1]:
        np.testing.assert_array_equal(first[-1][name], second[-1][name])
    assert not np.array_equal(first[-1]["theta_local"], other[-1]["theta_local"])


def test_vehicle_braking_to_a_stop_stays_at_rest():
    _, history = drive(brake_from=0.0, duration=3.0, fraction=0.9, theta=1.0, v0=5.0, n=2)
    last = history[-1]
    assert np.all(np.isfinite(last["omega"])) and np.all(last["omega"] >= 0.0)
    assert np.all(np.abs(last["omega"]) < 0.05)
    assert np.all(np.isfinite(last["theta_local"]))


def test_state_rows_concatenate_like_the_fleet_table_does():
    exp = config.load(None)
    onboard = Onboard(exp)
    first = onboard.new_state(2, np.array([20.0, 30.0]), np.array([1.0, 3.0]), 1.0)
    second = onboard.new_state(1, 10.0, 2.0, np.array([1.5]))
    assert all(column.shape == (2,) for column in first.values())
    assert first["theta_coop"].dtype == np.float64 and first["excited"].dtype == np.bool_
    assert first["P_local"][0] == exp.estimator.p0 and second["theta_local"][0] == 1.5
    joined = {name: np.concatenate([first[name], second[name]]) for name in first}
    onboard.advance(
        joined,
        np.array([20.0, 30.0, 10.0]),
        np.zeros(3),
        np.array([1.0, 3.0, 2.0]),
        0.0,
        DT,
        np.random.default_rng(0),
    )
    assert all(np.all(np.isfinite(joined[n])) for n in ("omega", "z", "zhat", "theta_local"))
    onboard.advance(
        {name: column[:0] for name, column in joined.items()},
        [],
        [],
        [],
        0.1,
        DT,
        np.random.default_rng(0),
    )


def test_assign_faults_marks_new_rows():
    faults = ['sensors.faults=[{kind = "stuck", vehicles = ["b"], value = 3.0}]']
    onboard = Onboard(config.load(None, faults))
    state = onboard.new_state(3, 20.0, 1.0, 1.0)
    onboard.assign_faults(state, ["a", "b", "c"], np.random.default_rng(0))
    assert np.isnan(state["speed_stuck"][[0, 2]]).all() and state["speed_stuck"][1] == 3.0


def test_rejects_steps_that_are_not_whole_substeps():
    with pytest.raises(BadInput, match=r"scenario\.step_length_s"):
        Onboard(config.load(None, ["scenario.step_length_s=0.0375"]))
    onboard = Onboard(config.load(None))
    state = onboard.new_state(1, 20.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="substep"):
        onboard.advance(state, [20.0], [0.0], [1.0], 0.0, 0.0105, np.random.default_rng(0))
