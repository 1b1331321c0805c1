"""Ego adaptive MPC (SPEC §8, paper eqs. 20–35): a point mass driven through its acceleration.

State x = [x, y, vx, vy] [m, m, m/s, m/s], input u = [ax, ay] [m/s²], the double integrator
discretised exactly at Δt for an input held over the step: eqs. 20–23 and the ½·u·Δt² term
that eqs. 21 and 23 drop. (Without it a plan braking at a_xmin gains ½·a_xmin·Δt² per step on
the braking distance of eq. 30, so a plan that has reached that distance cannot keep it and
the next step is infeasible.) Over the horizon k = 1…H (the states the inputs u_0…u_{H−1}
decide; x_0 is the measured state):

    min  Σ α_y·(y_k − y_ref)² + w_v·(vx_k − v_ref)² + u_{k−1}ᵀ·S·u_{k−1}             (eq. 34)
    s.t. ax² + ay² ≤ (μ̂·g)²   (second-order cone, every input)                      (eq. 24)
         0 ≤ vx_k ≤ vx_max                                                           (eq. 25)
         |vy_k| ≤ vx_k·tan(β_max)                                                    (eq. 27)
         y_min + LSy_road ≤ y_k ≤ y_max − LSy_road                                   (eq. 28)
         every obstacle slot j: nx_jk·x_k + ny_jk·y_k + nv_jk·vx_k + s_j ≥ r_jk,  s_j ≥ 0
                                                                              (eqs. 29–31)

The last row is the elliptic keep-out (x_r/LSx)² + (y_r/LSy)² ≥ 1 around each surrounding
vehicle (constant-velocity prediction), with LSx = LSx0 + max(dx_min, 0),
dx_min = (vx² − vS²)/(2·a_xmin), a_xmin = μ̂·g towards a vehicle ahead (eqs. 30–31) and
LSx = LSx0 towards one behind. It is linearised about the reference trajectory (the previous
plan advanced by one step, or constant velocity when there is none): in the coordinates
q = (x_r/LSx, y_r/LSy) the keep-out is |q| ≥ 1, and its first-order expansion at the reference
is, in (x, y), the tangent to the ellipse where the ray from its centre to the reference
crosses it — a half-plane outside the ellipse. Because LSx grows with the ego's speed, the
expansion also has a vx term: a plan faster than its reference pays for the longer braking
distance (without it, a plan that brakes less than its reference would ride the constraint and
make the next step infeasible).

The keep-out rows are hard constraints in effect but softened for the solver: the slack s_j is
charged by an exact penalty far above the rows' multipliers, so it is zero whenever the
keep-out can be kept, and a plan with s_j > keep_out_slack_m counts as infeasible. (Hard rows
make the problem degenerate exactly when it matters — braking along the eq. 30 boundary at
a_xmin, or standing at LSx0 behind a stopped vehicle, where the feasible set is one point — and
the interior-point method then reports a feasible problem infeasible.)

Every quantity that would divide by a Parameter (LSx, the normals) is computed in numpy: the
cvxpy problem is built once from Parameters (DPP) and canonicalised once for Clarabel. Each
step evaluates cvxpy's affine map from the Parameter values to Clarabel's data (P, q, A, b), and
updates a persistent ``clarabel.DefaultSolver`` in place (same sparsity, symbolic factorisation
reused; Clarabel is an interior-point method and does not warm-start its iterate). The problem
is posed relative to the ego's position and the references (x − x_ego, y − y_ref, vx − v_ref):
the along-road coordinate grows without bound, and eq. 34 becomes a plain sum of squares.

A solve that Clarabel reports infeasible, or that has to enter a keep-out, gives status
``infeasible``; any other failure (iteration limit, numerical error) ``fallback``. Both
command maximum braking within μ̂ in lane: ax = −min(μ̂·g, vx/Δt), the lateral speed damped
with what is left of the circle.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

from coopest.config import MpcConfig
from coopest.physics.wheel import GRAVITY

OPTIMAL, INFEASIBLE, FALLBACK = "optimal", "infeasible", "fallback"
# Exact-penalty weight of a keep-out violation [1/m], relative to the largest cost weight: above
# the rows' multipliers (≈ 800 at unit weights while braking along the eq. 30 boundary).
_KEEP_OUT_PENALTY = 1e4
_SOLVED = {"Solved", "AlmostSolved"}
_INFEASIBLE = {"PrimalInfeasible", "AlmostPrimalInfeasible"}
_INACTIVE_SLOT = (0.0, 0.0, 0.0, -1.0)  # nx = ny = nv = 0, r = −1: the row reads 0 ≥ −1


@dataclass(frozen=True)
class MpcResult:
    """One MPC step: the command (first input) and the plan."""

    ax: float  # commanded longitudinal acceleration [m/s²]
    ay: float  # commanded lateral acceleration [m/s²]
    status: str  # optimal | infeasible | fallback
    solve_ms: float  # wall time of the whole step [ms]
    states: np.ndarray  # (H+1, 4) planned x, y, vx, vy for k = 0…H (row 0: the measured state)
    inputs: np.ndarray  # (H, 2) planned ax, ay for k = 0…H−1 [m/s²]


def advance(state, u, dt: float):
    """The point-mass model: state [x, y, vx, vy] one step Δt [s] on under the constant
    acceleration u = [ax, ay] (the exact double integrator; eqs. 20–23 plus ½·u·Δt²)."""
    x, y, vx, vy = state
    ax, ay = u
    half_dt2 = 0.5 * dt**2
    return np.array(
        [x + vx * dt + half_dt2 * ax, y + vy * dt + half_dt2 * ay, vx + ax * dt, vy + ay * dt]
    )


def limit_to_friction_circle(ax, ay, mu, g: float = GRAVITY):
    """(ax, ay) [m/s²] scaled down onto the friction circle |a| ≤ μ·g when outside it (eq. 24);
    scalars in, floats out (arrays broadcast).

    The actuation limit the loop applies with the TRUE μ before commanding SUMO.
    """
    ax, ay, limit = np.asarray(ax, float), np.asarray(ay, float), np.asarray(mu, float) * g
    norm = np.hypot(ax, ay)
    scale = np.where(norm > limit, limit / np.where(norm > 0, norm, 1.0), 1.0)
    return (ax * scale)[()], (ay * scale)[()]  # [()]: a 0-d array becomes a scalar


def longitudinal_safety_distance(vx, v_obstacle, mu_hat, lsx0: float, g: float = GRAVITY):
    """LSx = LSx0 + max(dx_min, 0) [m] with dx_min = (vx² − vS²)/(2·μ̂·g) (eqs. 30–31): the gap
    the ego [vx, m/s] needs to brake to the speed of the vehicle ahead [vS, m/s; a reversing
    vehicle counts as stopped] at a_xmin = μ̂·g."""
    vs = np.maximum(v_obstacle, 0.0)
    dx_min = (np.square(vx) - np.square(vs)) / (2.0 * np.asarray(mu_hat) * g)
    return lsx0 + np.maximum(dx_min, 0.0)


def keep_out_half_planes(ref_states, obstacle_xy, obstacle_vx, mu_hat, lsx0: float, lsy: float):
    """The keep-out ellipses (eqs. 29–31) linearised at the reference states.

    ref_states (H, 4): the reference x, y, vx, vy [m, m/s] at steps k = 1…H; obstacle_xy
    (M, H, 2) [m]: each obstacle's predicted centre at the same steps; obstacle_vx (M,) [m/s].
    In q = (x_r/LSx(vx), y_r/LSy) the keep-out is |q| ≥ 1; its first-order expansion at the
    reference, scaled to a unit normal in (x, y), is returned as nx, ny, nv, r, each (M, H), of
    the constraints nx·x + ny·y + nv·vx ≥ r. In (x, y) this is the tangent to the ellipse where
    the ray from its centre to the reference crosses it (so the half-plane lies outside the
    ellipse); nv ≤ 0 charges a faster plan for the longer braking distance LSx(vx) it needs
    towards a vehicle ahead. A reference at (within 1 µm of) the centre is taken as straight
    behind it.
    """
    rel = ref_states[None, :, :2] - obstacle_xy  # ego relative to obstacle, (M, H, 2)
    at_centre = np.hypot(rel[..., 0], rel[..., 1]) < 1e-6
    rel = np.where(at_centre[..., None], [-1e-6, 0.0], rel)  # moved to just behind the centre
    vx = ref_states[None, :, 2]
    ahead = rel[..., 0] <= 0  # the obstacle is ahead of (or level with) the ego
    lsx = np.where(
        ahead, longitudinal_safety_distance(vx, obstacle_vx[:, None], mu_hat, lsx0), lsx0
    )
    dlsx_dvx = np.where(lsx > lsx0, vx / (mu_hat * GRAVITY), 0.0)
    qx, qy = rel[..., 0] / lsx, rel[..., 1] / lsy
    rho = np.hypot(qx, qy)
    gx, gy = qx / (rho * lsx), qy / (rho * lsy)  # ∂|q|/∂(x, y, vx) at the reference
    gv = -qx * qx * dlsx_dvx / (rho * lsx)
    norm = np.hypot(gx, gy)
    nx, ny, nv = gx / norm, gy / norm, gv / norm
    r = 1.0 / norm + nx * obstacle_xy[..., 0] + ny * obstacle_xy[..., 1] + nv * vx
    return nx, ny, nv, r


def _longitudinal_conflicts(state, obstacles, length_m, width_m):
    """Bumper-to-bumper gaps [m] and closing speeds [m/s] to the vehicles whose lateral extent
    overlaps the ego's (|Δy| < width); x, y are vehicle centres."""
    obstacles = np.asarray(obstacles, float).reshape(-1, 4)
    dx = obstacles[:, 0] - state[0]
    overlap = np.abs(obstacles[:, 1] - state[1]) < width_m
    gap = np.abs(dx) - length_m
    closing = -np.sign(dx) * (obstacles[:, 2] - state[2])
    return gap[overlap], closing[overlap]


