"""Ego MPC (model.md §8, paper eqs. 20–35): constraints, an independent solve, fallback, the
keep-out linearisation against theory, safety.

The plant in the closed-loop tests is the MPC's own model (the exact double integrator), so
what is checked is the controller, not a model mismatch. The lateral hypotheses and speed to
sight (model.md §14) are tested in test_mpc_hypotheses.py.
"""

import dataclasses
import math
import time

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from coopest.config import MpcConfig
from coopest.control.mpc import (
    FALLBACK,
    INFEASIBLE,
    OPTIMAL,
    EgoMpc,
    keep_out_half_planes,
    limit_to_friction_circle,
    longitudinal_safety_distance,
    min_gap,
    min_time_to_collision,
)
from coopest.physics.wheel import GRAVITY

DT = 0.1
ROAD = (0.0, 9.6)  # three 3.2 m lanes, centres 1.6, 4.8, 8.0
CONFIG = MpcConfig()
TOL = 1e-5  # constraint tolerance (Clarabel tol = 1e-7 on data of order 10–100)
NO_OBSTACLES = np.zeros((0, 4))


@pytest.fixture(scope="module")
def mpc():
    return EgoMpc(CONFIG, DT, ROAD)


def step(state, ax, ay):
    """The exact double integrator over DT (written out independently of the module)."""
    x, y, vx, vy = state
    return np.array(
        [x + DT * vx + DT**2 / 2 * ax, y + DT * vy + DT**2 / 2 * ay, vx + DT * ax, vy + DT * ay]
    )


def test_problem_is_dpp(mpc):
    assert mpc.problem.is_dcp(dpp=True)
    assert mpc.problem.is_dpp()


@pytest.mark.parametrize(("mu", "expected"), [(0.9, 28.3), (0.3, 84.9)])
def test_safety_distance_worked_example(mu, expected):
    """A worked example: vx = 30, vS = 20 m/s: dx_min = 28.3 m at μ̂ = 0.9, 84.9 m at 0.3."""
    assert longitudinal_safety_distance(30.0, 20.0, mu, lsx0=0.0) == pytest.approx(
        expected, abs=0.05
    )
    assert longitudinal_safety_distance(30.0, 20.0, mu, lsx0=10.0) == pytest.approx(
        expected + 10.0, abs=0.05
    )


@given(st.floats(0.0, 50.0), st.floats(0.0, 50.0), st.floats(0.05, 1.2), st.floats(0.05, 1.2))
@settings(max_examples=50, deadline=None)
def test_safety_distance_grows_as_friction_falls(vx, vs, mu_a, mu_b):
    low, high = sorted((mu_a, mu_b))
    at_low = longitudinal_safety_distance(vx, vs, low, lsx0=5.0)
    at_high = longitudinal_safety_distance(vx, vs, high, lsx0=5.0)
    assert at_low >= at_high >= 5.0
    if vx <= vs:  # not closing: LSx0 only (eq. 31's max)
        assert at_low == at_high == 5.0


@given(st.floats(-30, 30), st.floats(-30, 30), st.floats(0.05, 1.2))
@settings(max_examples=60, deadline=None)
def test_friction_circle_limit(ax, ay, mu):
    lx, ly = limit_to_friction_circle(ax, ay, mu)
    limit = mu * GRAVITY
    if np.hypot(ax, ay) <= limit:
        assert (lx, ly) == (ax, ay)
    else:
        assert np.hypot(lx, ly) == pytest.approx(limit, rel=1e-12)
        assert lx * ay == pytest.approx(ly * ax, abs=1e-9)  # same direction
        assert lx * ax + ly * ay > 0


def exact_keep_out(xr, yr, vx, v_obstacle, mu, lsx0, lsy):
    """|q| of eq. 29 with LSx of eqs. 30–31, written out: ≥ 1 outside the keep-out of a vehicle
    at the origin (xr, yr: the ego relative to it)."""
    if xr > 0:  # the ego in front of it
        return np.hypot(xr / lsx0, yr / lsy)
    lsx = lsx0 + max((vx**2 - max(v_obstacle, 0.0) ** 2) / (2 * mu * GRAVITY), 0.0)
    return np.hypot(xr / lsx, yr / lsy)


def expansion_speed(xr, yr, v_ref, v_obstacle, mu, lsx0, lsy):
    """The speed the keep-out is expanded at for a lone reference point: its own when it is
    outside (or when no speed puts it on the boundary), else the speed at which it lies on it:
    LSx = |xr|/√(1 − (yr/LSy)²) = LSx0 + (v² − vS²)/(2·μ·g)."""
    if exact_keep_out(xr, yr, v_ref, v_obstacle, mu, lsx0, lsy) >= 1 or xr > 0:
        return v_ref
    boundary = abs(xr) / np.sqrt(max(1 - (yr / lsy) ** 2, 1e-12))
    if boundary < lsx0:
        return v_ref
    return np.sqrt(max(v_obstacle, 0.0) ** 2 + 2 * mu * GRAVITY * (boundary - lsx0))


