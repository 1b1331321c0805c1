"""Ego MPC, model.md §14: speed to sight along a friction preview, the lateral hypotheses
(keep / left / right, each its own convex problem) of which the cheapest feasible one wins, and
the contingency plan — checked against theory, against the problems written out afresh in
cvxpy and solved by Clarabel, and in closed loops of the MPC's own point-mass model.
"""

import dataclasses
import math
import subprocess
import sys
from collections import Counter

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopest.config import MpcConfig
from coopest.control.mpc import (
    FALLBACK,
    INFEASIBLE,
    KEEP,
    KEEP_OUT_PENALTY,
    LEFT,
    OPTIMAL,
    RIGHT,
    EgoMpc,
    MpcConstants,
    advance,
    keep_out_half_planes,
    longitudinal_safety_distance,
    speed_to_sight,
)
from coopest.physics.wheel import GRAVITY

DT = 0.1
ETA = 0.9
CONSTANTS = MpcConstants(brake_margin=ETA)  # R_sense = 200 m
WIDTH = 3.2  # lane width [m]
TOL = 1e-5  # constraint tolerance (Clarabel tol = 1e-7 on data of order 10–100)


@pytest.fixture(scope="module")
def mpc():
    return EgoMpc(CONSTANTS, DT)


def sight_bound(c: MpcConstants, preview):
    """The model.md §14 bound √(2·η·μ̂_k·g·(R_sense − LSx0)) [m/s] of every step."""
    return np.sqrt(2 * c.brake_margin * preview * GRAVITY * (c.sensing_range_m - c.lsx0_m))


def speed_bounds(c: MpcConstants, vx0, preview):
    """v̄_k of the module doc, written out: the speed from which braking at η·μ̂_k·g after one
    period Δt of reaction stops within R_sense − LSx0 (v·Δt + v²/(2a) = D), not above vx_max,
    and where braking at 90 % of the circle cannot reach it yet, the speed that does."""
    a = c.brake_margin * GRAVITY * np.asarray(preview)
    d = c.sensing_range_m - c.lsx0_m
    stop_within = a * (np.sqrt(DT**2 + 2 * d / a) - DT)
    catch_up = vx0 - 0.9 * DT * np.cumsum(a)
    return np.maximum(np.minimum(c.vx_max_mps, stop_within), catch_up)