def min_gap(state, obstacles, length_m: float, width_m: float) -> float:
    """Smallest bumper-to-bumper gap [m] between the ego (state x, y, vx, vy) and the vehicles
    (rows x, y, vx, vy) that overlap it laterally; negative = overlapping, inf = none."""
    gap, _ = _longitudinal_conflicts(state, obstacles, length_m, width_m)
    return float(gap.min(initial=np.inf))


def min_time_to_collision(state, obstacles, length_m: float, width_m: float) -> float:
    """Smallest time-to-collision [s] gap/closing speed over the laterally overlapping vehicles
    that are closing in; inf when none is."""
    gap, closing = _longitudinal_conflicts(state, obstacles, length_m, width_m)
    closing_in = closing > 0
    ttc = np.maximum(gap[closing_in], 0.0) / closing[closing_in]
    return float(ttc.min(initial=np.inf))


class EgoMpc:
    """The SPEC §8 MPC at step Δt = `dt` [s], built once; :meth:`solve` once per MPC step.

    ``y_bounds`` = (y_min, y_max) [m]: the road edges in the frame of the state's y, given here
    or with each step (a road whose width changes: the bounds are Parameters).
    """

    def __init__(self, mpc: MpcConfig, dt: float, y_bounds: tuple[float, float] | None = None):
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        self.config, self.dt, self.horizon = mpc, float(dt), mpc.horizon
        self.y_bounds = y_bounds
        if y_bounds is not None:
            self._eq28_bounds(y_bounds)  # refuse a road too narrow now rather than later
        self.problem, self.parameters, variables = build_problem(mpc, self.dt)
        assert self.problem.is_dcp(dpp=True)
        self._data = _ClarabelData(self.problem, self.parameters, variables, mpc)
        self._plan: np.ndarray | None = None  # last planned states (H+1, 4), absolute frame

    def reset(self) -> None:
        """Forget the previous plan (the next step linearises about constant velocity)."""
        self._plan = None

    def parameter_values(
        self, state, mu_hat: float, y_ref: float, v_ref: float, obstacles, y_bounds=None
    ) -> dict[str, np.ndarray]:
        """The value of every Parameter of :attr:`problem` for this step (the arguments of
        :meth:`solve`): ``x0`` (the state in the problem's frame, see :func:`build_problem`),
        ``mu_g``, ``y_ref``, ``v_ref``, the bounds of eq. 28 ``y_min``, ``y_max`` and the
        keep-out rows ``nx``, ``ny``, ``nv``, ``r``."""
        state = np.asarray(state, float)
        if state.shape != (4,) or not np.isfinite(state).all():
            raise ValueError(f"state must be 4 finite numbers x, y, vx, vy, got {state}")
        if not (np.isfinite(mu_hat) and mu_hat > 0):
            raise ValueError(f"mu_hat must be > 0, got {mu_hat}")
        y_min, y_max = self._eq28_bounds(self.y_bounds if y_bounds is None else y_bounds)
        ego_x = np.array([state[0], 0.0, 0.0, 0.0])
        ref = self._reference(state) - ego_x
        obstacles = self._nearest(state, obstacles) - ego_x
        m, h = self.config.max_obstacles, self.horizon
        rows = np.empty((4, m, h))
        rows[:] = np.asarray(_INACTIVE_SLOT)[:, None, None]
        if len(obstacles):
            steps = self.dt * np.arange(1, h + 1)
            predicted = obstacles[:, None, :2] + steps[None, :, None] * obstacles[:, None, 2:]
            nx, ny, nv, r = keep_out_half_planes(
                ref[1:], predicted, obstacles[:, 2], mu_hat, self.config.lsx0_m, self.config.lsy_m
            )
            rows[:, : len(obstacles)] = nx, ny, nv, r - ny * y_ref - nv * v_ref  # in δy, δvx
        return {
            "x0": state - np.array([state[0], y_ref, v_ref, 0.0]),
            "mu_g": np.asarray(mu_hat * GRAVITY),
            "y_ref": np.asarray(float(y_ref)),
            "v_ref": np.asarray(float(v_ref)),
            "y_min": np.asarray(y_min),
            "y_max": np.asarray(y_max),
            "nx": rows[0],
            "ny": rows[1],
            "nv": rows[2],
            "r": rows[3],
        }

    def solve(
        self, state, mu_hat: float, y_ref: float, v_ref: float, obstacles, y_bounds=None
    ) -> MpcResult:
        """One MPC step from the measured ego state [x, y, vx, vy] (vehicle centre, road
        frame) with friction estimate μ̂, lane centre y_ref [m], reference speed v_ref [m/s],
        the surrounding vehicles `obstacles` (n, 4): centre x, y, vx, vy [m, m/s], not the ego
        (those beyond the sensing range, and all but the nearest `max_obstacles`, are ignored)
        and the road edges `y_bounds` = (y_min, y_max) [m] (default: the constructor's; eq. 28
        keeps road_lsy_m off them). Never raises on a failed solve."""
        start = time.perf_counter()
        values = self.parameter_values(state, mu_hat, y_ref, v_ref, obstacles, y_bounds)
        status, solution = self._data.solve(values)
        state = np.asarray(state, float)
        if status == OPTIMAL:
            states, inputs = solution
            states = np.vstack([state, states + np.array([state[0], y_ref, v_ref, 0.0])])
        else:
            states, inputs = self._braking_plan(state, mu_hat)
        ax, ay = limit_to_friction_circle(inputs[0, 0], inputs[0, 1], mu_hat)
        self._plan = states
        solve_ms = 1e3 * (time.perf_counter() - start)
        return MpcResult(float(ax), float(ay), status, solve_ms, states, inputs)

    def _eq28_bounds(self, y_bounds) -> tuple[float, float]:
        """y_min + LSy_road and y_max − LSy_road [m] (eq. 28) of the road edges `y_bounds`."""
        if y_bounds is None:
            raise ValueError("no road bounds: give y_bounds to EgoMpc or to solve")
        y_min, y_max = y_bounds[0] + self.config.road_lsy_m, y_bounds[1] - self.config.road_lsy_m
        if not y_min <= y_max:
            raise ValueError(f"road bounds {y_bounds} leave no room for road_lsy_m")
        return float(y_min), float(y_max)

    def _reference(self, state: np.ndarray) -> np.ndarray:
        """Reference states (H+1, 4) to linearise about: the previous plan advanced one step
        (its last state extrapolated at constant velocity) and moved so that it starts at the
        measured position, or constant velocity from the measured state."""
        dt, h = self.dt, self.horizon
        if self._plan is None:
            steps = dt * np.arange(h + 1)[:, None]
            return state + steps * np.r_[state[2:], 0.0, 0.0]
        plan = self._plan
        last = plan[-1] + dt * np.r_[plan[-1, 2:], 0.0, 0.0]
        ref = np.vstack([plan[1:], last])
        ref[:, :2] += state[:2] - ref[0, :2]
        return ref

    def _nearest(self, state: np.ndarray, obstacles) -> np.ndarray:
        """The obstacles (rows x, y, vx, vy) within sensing range, nearest first, at most M."""
        obstacles = np.asarray(obstacles, float).reshape(-1, 4)
        if not np.isfinite(obstacles).all():
            raise ValueError("obstacles must be finite")
        distance = np.hypot(obstacles[:, 0] - state[0], obstacles[:, 1] - state[1])
        order = np.argsort(distance, kind="stable")
        order = order[distance[order] <= self.config.sensing_range_m]
        return obstacles[order[: self.config.max_obstacles]]

    def _braking_plan(self, state: np.ndarray, mu_hat: float) -> tuple[np.ndarray, np.ndarray]:
        """The fallback: maximum braking within μ̂ (not below standstill) in lane, the lateral
        speed damped with the rest of the friction circle; its states (H+1, 4), inputs (H, 2)."""
        dt, limit = self.dt, mu_hat * GRAVITY
        states = np.empty((self.horizon + 1, 4))
        inputs = np.empty((self.horizon, 2))
        states[0] = state
        for k in range(self.horizon):
            vx, vy = states[k, 2:]
            ax = -min(limit, max(vx, 0.0) / dt)
            lateral = np.sqrt(max(limit**2 - ax**2, 0.0))
            ay = float(np.clip(-vy / dt, -lateral, lateral))
            inputs[k] = ax, ay
            states[k + 1] = advance(states[k], inputs[k], dt)
        return states, inputs