@given(
    st.floats(-300, 300), st.floats(-6, 6), st.floats(0, 40), st.floats(0, 40), st.floats(0.1, 1.0)
)
@settings(max_examples=80, deadline=None)
def test_linearised_keep_out_lies_outside_the_keep_out(xr, yr, v_ref, v_obstacle, mu):
    """At the expansion speed (the reference's own unless the reference is inside) the row is a
    half-plane tangent to the keep-out (eq. 29 with LSx from eqs. 30–31 in front of the
    obstacle, LSx0 behind it) where the ray from its centre to the reference crosses it, and it
    leaves all of the keep-out out."""
    lsx0, lsy = 10.0, 2.0
    ref = np.array([[xr, yr, v_ref, 0.0]])
    planes = keep_out_half_planes(ref, np.zeros((1, 1, 2)), np.array([v_obstacle]), mu, lsx0, lsy)
    nx, ny, nv, r = (a[0, 0] for a in planes)
    v = expansion_speed(xr, yr, v_ref, v_obstacle, mu, lsx0, lsy)
    front = longitudinal_safety_distance(v, v_obstacle, mu, lsx0)  # ego behind the obstacle
    angle = np.linspace(0, 2 * np.pi, 1441)
    semi_x = np.where(np.cos(angle) <= 0, front, lsx0)
    keep_out = 0.999 * np.array([semi_x * np.cos(angle), lsy * np.sin(angle)])
    assert (nx * keep_out[0] + ny * keep_out[1] + nv * v < r).all()
    lsx = front if xr <= 0 else lsx0
    q = np.array([xr / lsx, yr / lsy])
    if np.hypot(xr, yr) > 1e-6:  # (a reference at the centre is taken as straight behind it)
        tangent = q / np.hypot(*q) * [lsx, lsy]
        assert nx * tangent[0] + ny * tangent[1] + nv * v == pytest.approx(r, abs=1e-9 * lsx)
    assert nv <= 0  # a faster plan needs more room in front of a vehicle (LSx grows with vx)
    if xr > 1e-6:
        assert nv == 0


@given(
    st.floats(-300, 300), st.floats(-6, 6), st.floats(0, 40), st.floats(0, 40), st.floats(0.1, 1.0)
)
@settings(max_examples=80, deadline=None)
def test_linearised_keep_out_is_the_first_order_expansion_of_the_exact_one(
    xr, yr, v_ref, v_obstacle, mu
):
    """The row is φ(p0) + ∇φ(p0)·(p − p0) ≥ 1 for the exact keep-out φ = |q| (x, y, vx) at the
    expansion point p0, divided by |∇_xy φ|: its x, y and vx terms match central differences
    of φ, and at the expansion point it is off by (1 − φ(p0))/|∇_xy φ|; the expansion point of
    a reference inside the keep-out behind the vehicle lies on the boundary (φ = 1)."""
    lsx0, lsy = 10.0, 2.0
    assume(abs(xr) > 1.0 and abs(v_ref - v_obstacle) > 0.5)  # off the kinks of LSx
    v = expansion_speed(xr, yr, v_ref, v_obstacle, mu, lsx0, lsy)
    assume(abs(v - v_obstacle) > 0.5)
    ref = np.array([[xr, yr, v_ref, 0.0]])
    planes = keep_out_half_planes(ref, np.zeros((1, 1, 2)), np.array([v_obstacle]), mu, lsx0, lsy)
    row = np.array([a[0, 0] for a in planes])

    def phi(p):
        return exact_keep_out(*p, v_obstacle, mu, lsx0, lsy)

    p0 = np.array([xr, yr, v])
    steps = 1e-5 * np.maximum(np.abs(p0), 1.0)
    grad = np.array([(phi(p0 + e) - phi(p0 - e)) / (2 * e @ np.ones(3)) for e in np.diag(steps)])
    scale = np.hypot(grad[0], grad[1])
    np.testing.assert_allclose(row[:3], grad / scale, rtol=1e-5, atol=1e-7)
    assert row[:3] @ p0 - row[3] == pytest.approx((phi(p0) - 1) / scale, rel=1e-5, abs=1e-6)
    if v != v_ref:
        assert phi(p0) == pytest.approx(1.0, abs=1e-9)