def lane_targets(y: float, lanes: int) -> dict[str, float]:
    """Hypothesis → lane centre [m] for an ego at y on a road of `lanes` lanes."""
    lane = min(max(int(y // WIDTH), 0), lanes - 1)
    options = {KEEP: lane, LEFT: lane + 1, RIGHT: lane - 1}
    return {name: (i + 0.5) * WIDTH for name, i in options.items() if 0 <= i < lanes}


def keep_out_rows(c: MpcConstants, state, ref, y_ref, obstacles, preview):
    """The keep-out rows (nx, ny, nv, r), each (n, H), of the vehicles within the sensing
    range (fewer than max_obstacles here, so all of them count), predicted at constant
    velocity, about the reference `ref`: a vehicle in the lane (its centre within LSy of
    y_ref) about the reference moved onto its line (it is followed), another about the
    reference at least 0.01·LSy on the lane's side of it (it is passed)."""
    obstacles = np.asarray(obstacles, float).reshape(-1, 4)
    near = obstacles[np.hypot(*(obstacles[:, :2] - state[:2]).T) <= c.sensing_range_m]
    assert len(near) < c.max_obstacles
    t = DT * np.arange(1, c.horizon + 1)
    predicted = near[:, None, :2] + t[None, :, None] * near[:, None, 2:]
    refs = np.repeat(ref[None, 1:], len(near), axis=0)
    centre = predicted[..., 1]
    side = np.sign(y_ref - centre)
    passed = centre + side * np.maximum(side * (refs[..., 1] - centre), 0.01 * c.lsy_m)
    refs[..., 1] = np.where(np.abs(centre - y_ref) < c.lsy_m, centre, passed)
    mu = c.brake_margin * np.asarray(preview)
    return keep_out_half_planes(refs, predicted, near[:, 2], mu, c.lsx0_m, c.lsy_m)


def independent_plan(c: MpcConstants, state, preview, y_ref, v_ref, y_bounds, rows, hard=False):
    """One hypothesis' problem written out afresh for these data — absolute frame, the states
    x_0…x_H and the inputs as variables, no Parameters — and solved by Clarabel through cvxpy:
    (cost, states) of its optimum, or None when no plan keeps out of the keep-outs
    (infeasible, or a keep-out entered by more than keep_out_slack_m). `hard`: the keep-out
    rows as hard constraints, without the controller's softening and its penalty."""
    h = c.horizon
    a = np.eye(4)
    a[0, 2] = a[1, 3] = DT
    b = np.array([[DT**2 / 2, 0.0], [0.0, DT**2 / 2], [DT, 0.0], [0.0, DT]])
    states, inputs = cp.Variable((h + 1, 4)), cp.Variable((h, 2))
    y, vx, vy = states[1:, 1], states[1:, 2], states[1:, 3]
    constraints = [
        states[0] == state,
        states[1:] == states[:-1] @ a.T + inputs @ b.T,
        cp.norm(inputs, 2, axis=1) <= c.brake_margin * GRAVITY * np.asarray(preview),
        vx >= 0,
        vx <= speed_bounds(c, state[2], preview),
        cp.abs(vy) <= np.tan(c.beta_max_rad) * vx,
        y >= y_bounds[0] + c.road_lsy_m,
        y <= y_bounds[1] - c.road_lsy_m,
    ]
    cost = (
        c.alpha_y * cp.sum_squares(y - y_ref)
        + c.w_v * cp.sum_squares(vx - v_ref)
        + c.s_ax * cp.sum_squares(inputs[:, 0])
        + c.s_ay * cp.sum_squares(inputs[:, 1])
    )
    nx, ny, nv, r = rows
    slack = cp.Variable(len(nx), nonneg=True)
    if len(nx):
        x = states[1:, 0]
        keep_out = cp.multiply(nx, x[None, :]) + cp.multiply(ny, y[None, :])
        soft = 0 if hard else slack[:, None]
        constraints.append(keep_out + cp.multiply(nv, vx[None, :]) + soft >= r)
        cost += KEEP_OUT_PENALTY * max(c.alpha_y, c.w_v, c.s_ax, c.s_ay) * cp.sum(slack)
    problem = cp.Problem(cp.Minimize(cost), constraints)
    problem.solve(
        solver=cp.CLARABEL, tol_gap_abs=1e-8, tol_gap_rel=1e-8, tol_feas=1e-8, max_iter=500
    )
    if problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        return None
    assert problem.status == cp.OPTIMAL
    if len(nx) and slack.value.max() > c.keep_out_slack_m:
        return None
    return problem.value, states.value


def random_scene(rng):
    """A road of 1–3 lanes, the ego anywhere on it, 0–5 vehicles in range (some stopped),
    μ̂ in [0.1, 1] with a step change along the horizon, v_ref."""
    lanes = int(rng.integers(1, 4))
    state = np.array(
        [
            rng.uniform(0, 500),
            rng.uniform(1.2, lanes * WIDTH - 1.2),
            rng.uniform(5, 35),
            rng.normal(0, 0.3),
        ]
    )
    n = rng.integers(0, 6)
    obstacles = np.column_stack(
        [
            state[0] + rng.uniform(-60, 220, n),
            (rng.integers(0, lanes, n) + 0.5) * WIDTH + rng.normal(0, 0.2, n),
            np.where(rng.random(n) < 0.3, 0.0, rng.uniform(0, 35, n)),
            rng.normal(0, 0.2, n),
        ]
    )
    change_at = rng.integers(0, CONSTANTS.horizon + 1)
    preview = rng.uniform(0.1, 1.0) * np.where(
        np.arange(CONSTANTS.horizon) < change_at, 1.0, rng.uniform(0.3, 1.5)
    )
    return lanes, state, np.minimum(preview, 1.2), rng.uniform(20, 36), obstacles


def moved(obstacles):
    """The vehicles one step on at constant velocity."""
    return obstacles + DT * np.column_stack([obstacles[:, 2:], np.zeros((len(obstacles), 2))])


def test_constants_of_the_config_and_refusals():
    config = MpcConfig()
    constants = MpcConstants.of(config, brake_margin=0.8)
    assert constants.brake_margin == 0.8
    assert constants.horizon == config.horizon and constants.lsx0_m == config.lsx0_m
    assert constants.sensing_range_m == config.sensing_range_m
    # the core's defaults are the [mpc] keys' documented ones (with η = 1: μ̂ has its margin)
    assert MpcConstants() == MpcConstants.of(config)
    for bad in (
        {"horizon": 0},
        {"horizon": 2.5},
        {"max_obstacles": 0},
        {"vx_max_mps": 0.0},
        {"lsy_m": -1.0},
        {"tol": math.nan},
        {"w_v": -1.0},
        {"beta_max_rad": 1.6},
        {"sensing_range_m": 10.0},  # not beyond LSx0: no speed to sight
        {"brake_margin": 0.0},
        {"brake_margin": 1.1},
    ):
        name = next(iter(bad))
        with pytest.raises(ValueError, match=name):
            MpcConstants(**bad)


def test_control_does_not_import_the_config_at_run_time():
    code = "import sys, coopest.control.mpc; assert 'coopest.config' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


@given(st.floats(0.05, 12.0), st.floats(1.0, 500.0), st.floats(0.0, 1.0))
@settings(max_examples=60, deadline=None)
def test_speed_to_sight_stops_within_the_sight(decel, sight, reaction):
    """v·t + v²/(2a) = D exactly, so v ≤ √(2·a·D), with equality without reaction time."""
    v = speed_to_sight(decel, sight, reaction)
    assert v * reaction + v**2 / (2 * decel) == pytest.approx(sight, rel=1e-9)
    assert v <= np.sqrt(2 * decel * sight) * (1 + 1e-12)
    assert speed_to_sight(decel, sight) == pytest.approx(np.sqrt(2 * decel * sight), rel=1e-12)


def test_speed_to_sight_bound_holds_on_random_scenes(mpc):
    """40 random scenes with a friction preview, half of them on even friction starting just
    below the bound with v_ref above it:
    every planned speed keeps v·Δt + v²/(2·a_k) ≤ R_sense − LSx0, hence
    vx_k ≤ √(2·η·μ̂_k·g·(R_sense − LSx0)), wherever braking at 90 % of the circle reaches that
    bound, and brakes at least that hard where it does not; every input (of the contingency
    plans too) keeps the circle a_k = η·μ̂_k·g of its step."""
    rng = np.random.default_rng(5)
    sight = CONSTANTS.sensing_range_m - CONSTANTS.lsx0_m
    active = catching_up = planned = 0
    for i in range(40):
        lanes, state, preview, v_ref, obstacles = random_scene(rng)
        if i % 2:
            preview = np.full_like(preview, preview[0])
            state[2] = speed_to_sight(ETA * GRAVITY * preview[0], sight, DT) - rng.uniform(0, 1)
            v_ref = state[2] + 5
        a = ETA * GRAVITY * preview
        stop_within = speed_to_sight(a, sight, DT)
        mpc.reset()
        result = mpc.plan(state, preview, v_ref, obstacles, lanes, WIDTH)
        assert (np.hypot(*result.inputs.T) <= a * (1 + 1e-6) + TOL).all()
        if result.status != OPTIMAL:  # the contingency plan: braking (tested on its own)
            continue
        planned += 1
        vx = result.states[1:, 2]
        reachable = state[2] - 0.9 * DT * np.cumsum(a)
        meets = reachable <= np.minimum(stop_within, CONSTANTS.vx_max_mps)
        assert (vx[meets] <= sight_bound(CONSTANTS, preview)[meets] + TOL).all()
        stopping = vx * DT + vx**2 / (2 * a)
        assert (stopping[meets] <= sight + TOL).all()
        assert (vx[~meets] <= reachable[~meets] + TOL).all()
        active += bool((stopping[meets] > sight - 1e-3).any())
        catching_up += (~meets).any()
    assert planned >= 20 and active >= 5 and catching_up >= 3, (planned, active, catching_up)


def test_the_chosen_hypothesis_is_the_cheapest_feasible_of_independently_solved_problems(mpc):
    """Random scenes, each planned twice (cold, then about the first plans): each hypothesis'
    problem is written out afresh in cvxpy about the reference the controller linearises it
    at, with every vehicle in range, and solved by Clarabel; the controller's plan is the
    cheapest feasible one (same cost, same plan) and its fallback comes exactly when none is
    feasible (no plan is non-optimal otherwise)."""
    rng = np.random.default_rng(11)
    chosen = Counter()
    for _ in range(30):
        lanes, state, preview, v_ref, obstacles = random_scene(rng)
        mpc.reset()
        for _ in range(2):
            independent = {}
            for name, y_ref in lane_targets(state[1], lanes).items():
                ref = mpc.reference(state, y_ref, v_ref)
                rows = keep_out_rows(CONSTANTS, state, ref, y_ref, obstacles, preview)
                road = (0.0, lanes * WIDTH)
                solved = independent_plan(CONSTANTS, state, preview, y_ref, v_ref, road, rows)
                if solved is not None:
                    independent[name] = solved
            result = mpc.plan(state, preview, v_ref, obstacles, lanes, WIDTH)
            chosen[result.hypothesis] += 1
            assert set(result.costs) == set(lane_targets(state[1], lanes))
            if not independent:
                assert (result.status, result.hypothesis) == (INFEASIBLE, FALLBACK)
            else:
                best = min(cost for cost, _ in independent.values())
                assert result.status == OPTIMAL
                assert result.cost == pytest.approx(best, rel=1e-6)
                cost, states = independent[result.hypothesis]
                assert cost == pytest.approx(best, rel=1e-6)
                np.testing.assert_allclose(result.states, states, atol=1e-3)
            state = advance(state, (result.ax, result.ay), DT)
            obstacles = moved(obstacles)
    assert min(chosen[h] for h in (KEEP, LEFT, RIGHT, FALLBACK)) >= 2, chosen


def test_the_bound_and_the_slots_do_not_change_the_plan():
    """Skipping the hypotheses whose lower bound cannot win, and solving with only the
    obstacles that matter first, give the plan of solving every hypothesis with every slot."""
    rng = np.random.default_rng(2)
    variants = {
        (bound, slots): EgoMpc(CONSTANTS, DT, bound=bound, slots=slots)
        for bound in (True, False)
        for slots in (True, False)
    }
    pruned = lower_bounds = tight = 0
    for _ in range(40):
        lanes, state, preview, v_ref, obstacles = random_scene(rng)
        results = {}
        for key, variant in variants.items():
            variant.reset()
            results[key] = variant.plan(state, preview, v_ref, obstacles, lanes, WIDTH)
        full = results[False, False]
        assert not any(math.isnan(c) for c in full.costs.values())
        # the pruning's lower bound (with this step's speed bounds) is below each optimum
        exhaustive = variants[False, False]
        road = (0.0, lanes * WIDTH)
        vx_upper = exhaustive._prepare(state, preview, v_ref, obstacles, road).vx_upper
        for name, y_ref in lane_targets(state[1], lanes).items():
            bound = exhaustive._unconstrained.lower_bound(state, y_ref, v_ref, vx_upper)
            assert bound <= full.costs[name] * (1 + 1e-6) + 1e-9, (name, bound, full.costs)
            lower_bounds += 1
            tight += bound > 0.5 * full.costs[name]
        for result in results.values():
            assert (result.status, result.hypothesis) == (full.status, full.hypothesis)
            assert result.cost == pytest.approx(full.cost, rel=1e-6)
            np.testing.assert_allclose(result.states, full.states, atol=1e-3)
            for name, cost in result.costs.items():  # skipped: could not have won
                if math.isnan(cost):
                    assert full.costs[name] >= full.cost * (1 - 1e-9)
                    pruned += 1
        assert full.solves == len(full.costs)  # every hypothesis solved once, all slots
        pruning = results[True, True]
        solved = sum(not math.isnan(cost) for cost in pruning.costs.values())
        assert solved <= pruning.solves <= full.solves  # at least once each it did not skip
    assert pruned >= 10
    assert tight > lower_bounds / 4  # the bound is not trivially small


def drive(mpc, state, preview, v_ref, obstacles, lanes, steps):
    """The point-mass model (coopest.control.mpc.advance) under plan() for `steps` steps, the
    vehicles at constant velocity: the states (steps + 1, 4), the results and the vehicles'
    positions at every step."""
    states, results, others = [np.asarray(state, float)], [], [np.asarray(obstacles, float)]
    for _ in range(steps):
        result = mpc.plan(states[-1], preview, v_ref, others[-1], lanes, WIDTH)
        results.append(result)
        states.append(advance(states[-1], (result.ax, result.ay), DT))
        others.append(moved(others[-1]))
    return np.array(states), results, np.array(others)


def keep_out_depth(states, obstacle, mu):
    """|q| of eq. 29 (LSx of eqs. 30–31 at the ego's speed, a_xmin = η·μ̂·g) to one vehicle at
    every step: below 1 inside its keep-out."""
    xr, yr = (states[:, :2] - obstacle[:, :2]).T
    front = longitudinal_safety_distance(states[:, 2], obstacle[:, 2], ETA * mu, CONSTANTS.lsx0_m)
    return np.hypot(xr / np.where(xr <= 0, front, CONSTANTS.lsx0_m), yr / CONSTANTS.lsy_m)


@pytest.mark.parametrize("seed", range(6))
def test_dry_road_obstacle_ahead_and_a_free_left_lane_changes_lane_without_braking(seed):
    """A vehicle stopped or slow in the ego's lane, seen within the sensing range, the lane to
    the left free, dry road: the ego changes to the left lane and passes it, never slower than
    half of v_ref and never inside its keep-out, every step optimal."""
    rng = np.random.default_rng(seed)
    v_ref, lanes = rng.uniform(25, 33), int(rng.integers(2, 4))
    obstacle = [rng.uniform(100, 190), 0.5 * WIDTH, rng.choice([0.0, rng.uniform(0, 10)]), 0.0]
    mpc = EgoMpc(CONSTANTS, DT)
    states, results, others = drive(
        mpc, [0.0, 0.5 * WIDTH, v_ref, 0.0], 0.8, v_ref, [obstacle], lanes, 200
    )
    hypotheses = [r.hypothesis for r in results]
    assert LEFT in hypotheses and FALLBACK not in hypotheses
    assert {r.status for r in results} == {OPTIMAL}
    assert states[:, 2].min() >= 0.5 * v_ref
    assert keep_out_depth(states, others[:, 0], 0.8).min() >= 1 - 1e-3
    assert states[-1, 0] > others[-1, 0, 0] + CONSTANTS.lsx0_m  # passed
    assert abs(states[-1, 1] - 1.5 * WIDTH) < 0.1  # in the left lane


@pytest.mark.parametrize("seed", range(6))
def test_ice_obstacle_ahead_changes_lane_or_stops_never_entering_the_keep_out(seed):
    """μ = 0.1 all along, a vehicle stopped in the ego's lane beyond its keep-out (mostly
    beyond the sensing range, seen first at 200 m), one or two lanes: the ego either passes
    in the left lane or stops behind it, and is never inside its keep-out; every step is an
    optimal plan or the explicit fallback."""
    rng = np.random.default_rng(seed)
    lanes, v0 = 1 + seed % 2, rng.uniform(10, 18)
    gap = longitudinal_safety_distance(v0, 0.0, ETA * 0.1, CONSTANTS.lsx0_m)
    obstacle = [rng.uniform(gap + 1, 400), 0.5 * WIDTH, 0.0, 0.0]
    mpc = EgoMpc(CONSTANTS, DT)
    states, results, others = drive(
        mpc, [0.0, 0.5 * WIDTH, v0, 0.0], 0.1, 30.0, [obstacle], lanes, 700
    )
    assert keep_out_depth(states, others[:, 0], 0.1).min() >= 1 - 1e-3
    for result in results:
        assert (result.status == OPTIMAL) == (result.hypothesis != FALLBACK)
    if states[-1, 0] > obstacle[0] + CONSTANTS.lsx0_m:  # passed
        assert lanes == 2 and abs(states[-1, 1] - 1.5 * WIDTH) < 0.1
    else:
        assert states[-1, 2] < 0.05 and states[-1, 0] < obstacle[0]  # stopped behind it


def test_after_a_fallback_each_lane_is_linearised_about_its_own_plan():
    """An earlier version linearised the keep-out about the fallback's braking plan, straight
    behind the vehicle, so the ego kept braking where a lane change was the answer. After a
    fallback each hypothesis is linearised about its own (relaxed) plan — the left one heads
    for the left lane — and a vehicle stopped in the ego's lane with the left lane free gives
    a lane change."""
    mpc = EgoMpc(CONSTANTS, DT)
    state = np.array([0.0, 0.5 * WIDTH, 25.0, 0.0])
    hemmed_in = np.array([[0.0, 0.5 * WIDTH, 20.0, 0.0]])  # at the ego's own position
    fallback = mpc.plan(state, 0.8, 25.0, hemmed_in, 2, WIDTH)
    assert (fallback.status, fallback.hypothesis) == (INFEASIBLE, FALLBACK)
    for y_ref in (0.5 * WIDTH, 1.5 * WIDTH):
        assert np.abs(mpc.reference(state, y_ref, 25.0) - fallback.states).max() > 1.0
    assert mpc.reference(state, 1.5 * WIDTH, 25.0)[-1, 1] > WIDTH  # beyond the lane line
    stopped = np.array([[60.0, 0.5 * WIDTH, 0.0, 0.0]])
    result = mpc.plan(state, 0.8, 25.0, stopped, 2, WIDTH)
    assert (result.status, result.hypothesis, result.lane) == (OPTIMAL, LEFT, 1)
    assert result.y_ref == 1.5 * WIDTH
    assert result.costs[LEFT] < result.costs[KEEP]


def test_the_contingency_plan_brakes_in_lane_along_the_preview(mpc):
    """In lane (vy damped first) and then braking at η·μ̂_k·g of each step's friction."""
    preview = np.r_[np.full(5, 0.8), np.full(15, 0.1)]
    state = np.array([0.0, 0.5 * WIDTH, 20.0, 0.3])
    mpc.reset()
    result = mpc.plan(state, preview, 20.0, [[0.0, 0.5 * WIDTH, 15.0, 0.0]], 1, WIDTH)
    assert (result.status, result.hypothesis, result.lane) == (INFEASIBLE, FALLBACK, 0)
    a = ETA * GRAVITY * preview
    np.testing.assert_allclose(result.inputs[0], [-np.sqrt(a[0] ** 2 - 9.0), -3.0])
    np.testing.assert_allclose(result.inputs[1:], np.column_stack([-a[1:], np.zeros(19)]))
    np.testing.assert_allclose(result.states[1:, 3], 0.0, atol=1e-12)
    assert result.cost == math.inf and result.costs == {KEEP: math.inf}


@pytest.mark.parametrize(
    ("lanes", "width", "preview", "named"),
    [
        (0, WIDTH, 0.5, "lanes"),
        (2.5, WIDTH, 0.5, "lanes"),
        (2, 0.0, 0.5, "lane_width"),
        (2, -WIDTH, 0.5, "lane_width"),
        (2, math.nan, 0.5, "lane_width"),
        (2, WIDTH, [0.5] * 3, "mu_hat"),
        (2, WIDTH, -0.1, "mu_hat"),
    ],
)
def test_plan_refuses_bad_input(mpc, lanes, width, preview, named):
    with pytest.raises(ValueError, match=named):
        mpc.plan([0.0, 1.6, 20.0, 0.0], preview, 20.0, [], lanes, width)


def test_an_ego_beyond_a_road_edge_plans_from_the_lane_at_that_edge(mpc):
    """Its centre just right of the right edge (y < 0) or left of the left one: the hypotheses
    are those of the outermost lane (keep it, or move one lane inwards)."""
    for y, hypotheses in ((-0.3, {KEEP, LEFT}), (3 * WIDTH + 0.3, {KEEP, RIGHT})):
        mpc.reset()
        result = mpc.plan([0.0, y, 20.0, 0.0], 0.8, 20.0, [], 3, WIDTH)
        assert set(result.costs) == hypotheses, (y, result.costs)


def test_every_command_lies_inside_the_planned_friction_circle(mpc):
    """The first input as commanded, on 60 random scenes: within η·μ̂_0·g to the last bits
    (a plan that leaves the circle by the solver's precision, ≈ 1e-9, is scaled back onto
    it)."""
    rng = np.random.default_rng(5)
    for _ in range(60):
        lanes, state, preview, v_ref, obstacles = random_scene(rng)
        mpc.reset()
        result = mpc.plan(state, preview, v_ref, obstacles, lanes, WIDTH)
        assert math.hypot(result.ax, result.ay) <= ETA * preview[0] * GRAVITY * (1 + 1e-14)


def test_by_default_hypotheses_that_cannot_win_are_not_solved(mpc):
    """The default controller prunes (model.md §14): on random scenes some hypotheses are
    skipped by their lower bound (cost NaN), each skipped one needing no Clarabel solve."""
    rng = np.random.default_rng(8)
    skipped = 0
    for _ in range(40):
        lanes, state, preview, v_ref, obstacles = random_scene(rng)
        mpc.reset()
        result = mpc.plan(state, preview, v_ref, obstacles, lanes, WIDTH)
        pruned = sum(math.isnan(cost) for cost in result.costs.values())
        assert result.solves >= len(result.costs) - pruned
        skipped += pruned
    assert skipped >= 5


def test_the_keep_out_penalty_is_exact_whatever_the_scale_of_the_cost():
    """Every cost weight 1000 times larger, a slower vehicle ahead on a one-lane road that the
    ego must brake for (the keep-out rows bind): the controller's softened problem gives the
    plan of the hard one (its penalty grows with the largest weight, so it stays above the
    rows' multipliers: an exact penalty, module doc)."""
    scaled = dataclasses.replace(CONSTANTS, alpha_y=1e3, w_v=1e3, s_ax=1e3, s_ay=1e3)
    mpc = EgoMpc(scaled, DT)
    state, road, y_ref = np.array([0.0, 1.6, 30.0, 0.0]), (0.0, WIDTH), 0.5 * WIDTH
    for gap, speed, mu in ((70.0, 20.0, 0.8), (90.0, 10.0, 0.6), (120.0, 0.0, 0.9)):
        preview = np.full(scaled.horizon, mu)
        obstacles = np.array([[gap, 1.6, speed, 0.0]])
        mpc.reset()
        ref = mpc.reference(state, y_ref, 30.0)
        rows = keep_out_rows(scaled, state, ref, y_ref, obstacles, preview)
        hard = independent_plan(scaled, state, preview, y_ref, 30.0, road, rows, hard=True)
        free = independent_plan(scaled, state, preview, y_ref, 30.0, road, [r[:0] for r in rows])
        result = mpc.plan(state, preview, 30.0, obstacles, 1, WIDTH)
        assert hard[0] > free[0] * 1.01  # the rows bind
        assert result.status == OPTIMAL
        assert result.cost == pytest.approx(hard[0], rel=1e-5)