def build_problem(mpc: MpcConfig, dt: float):
    """The cvxpy problem of the module docstring, its Parameters and its variables by name.

    It is posed over the predicted states k = 1…H in deviations from the reference — x from the
    ego's measured position, δy = y − y_ref, δvx = vx − v_ref — so that eq. 34 is a plain sum of
    squares of variables (no auxiliary variables, a cost of natural scale for the solver's
    relative tolerances); the keep-out offsets r are given in the same frame.
    """
    h, m = mpc.horizon, mpc.max_obstacles
    var = {name: cp.Variable(h, name=name) for name in ("x", "dy", "dvx", "vy", "ax", "ay")}
    var["slack"] = cp.Variable(m, name="slack")  # each obstacle's largest keep-out violation [m]
    par = {
        "x0": cp.Parameter(4, name="x0"),  # measured state: 0, δy, δvx, vy
        "mu_g": cp.Parameter(nonneg=True, name="mu_g"),  # μ̂·g [m/s²]
        "y_ref": cp.Parameter(name="y_ref"),
        "v_ref": cp.Parameter(name="v_ref"),
        "y_min": cp.Parameter(name="y_min"),  # road bounds less LSy_road (eq. 28)
        "y_max": cp.Parameter(name="y_max"),
        "nx": cp.Parameter((m, h), name="nx"),
        "ny": cp.Parameter((m, h), name="ny"),
        "nv": cp.Parameter((m, h), name="nv"),
        "r": cp.Parameter((m, h), name="r"),
    }
    x0, y_ref, v_ref = par["x0"], par["y_ref"], par["v_ref"]

    def at_previous_step(name: str, i: int):
        """The value one step earlier: x0's component i, then the predictions 1…H−1."""
        return cp.hstack([x0[i : i + 1], var[name][:-1]]) if h > 1 else x0[i : i + 1]

    tan_beta, half_dt2 = np.tan(mpc.beta_max_rad), 0.5 * dt**2
    x, dy, dvx, vy, ax, ay, slack = var.values()
    vx = dvx + v_ref
    constraints = [  # eqs. 21 and 23 with the ½·u·Δt² term
        x == at_previous_step("x", 0) + dt * (at_previous_step("dvx", 2) + v_ref) + half_dt2 * ax,
        dy == at_previous_step("dy", 1) + dt * at_previous_step("vy", 3) + half_dt2 * ay,
        dvx == at_previous_step("dvx", 2) + dt * ax,  # eq. 20
        vy == at_previous_step("vy", 3) + dt * ay,  # eq. 22
        cp.SOC(par["mu_g"] * np.ones(h), cp.vstack([ax, ay]), axis=0),  # eq. 24
        vx >= 0,
        vx <= mpc.vx_max_mps,  # eq. 25
        vy <= tan_beta * vx,
        -vy <= tan_beta * vx,  # eq. 27
        dy + y_ref >= par["y_min"],
        dy + y_ref <= par["y_max"],  # eq. 28
        cp.multiply(par["nx"], x[None, :])
        + cp.multiply(par["ny"], dy[None, :])
        + cp.multiply(par["nv"], dvx[None, :])
        + slack[:, None]
        >= par["r"],  # eqs. 29–31, linearised
        slack >= 0,
    ]
    cost = (
        mpc.alpha_y * cp.sum_squares(dy)
        + mpc.w_v * cp.sum_squares(dvx)
        + mpc.s_ax * cp.sum_squares(ax)
        + mpc.s_ay * cp.sum_squares(ay)
        + _KEEP_OUT_PENALTY * max(mpc.alpha_y, mpc.w_v, mpc.s_ax, mpc.s_ay) * cp.sum(slack)
    )  # eq. 34 and the penalty of the softened keep-out
    return cp.Problem(cp.Minimize(cost), constraints), par, var