def test_a_reference_through_the_vehicle_is_expanded_on_the_side_it_came_from():
    """A reference driving through a stopped vehicle (what the unconstrained plan does from
    standstill behind it): the steps where no speed puts it on the boundary take the row of
    the last step that had an expansion point, so every row keeps the ego behind it (a row of
    the front side would make the ego jump ahead of it)."""
    lsx0, lsy, mu = 10.0, 2.0, 0.3
    xr = np.linspace(-11.0, 9.0, 11)
    ref = np.column_stack([xr, np.zeros(11), np.full(11, 1.0), np.zeros(11)])
    nx, _, nv, r = keep_out_half_planes(ref, np.zeros((1, 11, 2)), np.array([0.0]), mu, lsx0, lsy)
    outside = np.array([exact_keep_out(x, 0.0, 1.0, 0.0, mu, lsx0, lsy) >= 1 for x in xr])
    assert outside[0] and not outside[1:].any()
    np.testing.assert_allclose(nx, -1.0)  # all straight behind: x ≤ −LSx(1 m/s)
    np.testing.assert_allclose(r, r[0, 0])
    assert r[0, 0] == pytest.approx(longitudinal_safety_distance(1.0, 0.0, mu, lsx0) + nv[0, 0])


def test_a_reference_inside_beside_the_vehicle_is_expanded_where_it_is():
    """A reference that stays inside the keep-out in front of the vehicle, more aside than
    ahead of its centre (no speed puts it on the boundary there, and no step before it had an
    expansion point): the row is the tangent where the ray from the centre through it crosses
    the ellipse (only a point within 1 µm of the centre is taken as straight behind it)."""
    lsx0, lsy, mu, h = 10.0, 2.0, 0.3, 5
    xr, yr = 1.0, 1.5  # q = (0.1, 0.75): inside, in front, |x_r| < |y_r|
    ref = np.tile([xr, yr, 20.0, 0.0], (h, 1))
    nx, ny, nv, r = keep_out_half_planes(ref, np.zeros((1, h, 2)), np.array([0.0]), mu, lsx0, lsy)
    normal = np.array([xr / lsx0**2, yr / lsy**2])  # ∇ of |q|² at the point, in (x, y)
    normal /= np.hypot(*normal)
    np.testing.assert_allclose(nx, normal[0], rtol=1e-12)
    np.testing.assert_allclose(ny, normal[1], rtol=1e-12)
    np.testing.assert_allclose(nv, 0.0)  # in front: LSx = LSx0 does not grow with speed
    crossing = np.array([xr, yr]) / np.hypot(xr / lsx0, yr / lsy)  # on the ellipse, same ray
    np.testing.assert_allclose(r, normal @ crossing, rtol=1e-12)


def lqr_inputs(state, y_ref, v_ref, config, horizon):
    """The unconstrained finite-horizon problem of eq. 34 by batch least squares (numpy only)."""
    a = np.eye(4)
    a[0, 2] = a[1, 3] = DT
    b = np.array([[DT**2 / 2, 0.0], [0.0, DT**2 / 2], [DT, 0.0], [0.0, DT]])
    phi = np.vstack([np.linalg.matrix_power(a, k) for k in range(1, horizon + 1)])
    gamma = np.zeros((4 * horizon, 2 * horizon))
    for k in range(1, horizon + 1):
        for j in range(k):
            gamma[4 * (k - 1) : 4 * k, 2 * j : 2 * j + 2] = np.linalg.matrix_power(a, k - 1 - j) @ b
    q = np.tile([0.0, config.alpha_y, config.w_v, 0.0], horizon)
    reference = np.tile([0.0, y_ref, v_ref, 0.0], horizon)
    s = np.tile([config.s_ax, config.s_ay], horizon)
    hessian = gamma.T @ (q[:, None] * gamma) + np.diag(s)
    gradient = gamma.T @ (q * (phi @ state - reference))
    return np.linalg.solve(hessian, -gradient).reshape(horizon, 2)


@pytest.mark.parametrize(
    ("state", "y_ref", "v_ref"),
    [([0.0, 4.8, 25.0, 0.0], 4.6, 26.0), ([1e4, 4.0, 30.0, 0.3], 4.8, 29.0)],
)
def test_without_active_constraints_matches_lqr(mpc, state, y_ref, v_ref):
    mpc.reset()
    result = mpc.solve(state, 1.0, y_ref, v_ref, NO_OBSTACLES)
    assert result.status == OPTIMAL
    expected = lqr_inputs(np.array(state) * [0, 1, 1, 1], y_ref, v_ref, CONFIG, CONFIG.horizon)
    np.testing.assert_allclose(result.inputs, expected, atol=1e-5)
    # the unconstrained plan (a hypothesis' first reference) is this plan, and the lower bound
    # of the hypothesis pruning is its cost: the cost and the dynamics split into x and y
    unconstrained = mpc._unconstrained
    np.testing.assert_allclose(unconstrained.plan(state, y_ref, v_ref), result.states, atol=1e-4)
    free = np.full(CONFIG.horizon, CONFIG.vx_max_mps)
    assert unconstrained.lower_bound(state, y_ref, v_ref, free) == pytest.approx(result.cost, 1e-6)
    # and the constraints were indeed inactive
    assert np.hypot(*result.inputs.T).max() < 0.5 * GRAVITY
    assert (
        np.abs(result.states[:, 3]) < 0.5 * result.states[:, 2] * np.tan(CONFIG.beta_max_rad)
    ).all()
    assert (result.states[:, 1] > ROAD[0] + CONFIG.road_lsy_m + 1).all()
    assert (result.states[:, 1] < ROAD[1] - CONFIG.road_lsy_m - 1).all()


def random_scene(rng):
    state = np.array(
        [rng.uniform(0, 1e3), rng.uniform(1.2, 8.4), rng.uniform(5, 38), rng.normal(0, 0.3)]
    )
    n = rng.integers(0, 7)
    obstacles = np.column_stack(
        [
            state[0] + rng.uniform(-60, 250, n),
            rng.choice([1.6, 4.8, 8.0], n) + rng.normal(0, 0.2, n),
            rng.uniform(0, 35, n),
            rng.normal(0, 0.2, n),
        ]
    )
    return state, rng.uniform(0.1, 1.0), rng.choice([1.6, 4.8, 8.0]), rng.uniform(20, 36), obstacles


def assert_plan_satisfies_constraints(result, y_ref, v_ref, values, config):
    """The command and the plan keep eq. 24 at a_k = values["mu_g"]; an optimal plan also
    keeps the dynamics, eqs. 25 (with the speed bound v̄_k), 27, 28 and every keep-out row."""
    states, inputs = result.states, result.inputs
    limit = values["mu_g"]
    assert np.hypot(result.ax, result.ay) <= limit[0] * (1 + 1e-12)  # the command: exactly
    assert (np.hypot(*inputs.T) <= limit * (1 + 1e-6) + TOL).all()  # eq. 24, the plan
    if result.status != OPTIMAL:
        assert result.hypothesis == FALLBACK
        return
    np.testing.assert_allclose(
        states[1:], [step(s, *u) for s, u in zip(states[:-1], inputs, strict=True)], atol=TOL
    )
    predicted = states[1:]
    x, y, vx, vy = predicted.T
    assert (vx >= -TOL).all() and (vx <= values["vx_upper"] + TOL).all()  # eq. 25
    assert (values["vx_upper"] <= config.vx_max_mps).all()
    assert (np.abs(vy) <= vx * np.tan(config.beta_max_rad) + TOL).all()  # eq. 27
    assert (y >= ROAD[0] + config.road_lsy_m - TOL).all()  # eq. 28
    assert (y <= ROAD[1] - config.road_lsy_m + TOL).all()
    # eqs. 29–31 as linearised, in the problem's frame (x − x_ego, y − y_ref, vx − v_ref)
    rows = (
        values["nx"] * (x - states[0, 0])
        + values["ny"] * (y - y_ref)
        + values["nv"] * (vx - v_ref)
        - values["r"]
    )
    assert (rows >= -config.keep_out_slack_m).all()


def full_problem_infeasible(mpc, values, config) -> bool:
    """The problem of these Parameter values solved afresh through cvxpy (its own Clarabel
    interface, tight tolerances, 500 iterations) has no plan that keeps out of the keep-outs."""
    for name, value in values.items():
        mpc.parameters[name].value = value
    mpc.problem.solve(solver=cp.CLARABEL, max_iter=500, tol_gap_abs=1e-9, tol_gap_rel=1e-9)
    if mpc.problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        return True
    assert mpc.problem.status == cp.OPTIMAL
    slack = next(v for v in mpc.problem.variables() if v.name() == "slack")
    return slack.value.max() > config.keep_out_slack_m