class _ClarabelData:
    """cvxpy's canonicalisation of the problem for Clarabel as an affine map from the
    Parameter values to Clarabel's data, and a persistent Clarabel solver updated with it.

    cvxpy's parametrised cone program holds the map as sparse tensors: ``q`` ((n+1) × (p+1))
    gives [q; offset] and ``A`` (m·(n+1) × (p+1)) the entries of [A_c | b_c] in column-major
    order, from the parameter vector [θ; 1] (each Parameter flattened in column-major order at
    its column). Its constraints read A_c·x + b_c ∈ K; Clarabel's A·x + s = b, s ∈ K, so
    A = −A_c and b = b_c. P holds only the constant weights.
    """

    def __init__(self, problem: cp.Problem, parameters: dict, variables: dict, mpc: MpcConfig):
        for p in parameters.values():
            p.value = np.zeros(p.shape)
        data, _, _ = problem.get_problem_data(cp.CLARABEL)
        prog = data[cp.settings.PARAM_PROB]
        n = prog.x.size
        self._columns = {name: prog.param_id_to_col[p.id] for name, p in parameters.items()}
        self._theta = np.zeros(prog.total_param_size + 1)
        (constant_column,) = set(prog.param_id_to_col.values()) - set(self._columns.values())
        self._theta[constant_column] = 1.0
        self._var_slices = {
            name: slice(prog.var_id_to_col[v.id], prog.var_id_to_col[v.id] + v.size)
            for name, v in variables.items()
        }

        tensor = sp.csr_array(prog.A)
        m = tensor.shape[0] // (n + 1)
        entries = np.flatnonzero(np.diff(tensor.indptr))  # rows of the tensor that are used
        in_a = entries < m * n
        a_rows, a_cols = entries[in_a] % m, entries[in_a] // m  # column-major: CSC order
        self._map_a = -tensor[entries[in_a]]
        self._map_b, self._b_rows = tensor[entries[~in_a]], entries[~in_a] - m * n
        self._map_q = sp.csr_array(prog.q)[:n]
        self._b = np.zeros(m)
        self._keep_out_slack = mpc.keep_out_slack_m
        q, a_data, b = self._evaluate({})
        a = sp.csc_array((a_data, a_rows, np.searchsorted(a_cols, np.arange(n + 1))), (m, n))
        p_full, *_ = prog.apply_parameters(quad_obj=True)
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False  # data updates need the problem as given
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = mpc.tol
        settings.max_iter = mpc.max_iter
        # ≈ 30 % of the solve time; without it the statuses of 4500 random solves and the
        # tests' 1e-5 agreement with other solvers are unchanged (regularisation stays on)
        settings.iterative_refinement_enable = False
        self._solver = clarabel.DefaultSolver(
            sp.triu(p_full).tocsc(), q, a, b, dims_to_solver_cones(data["dims"]), settings
        )
        self._check_against_cvxpy(prog, parameters, a)

    def _evaluate(self, values: dict[str, np.ndarray]):
        """Clarabel's q, A values (in the solver's sparsity pattern) and b for these values."""
        for name, value in values.items():
            flat = np.ravel(value, order="F")
            column = self._columns[name]
            self._theta[column : column + flat.size] = flat
        self._b[self._b_rows] = self._map_b @ self._theta
        return self._map_q @ self._theta, self._map_a @ self._theta, self._b.copy()

    def _check_against_cvxpy(self, prog, parameters: dict, a_pattern) -> None:
        """The map reproduces cvxpy's own data at random values (guards against a change of
        cvxpy's internal layout); leaves those values in the Parameters."""
        rng = np.random.default_rng(0)
        values = {name: rng.uniform(0.5, 1.5, p.shape) for name, p in parameters.items()}
        for name, value in values.items():
            parameters[name].value = value
        _, q_ref, _, a_ref, b_ref = prog.apply_parameters(quad_obj=True)
        q, a_data, b = self._evaluate(values)
        a = a_pattern.copy()
        a.data = a_data
        if not (
            np.allclose(q, q_ref)
            and np.allclose(b, b_ref)
            and np.allclose(a.toarray(), -a_ref.toarray())
        ):
            raise RuntimeError("cvxpy's parameter-to-data map has an unexpected layout")

    def solve(self, values: dict[str, np.ndarray]):
        """Status (optimal | infeasible | fallback) and, when optimal, the predicted states
        (H, 4) in the problem's frame and the inputs (H, 2)."""
        q, a_data, b = self._evaluate(values)
        self._solver.update(q=q, A=a_data, b=b)
        solution = self._solver.solve()
        status = str(solution.status)
        if status in _INFEASIBLE:
            return INFEASIBLE, None
        if status not in _SOLVED:
            return FALLBACK, None
        z = np.asarray(solution.x)
        if z[self._var_slices["slack"]].max() > self._keep_out_slack:
            return INFEASIBLE, None
        states = np.column_stack([z[self._var_slices[name]] for name in ("x", "dy", "dvx", "vy")])
        inputs = np.column_stack([z[self._var_slices[name]] for name in ("ax", "ay")])
        return OPTIMAL, (states, inputs)