def test_every_plan_is_optimal_and_keeps_the_constraints_or_an_explicit_fallback():
    """A seeded sweep of random scenes, each solved twice (cold, then about the first plan):
    every plan keeps the constraints; a plan that is not optimal is the explicit fallback, and
    only where the problem has no plan outside the keep-outs (the scene starts inside one:
    an obstacle within the braking distance), as cvxpy solving it afresh confirms; no solve
    fails otherwise."""
    rng = np.random.default_rng(7)
    mpc = EgoMpc(CONFIG, DT, ROAD)
    statuses = []
    for _ in range(40):
        state, mu, y_ref, v_ref, obstacles = random_scene(rng)
        mpc.reset()
        for _ in range(2):
            values = mpc.parameter_values(state, mu, y_ref, v_ref, obstacles)
            result = mpc.solve(state, mu, y_ref, v_ref, obstacles)
            np.testing.assert_array_equal(result.states[0], state)
            assert_plan_satisfies_constraints(result, y_ref, v_ref, values, CONFIG)
            assert result.status in (OPTIMAL, INFEASIBLE)
            if result.status != OPTIMAL:
                assert full_problem_infeasible(mpc, values, CONFIG)
            statuses.append(result.status)
            state = step(state, result.ax, result.ay)
            obstacles = obstacles + DT * np.column_stack(
                [obstacles[:, 2:], np.zeros((len(obstacles), 2))]
            )
    assert statuses.count(OPTIMAL) >= len(statuses) / 2  # the sweep does test plans


@pytest.mark.parametrize("solver", [cp.CLARABEL, cp.SCS])
def test_matches_the_same_problem_through_cvxpy(solver):
    """Clarabel's native API on the updated data agrees with cvxpy's own solve (its Clarabel
    interface, and the first-order solver SCS) on scenes with active constraints, all at tight
    tolerances (the cost is flat along the friction circle: at loose ones they differ ≈ 1e-4;
    SCS, a first-order method, to 1e-3).
    With the obstacle slots reduced (the default), the relaxation solved has the same optimum:
    the same cost, the plan within 1e-3 (the flat directions again)."""
    rng = np.random.default_rng(3)
    config = dataclasses.replace(CONFIG, tol=1e-10, max_iter=200)
    full, reduced = EgoMpc(config, DT, ROAD, slots=False), EgoMpc(config, DT, ROAD)
    tight = {
        cp.CLARABEL: {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
        cp.SCS: {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 200_000},
    }
    atol = {cp.CLARABEL: 1e-5, cp.SCS: 1e-3}[solver]  # SCS: first order, and the flat directions
    compared = 0
    while compared < 4:
        state, mu, y_ref, v_ref, obstacles = random_scene(rng)
        full.reset()
        reduced.reset()
        values = full.parameter_values(state, mu, y_ref, v_ref, obstacles)
        result = full.solve(state, mu, y_ref, v_ref, obstacles)
        if result.status != OPTIMAL:
            continue
        for name, value in values.items():
            full.parameters[name].value = value
        full.problem.solve(solver=solver, **tight[solver])
        assert full.problem.status == cp.OPTIMAL
        variables = {v.name(): v.value for v in full.problem.variables()}
        np.testing.assert_allclose(result.inputs[:, 0], variables["ax"], atol=atol)
        np.testing.assert_allclose(result.inputs[:, 1], variables["ay"], atol=atol)
        np.testing.assert_allclose(result.states[1:, 1], variables["dy"] + y_ref, atol=atol)
        np.testing.assert_allclose(result.states[1:, 2], variables["dvx"] + v_ref, atol=atol)
        assert result.cost == pytest.approx(full.problem.value, rel=1e-6)
        relaxed = reduced.solve(state, mu, y_ref, v_ref, obstacles)
        assert relaxed.cost == pytest.approx(result.cost, rel=1e-9)
        np.testing.assert_allclose(relaxed.inputs, result.inputs, atol=1e-3)
        compared += 1


@pytest.mark.parametrize(
    ("state", "obstacles"),
    [
        # an obstacle at the ego's own position: no plan leaves its keep-out
        ([100.0, 1.6, 25.0, 0.4], [[100.0, 1.6, 20.0, 0.0]]),
        # below the road bound and moving away from it: hard infeasible (Clarabel's certificate)
        ([100.0, 0.3, 25.0, -1.0], []),
    ],
)
def test_infeasible_setup_falls_back_to_braking_in_lane(state, obstacles):
    """The contingency plan: in lane — the lateral speed damped first, ay = clip(−vy/Δt, ±μ̂·g)
    — and braking with the rest of the circle, ax = −√((μ̂·g)² − ay²), until vy is gone, then
    at μ̂·g."""
    mpc = EgoMpc(CONFIG, DT, ROAD)
    mu = 0.5
    limit = mu * GRAVITY
    state = np.array(state)
    start = time.perf_counter()
    result = mpc.solve(state, mu, 1.6, 30.0, np.array(obstacles))
    wall_ms = 1e3 * (time.perf_counter() - start)
    assert (result.status, result.hypothesis) == (INFEASIBLE, FALLBACK)
    assert 0 < result.solve_ms <= wall_ms  # the whole step's wall time, measured inside it
    ay = np.clip(-state[3] / DT, -limit, limit)
    assert result.ay == pytest.approx(ay)
    assert result.ax == pytest.approx(-np.sqrt(limit**2 - ay**2))
    assert np.hypot(result.ax, result.ay) <= limit * (1 + 1e-12)
    assert result.states.shape == (CONFIG.horizon + 1, 4)
    assert result.inputs.shape == (CONFIG.horizon, 2)
    np.testing.assert_allclose(result.states[0], state)
    np.testing.assert_allclose(np.hypot(*result.inputs.T), limit)  # the whole circle
    vy = np.abs(result.states[:, 3])
    assert (np.diff(vy) <= 1e-12).all() and vy[3] < 1e-12  # damped within 0.3 s
    np.testing.assert_allclose(result.inputs[3:], [[-limit, 0.0]] * (CONFIG.horizon - 3))


def test_a_failed_solve_is_a_fallback():
    mpc = EgoMpc(dataclasses.replace(CONFIG, max_iter=1), DT, ROAD)
    result = mpc.solve(
        [0.0, 1.6, 30.0, 0.0], 0.5, 4.8, 30.0, np.array([[80.0, 1.6, 10.0, 0.0]]), ROAD
    )
    assert result.status == FALLBACK
    assert result.ax == pytest.approx(-0.5 * GRAVITY)
    assert result.ay == 0.0


def test_fallback_stops_at_standstill_and_damps_lateral_speed():
    mpc = EgoMpc(dataclasses.replace(CONFIG, max_iter=1), DT, ROAD)
    result = mpc.solve([0.0, 4.8, 0.5, 0.2], 0.8, 4.8, 30.0, np.array([[0.0, 4.8, 0.0, 0.0]]))
    assert result.status != OPTIMAL
    assert result.ax == pytest.approx(-0.5 / DT)  # to standstill, not beyond
    assert result.ay == pytest.approx(-0.2 / DT)  # the rest of the circle removes vy
    assert (result.states[1:, 2] >= 0).all()


def closed_loop(mpc, state, mu, y_ref, v_ref, obstacle, road, steps):
    """Drive the model with the MPC; the states, statuses and the obstacle positions."""
    states, statuses, obstacles = [np.array(state, float)], [], [np.array(obstacle, float)]
    for _ in range(steps):
        result = mpc.solve(states[-1], mu, y_ref, v_ref, obstacles[-1][None], road)
        statuses.append(result.status)
        states.append(step(states[-1], result.ax, result.ay))
        obstacles.append(obstacles[-1] + DT * np.r_[obstacles[-1][2:], 0.0, 0.0])
    return np.array(states), statuses, np.array(obstacles)


@pytest.mark.parametrize(("mu", "distance"), [(0.9, 120.0), (0.3, 200.0)])
@pytest.mark.parametrize(("road", "y0"), [((0.0, 3.2), 1.6), (ROAD, 1.6)])
def test_stopped_obstacle_ahead_is_avoided(mu, distance, road, y0):
    """A stopped vehicle in the ego's lane, beyond the braking distance at μ̂: the ego stops
    behind it (one-lane road) or passes it, and never enters its keep-out (eqs. 29–31 at the
    ego's actual speed)."""
    config = CONFIG
    mpc = EgoMpc(config, DT)  # the road comes with each step
    assert distance > longitudinal_safety_distance(30.0, 0.0, mu, config.lsx0_m)
    states, statuses, obstacles = closed_loop(
        mpc, [0.0, y0, 30.0, 0.0], mu, y0, 30.0, [distance, y0, 0.0, 0.0], road, 250
    )
    assert set(statuses) == {OPTIMAL}
    xr, yr = (states[:, :2] - obstacles[:, :2]).T
    lsx = np.where(
        xr < 0, longitudinal_safety_distance(states[:, 2], 0.0, mu, config.lsx0_m), config.lsx0_m
    )
    assert np.hypot(xr / lsx, yr / config.lsy_m).min() >= 1 - 1e-3
    passed = xr[-1] > 0
    if road[1] - road[0] < 2 * config.lsy_m:  # no room to pass
        assert not passed
    if not passed:
        assert states[-1, 2] < 0.1  # stopped
        assert -xr[-1] >= config.lsx0_m - 0.5


def test_settles_to_the_reference_on_a_free_road(mpc):
    mpc.reset()
    state = np.array([0.0, 1.6, 22.0, 0.0])
    for _ in range(200):
        result = mpc.solve(state, 0.8, 4.8, 30.0, NO_OBSTACLES)
        assert result.status == OPTIMAL
        state = step(state, result.ax, result.ay)
    np.testing.assert_allclose(state[1:], [4.8, 30.0, 0.0], atol=1e-2)


def test_only_the_most_relevant_obstacles_in_sensing_range_count():
    """The max_obstacles slots go to the vehicles in range the ego comes nearest to in the
    keep-out's measure (eq. 29 with eqs. 30–31), not in distance: a vehicle stopped far ahead
    in the ego's lane counts before nearer ones on the other carriageway."""
    config = dataclasses.replace(CONFIG, max_obstacles=1, sensing_range_m=100.0)
    mpc = EgoMpc(config, DT, ROAD)
    state = [0.0, 1.6, 30.0, 0.0]
    far = [150.0, 1.6, 0.0, 0.0]  # beyond the sensing range
    near = [70.0, 4.8, 30.0, 0.0]
    nearer = [40.0, 1.6, 25.0, 0.0]
    alone = mpc.parameter_values(state, 0.5, 1.6, 30.0, np.array([nearer]))
    for obstacles in ([nearer, near, far], [far, near, nearer]):
        values = mpc.parameter_values(state, 0.5, 1.6, 30.0, np.array(obstacles))
        for name in ("nx", "ny", "nv", "r"):
            np.testing.assert_array_equal(values[name], alone[name])
    free = mpc.parameter_values(state, 0.5, 1.6, 30.0, np.array([far]))
    np.testing.assert_array_equal(free["r"], -1.0)  # the slot is inactive: 0 ≥ −1
    stopped = [95.0, 1.6, 0.0, 0.0]  # LSx = 10 + 30²/(2·0.5·g) ≈ 102 m: inside its keep-out
    oncoming = [[20.0, -20.0, -30.0, 0.0], [-15.0, -23.0, -30.0, 0.0]]  # the other carriageway
    alone = mpc.parameter_values(state, 0.5, 1.6, 30.0, np.array([stopped]))
    values = mpc.parameter_values(state, 0.5, 1.6, 30.0, np.array([*oncoming, stopped]))
    np.testing.assert_array_equal(values["r"], alone["r"])


@pytest.mark.parametrize("seed", range(6))
def test_the_relevant_obstacles_are_the_nearest_in_the_keep_out_measure_by_brute_force(seed):
    """Of more vehicles in range than slots, those with the least |q| of eq. 29 over the
    horizon, each moving at its own velocity (x and y), LSx of eqs. 30–31 from the ego's speed,
    the vehicle's forward speed and a_xmin = μ̂_0·g of the preview's first step; computed here
    step by step, every vehicle one at a time."""
    rng = np.random.default_rng(seed)
    config = dataclasses.replace(CONFIG, max_obstacles=3)
    mpc = EgoMpc(config, DT, ROAD)
    state = np.array([0.0, rng.uniform(1, 8), rng.uniform(15, 35), rng.uniform(-1, 1)])
    mu = np.linspace(rng.uniform(0.6, 0.9), rng.uniform(0.1, 0.3), mpc.horizon)  # ice ahead
    n = 12
    obstacles = np.column_stack([
        rng.uniform(-60, 150, n), rng.uniform(-4, 12, n), rng.uniform(-5, 35, n),
        rng.uniform(-1.5, 1.5, n),
    ])  # fmt: skip
    decel = GRAVITY * mu  # η = 1
    depth = []
    for x, y, vx, vy in obstacles:
        lsx_behind = config.lsx0_m + max((state[2] ** 2 - max(vx, 0.0) ** 2) / (2 * decel[0]), 0)
        q = []
        for k in range(mpc.horizon + 1):
            xr = state[0] + k * DT * state[2] - (x + k * DT * vx)
            yr = state[1] + k * DT * state[3] - (y + k * DT * vy)
            lsx = lsx_behind if xr <= 0 else config.lsx0_m
            q.append(math.hypot(xr / lsx, yr / config.lsy_m))
        depth.append(min(q))
    expected = obstacles[np.argsort(depth, kind="stable")[:3]]
    np.testing.assert_allclose(mpc._relevant(state, obstacles, decel), expected, rtol=0, atol=0)


def test_road_bounds_per_step_override_the_constructor():
    """The road narrows from three lanes to one: the same controller keeps the ego in it."""
    mpc = EgoMpc(CONFIG, DT, ROAD)
    state, one_lane = np.array([0.0, 1.6, 30.0, 0.0]), (0.0, 3.2)
    wide = mpc.solve(state, 0.8, 8.0, 30.0, NO_OBSTACLES)  # the reference lane is lane 2
    assert wide.states[:, 1].max() > 3.2 - CONFIG.road_lsy_m + 0.1
    mpc.reset()
    narrow = mpc.solve(state, 0.8, 8.0, 30.0, NO_OBSTACLES, one_lane)
    assert narrow.status == OPTIMAL
    assert narrow.states[:, 1].max() <= 3.2 - CONFIG.road_lsy_m + TOL
    with pytest.raises(ValueError, match="no road bounds"):
        EgoMpc(CONFIG, DT).solve(state, 0.8, 1.6, 30.0, NO_OBSTACLES)
    with pytest.raises(ValueError, match="no room"):
        EgoMpc(CONFIG, DT, (0.0, 1.5))


@pytest.mark.parametrize("horizon", [1, 5])
def test_short_horizons_build_and_solve(horizon):
    """Down to one step, from a state off the reference (the constraints inactive): the plan
    is the unconstrained optimum of eq. 34 (batch least squares)."""
    config = dataclasses.replace(CONFIG, horizon=horizon)
    mpc = EgoMpc(config, DT, ROAD)
    state = [0.0, 1.9, 29.0, 0.1]
    result = mpc.solve(state, 0.8, 1.6, 30.0, np.array([[200.0, 1.6, 30.0, 0.0]]), ROAD)
    assert result.status == OPTIMAL
    assert result.inputs.shape == (horizon, 2)
    expected = lqr_inputs(np.array(state) * [0, 1, 1, 1], 1.6, 30.0, config, horizon)
    np.testing.assert_allclose(result.inputs, expected, atol=1e-5)


@pytest.mark.parametrize(
    ("state", "mu"),
    [([0.0, 1.6, np.nan, 0.0], 0.5), ([0.0, 1.6, 30.0, 0.0], 0.0), ([0.0, 1.6, 30.0], 0.5)],
)
def test_invalid_input_is_refused(mpc, state, mu):
    with pytest.raises(ValueError):
        mpc.solve(state, mu, 1.6, 30.0, NO_OBSTACLES)


@pytest.mark.parametrize("dt", [0.0, -0.05, math.nan])
def test_a_step_length_that_is_not_positive_is_refused(dt):
    with pytest.raises(ValueError, match="dt"):
        EgoMpc(CONFIG, dt, ROAD)


def test_gap_and_time_to_collision():
    ego = np.array([100.0, 1.6, 30.0, 0.0])
    length, width = 4.5, 1.8
    ahead = [150.0, 1.7, 20.0, 0.0]  # same lane, 45.5 m gap, closing at 10 m/s
    beside = [110.0, 4.8, 10.0, 0.0]  # adjacent lane: no conflict
    behind = [80.0, 1.6, 25.0, 0.0]  # 15.5 m behind, falling back
    assert min_gap(ego, np.array([ahead, beside, behind]), length, width) == pytest.approx(15.5)
    assert min_time_to_collision(
        ego, np.array([ahead, beside, behind]), length, width
    ) == pytest.approx(4.55)
    assert min_time_to_collision(ego, np.array([behind, beside]), length, width) == np.inf
    assert min_gap(ego, NO_OBSTACLES, length, width) == np.inf
    overlapping = [102.0, 1.6, 30.0, 0.0]
    assert min_gap(ego, np.array([overlapping]), length, width) == pytest.approx(-2.5)
    chaser = [90.0, 1.6, 35.0, 0.0]  # behind and faster: closing at 5 m/s over 5.5 m
    assert min_time_to_collision(ego, np.array([chaser]), length, width) == pytest.approx(1.1)
    creeping = [150.0, 1.6, 29.5, 0.0]  # closing at 0.5 m/s over 45.5 m
    assert min_time_to_collision(ego, np.array([creeping]), length, width) == pytest.approx(91.0)
    on_the_edge = np.array([[150.0, 0.0, 0.0, 0.0], [150.0, 2 * width, 0.0, 0.0]])
    at = [100.0, width, 30.0, 0.0]  # |Δy| = width exactly: beside, not overlapping
    assert min_gap(at, on_the_edge, length, width) == np.inf


def test_a_plan_prints_nothing(capfd):
    """Clarabel runs quiet: a run's output is coopest's own (one MPC step per SUMO step)."""
    mpc = EgoMpc(CONFIG, DT, ROAD)
    mpc.plan([0.0, 1.6, 30.0, 0.0], 0.5, 30.0, np.array([[60.0, 1.6, 0.0, 0.0]]), 3, 3.2)
    assert capfd.readouterr() == ("", "")
