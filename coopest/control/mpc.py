"""Ego adaptive MPC (model.md §8 and §14, paper eqs. 20–35): a point mass driven through its
acceleration, safe to the range it can see, choosing among lateral hypotheses.

State x = [x, y, vx, vy] [m, m, m/s, m/s], input u = [ax, ay] [m/s²], the double integrator
discretised exactly at Δt for an input held over the step: eqs. 20–23 and the ½·u·Δt² term
that eqs. 21 and 23 drop. (Without it a plan braking at a_xmin gains ½·a_xmin·Δt² per step on
the braking distance of eq. 30, so a plan that has reached that distance cannot keep it and
the next step is infeasible.) The friction of the road ahead comes as a preview μ̂_k, k = 0…H−1
(μ̂_0 under the ego; a scalar is the same all along), the road the ego drives on during step k;
the plan keeps inside the margin η of it: a_k = η·μ̂_k·g. Over the horizon k = 1…H (the states
the inputs u_0…u_{H−1} decide; x_0 is the measured state):

    min  Σ α_y·(y_k − y_ref)² + w_v·(vx_k − v_ref)² + u_{k−1}ᵀ·S·u_{k−1}             (eq. 34)
    s.t. ax_{k−1}² + ay_{k−1}² ≤ a_{k−1}²   (second-order cone, every input)          (eq. 24)
         0 ≤ vx_k ≤ v̄_k                                                        (eq. 25, §14)
         |vy_k| ≤ vx_k·tan(β_max)                                                    (eq. 27)
         y_min + LSy_road ≤ y_k ≤ y_max − LSy_road                                   (eq. 28)
         every obstacle slot j: nx_jk·x_k + ny_jk·y_k + nv_jk·vx_k + s_j ≥ r_jk,  s_j ≥ 0
                                                                              (eqs. 29–31)

**Speed to sight** (model.md §14): v̄_k = min(vx_max, v_sight(a_{k−1})) with v_sight the speed
from which the ego stops within what it sees, R_sense − LSx0, braking at a after one MPC period
Δt of reaction (an obstacle entering the sensing range is seen at most Δt late):
v·Δt + v²/(2·a) = R_sense − LSx0, so v_sight ≤ √(2·η·μ̂·g·(R_sense − LSx0)). An ego already
faster than that (μ̂ has just dropped, or the preview shows ice ahead) cannot meet the bound at
once; there v̄_k is the speed reached by braking at 90 % of the circle, so the plan brakes at
least that hard until it is below the bound.

The last row is the elliptic keep-out (x_r/LSx)² + (y_r/LSy)² ≥ 1 around each surrounding
vehicle (constant-velocity prediction), with LSx = LSx0 + max(dx_min, 0),
dx_min = (vx² − vS²)/(2·a_xmin), a_xmin = a_{k−1} towards a vehicle ahead (eqs. 30–31) and
LSx = LSx0 towards one behind. It is linearised about a reference trajectory: in the coordinates
q = (x_r/LSx, y_r/LSy) the keep-out is |q| ≥ 1, and its first-order expansion at the reference
is, in (x, y), the tangent to the ellipse where the ray from its centre to the reference
crosses it — a half-plane outside the ellipse. Because LSx grows with the ego's speed, the
expansion also has a vx term: a plan faster than its reference pays for the longer braking
distance (without it, a plan that brakes less than its reference would ride the constraint and
make the next step infeasible). A reference inside a keep-out is expanded at a point of its
boundary instead (:func:`keep_out_half_planes`), and a vehicle in the plan's own lane (its
centre within LSy of y_ref) is followed, not passed: its keep-out is expanded at the reference
moved onto the vehicle's line, straight behind (or in front of) it — so keeping the lane never
tries to squeeze past a vehicle in it towards the road edge, and a lane change lines up behind
the vehicles of its target lane. A vehicle the plan passes is expanded with the reference at
least 0.01·LSy on the side of it where the plan's lane is: a plan that stayed behind it (braking,
which is feasible) would otherwise linearise its keep-out straight behind it, a fixed point
where moving aside gains nothing to first order, and the lane change would never start.

The keep-out rows are hard constraints in effect but softened for the solver: the slack s_j is
charged by an exact penalty far above the rows' multipliers, so it is zero whenever the
keep-out can be kept, and a plan with s_j > keep_out_slack_m counts as infeasible. (Hard rows
make the problem degenerate exactly when it matters — braking along the eq. 30 boundary at
a_xmin, or standing at LSx0 behind a stopped vehicle, where the feasible set is one point — and
the interior-point method then reports a feasible problem infeasible.)

**Lateral hypotheses** (model.md §14). :meth:`EgoMpc.plan` solves the problem for each lane the
ego may drive to — keep (the lane its centre is in), left, right (those that exist) — with
y_ref that lane's centre and the keep-out linearised about that hypothesis' own reference: its
plan of the previous step advanced by one step — also a plan that had to enter a keep-out (the
relaxed plan the exact penalty gives: each step then moves the linearisation towards a plan
that keeps out, a sequential linearisation spread over time) — or, when it had none (first
step, not solved, failed), the unconstrained optimum of eq. 34 towards that lane (the
linear-quadratic plan, which moves to the lane centre at v_ref). The cheapest feasible plan
wins (of plans tied to the solver's precision: keep, then left, then right, so that noise never
decides a lane change). Two devices cut the work without changing the result:

- *bound*: each hypothesis' cost is at least the unconstrained optimum of its lateral part
  plus that of its longitudinal part or w_v·Σ max(v_ref − v̄_k, 0)², whichever is larger
  (quadratic forms in the initial deviations, precomputed); hypotheses are solved in
  increasing bound, and one whose bound exceeds the best feasible cost so far cannot win and
  is not solved;
- *slots*: a hypothesis is solved first with only the obstacles whose linearised rows its
  reference comes within 1 m of; the rows of the others are then checked on the plan, and any
  that it violates are added and the problem re-solved. A plan of the relaxation that keeps
  every dropped row is the optimum of the full problem. Problems with 0, 1, 2, 4, … up to
  max_obstacles slots are each built once, with the controller.

When no hypothesis is feasible the contingency plan brakes in lane, hypothesis ``fallback``: the
lateral speed damped first, ay_k = clip(−vy_k/Δt, ±a_k), and braking with the rest of the
circle, ax_k = −min(√(a_k² − ay_k²), vx_k/Δt). (Braking first would leave nothing to damp vy
with: caught mid-lane-change on ice, at vy = 1.5 m/s from 24 m/s, the ego would drift ≈ 20 m
sideways while it stops, off the road; damping first costs ≈ 1.7 s more of travel.) Its status
is ``infeasible`` when every hypothesis solved was infeasible (Clarabel's certificate, or a
keep-out entered) and ``fallback`` when one failed otherwise (iteration limit, numerical
error). The contingency plan is never a linearisation point (an earlier version linearised
about it, so after one fallback the keep-out stayed "straight behind" and the ego braked where
a lane change was the answer).

Every quantity that would divide by a Parameter (LSx, the normals, v̄) is computed in numpy: the
cvxpy problems are built once from Parameters (DPP) and canonicalised once for Clarabel. Each
solve evaluates cvxpy's affine map from the Parameter values to Clarabel's data (A, b) and
updates a persistent ``clarabel.DefaultSolver`` in place (same sparsity, symbolic factorisation
reused; Clarabel is an interior-point method and does not warm-start its iterate). The problem
is posed relative to the ego's position and the references (x − x_ego, y − y_ref, vx − v_ref):
the along-road coordinate grows without bound, and eq. 34 becomes a plain sum of squares.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

from coopest.physics.wheel import GRAVITY

if TYPE_CHECKING:
    from coopest.config import MpcConfig

OPTIMAL, INFEASIBLE, FALLBACK = "optimal", "infeasible", "fallback"  # statuses
KEEP, LEFT, RIGHT = "keep", "left", "right"  # hypotheses; FALLBACK is the contingency plan's
# Exact-penalty weight of a keep-out violation [1/m], relative to the largest cost weight: above
# the rows' multipliers (≈ 800 at unit weights while braking along the eq. 30 boundary).
KEEP_OUT_PENALTY = 1e4
# An ego above the speed-to-sight bound brakes at least at this share of the circle until it
# is below it (module doc).
_CATCH_UP = 0.9
# Obstacles whose rows the reference comes within this distance of [m] get a slot in the first
# solve of a hypothesis (the others are checked on its plan, module doc). A speed setting only.
_SLOT_MARGIN_M = 1.0
_ROW_TOL_M = 1e-6  # a dropped row the plan violates by more is added (module doc)
_TIE = 1e-6  # plans whose costs differ by less (relative) are tied (solver tolerance 1e-7)
_PASSING_SIDE = 0.01  # a passed vehicle is expanded at least this share of LSy aside (module doc)
_SOLVED = {"Solved", "AlmostSolved"}
_INFEASIBLE = {"PrimalInfeasible", "AlmostPrimalInfeasible"}
_INACTIVE_SLOT = (0.0, 0.0, 0.0, -1.0)  # nx = ny = nv = 0, r = −1: the row reads 0 ≥ −1


@dataclass(frozen=True)
class MpcConstants:
    """The MPC's settings (the `[mpc]` keys of the same names, model.md §8 and §14) and the
    brake margin η; checked on construction (ValueError naming the field)."""

    horizon: int = 20  # H, prediction steps
    vx_max_mps: float = 40.0  # vx_max (eq. 25)
    beta_max_rad: float = 0.1  # β_max (eq. 27)
    lsx0_m: float = 10.0  # LSx0 (eq. 31)
    lsy_m: float = 2.0  # LSy around a vehicle (eq. 29)
    road_lsy_m: float = 1.0  # LSy of the road bounds (eq. 28)
    alpha_y: float = 1.0  # α_y [1/m²] (eq. 34)
    w_v: float = 1.0  # w_v [s²/m²]
    s_ax: float = 1.0  # S_11 [s⁴/m²]
    s_ay: float = 1.0  # S_22 [s⁴/m²]
    sensing_range_m: float = 200.0  # R_sense (model.md §14)
    max_obstacles: int = 8  # M vehicles in range count, nearest in the keep-out measure
    keep_out_slack_m: float = 0.01  # a plan entering a keep-out by more is infeasible
    tol: float = 1e-7  # Clarabel tol_gap_abs, tol_gap_rel, tol_feas
    max_iter: int = 50  # Clarabel iteration limit
    brake_margin: float = 1.0  # η: the plan keeps inside η·μ̂·g (1: μ̂ already has its margin)

    def __post_init__(self):
        for name in ("horizon", "max_obstacles", "max_iter"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise ValueError(f"{name} must be an integer ≥ 1, got {value}")
            object.__setattr__(self, name, int(value))
        positive = ("vx_max_mps", "lsx0_m", "lsy_m", "s_ax", "s_ay", "keep_out_slack_m", "tol")
        for name in positive:
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("road_lsy_m", "alpha_y", "w_v"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"{name} must be ≥ 0, got {getattr(self, name)}")
        if not 0 < self.beta_max_rad < 1.5:
            raise ValueError(f"beta_max_rad must be in (0, 1.5), got {self.beta_max_rad}")
        if not (math.isfinite(self.sensing_range_m) and self.sensing_range_m > self.lsx0_m):
            raise ValueError(
                f"sensing_range_m must exceed lsx0_m = {self.lsx0_m} (speed to sight, "
                f"model.md §14), got {self.sensing_range_m}"
            )
        if not 0 < self.brake_margin <= 1:
            raise ValueError(f"brake_margin must be in (0, 1], got {self.brake_margin}")

    @classmethod
    def of(cls, mpc: MpcConfig, brake_margin: float = 1.0) -> MpcConstants:
        """From the `[mpc]` section and η = `brake_margin` (the experiment's road.brake_margin
        when μ̂ is the raw estimate)."""
        names = [f.name for f in dataclasses.fields(cls) if f.name != "brake_margin"]
        return cls(**{name: getattr(mpc, name) for name in names}, brake_margin=brake_margin)


@dataclass(frozen=True)
class MpcResult:
    """One MPC step: the command (first input), the plan and the hypothesis it comes from."""

    ax: float  # commanded longitudinal acceleration [m/s²]
    ay: float  # commanded lateral acceleration [m/s²]
    status: str  # optimal | infeasible | fallback
    solve_ms: float  # wall time of the whole step [ms]
    states: np.ndarray  # (H+1, 4) planned x, y, vx, vy for k = 0…H (row 0: the measured state)
    inputs: np.ndarray  # (H, 2) planned ax, ay for k = 0…H−1 [m/s²]
    hypothesis: str  # keep | left | right | fallback
    # the lane the plan drives to (plan(); fallback: the ego's lane; solve(): None)
    lane: int | None
    y_ref: float  # that lane's centre [m] (nan: fallback)
    cost: float  # the plan's eq. 34 cost (inf: fallback)
    # every hypothesis considered: its optimal cost, inf when infeasible or failed, nan when
    # its lower bound showed it could not win (not solved)
    costs: dict[str, float]
    solves: int  # Clarabel solves this step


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


def speed_to_sight(decel, sight_m: float, reaction_s: float = 0.0):
    """The largest speed [m/s] from which braking at `decel` [m/s²] after `reaction_s` [s]
    stops within `sight_m` [m]: v·t + v²/(2·a) = D, so v = a·(√(t² + 2·D/a) − t), which is
    √(2·a·D) at t = 0 (model.md §14; arrays broadcast)."""
    decel = np.asarray(decel, float)
    return decel * (np.sqrt(reaction_s**2 + 2.0 * sight_m / decel) - reaction_s)


def keep_out_half_planes(ref_states, obstacle_xy, obstacle_vx, mu_hat, lsx0: float, lsy: float):
    """The keep-out ellipses (eqs. 29–31) linearised at the reference states.

    ref_states (H, 4), or (M, H, 4) one per obstacle: the reference x, y, vx, vy [m, m/s] at
    steps k = 1…H; obstacle_xy (M, H, 2) [m]: each obstacle's predicted centre at the same
    steps; obstacle_vx (M,) [m/s];
    mu_hat: the friction of the braking distance (a_xmin = μ̂·g), a scalar or one per step (H,).
    In q = (x_r/LSx(vx), y_r/LSy) the keep-out is |q| ≥ 1; its first-order expansion at the
    expansion point, scaled to a unit normal in (x, y), is returned as nx, ny, nv, r, each
    (M, H), of the constraints nx·x + ny·y + nv·vx ≥ r. In (x, y) this is the tangent to the
    ellipse where the ray from its centre to the expansion point crosses it (so the half-plane
    lies outside the ellipse); nv ≤ 0 charges a faster plan for the longer braking distance
    LSx(vx) it needs towards a vehicle ahead.

    The expansion point is the reference state, except where that lies inside the keep-out.
    Behind the vehicle its speed is then lowered to the one at which it lies on the boundary,
    LSx(v) = |x_r|/√(1 − (y_r/LSy)²): |q| = |x_r|/LSx(v) grows much faster as v falls than its
    first-order term says, so expanding at a reference deep inside (one that does not brake
    for a vehicle just seen) demands far more braking than the keep-out does, while braking at
    a_xmin keeps the margin. Where no speed puts it on the boundary (nearer than LSx0, or past
    the vehicle's centre), the relative position and speed of the last step before that had an
    expansion point are used (the side the reference came from). A point at (within 1 µm of)
    the centre is taken as straight behind it.
    """
    decel = np.asarray(mu_hat) * GRAVITY
    vs2 = np.square(np.maximum(obstacle_vx, 0.0))[:, None]
    ref = ref_states if ref_states.ndim == 3 else ref_states[None]
    xr, yr = ref[..., 0] - obstacle_xy[..., 0], ref[..., 1] - obstacle_xy[..., 1]  # ego − obstacle
    vx = ref[..., 2]

    def semi_axis(xr, vx):
        """LSx [m] of eqs. 30–31: LSx0 + max(dx_min, 0) behind the vehicle, LSx0 in front."""
        return np.where(xr <= 0, lsx0 + np.maximum((vx * vx - vs2) / (2.0 * decel), 0.0), lsx0)

    lsx = semi_axis(xr, vx)
    qx, qy = xr / lsx, yr / lsy
    rho2 = qx * qx + qy * qy
    if (rho2 < 1).any():  # some reference points inside: their expansion points
        xr, yr, vx = _expansion_points(xr, yr, vx, rho2 < 1, vs2, decel, lsx0, lsy)
        xr = np.where(np.abs(xr) + np.abs(yr) < 1e-6, -1e-6, xr)  # at the centre: behind it
        lsx = semi_axis(xr, vx)
        qx, qy = xr / lsx, yr / lsy
        rho2 = qx * qx + qy * qy
    # |q|·∂|q|/∂(x, y, vx) at the expansion point, and its (x, y) norm
    ux, uy = qx / lsx, qy / lsy
    uv = -qx * ux * np.where(lsx > lsx0, vx / decel, 0.0)  # ∂LSx/∂vx = vx/a_xmin
    w = np.hypot(ux, uy)
    nx, ny, nv = ux / w, uy / w, uv / w
    r = np.sqrt(rho2) / w + nx * obstacle_xy[..., 0] + ny * obstacle_xy[..., 1]
    return nx, ny, nv, r + nv * vx


def _expansion_points(xr, yr, vx, inside, vs2, decel, lsx0: float, lsy: float):
    """The expansion points (x_r, y_r, vx) of :func:`keep_out_half_planes` where the reference
    is `inside` the keep-out: behind the vehicle, the speed at which it lies on the boundary;
    where none does, the last step before that had an expansion point."""
    lateral = np.sqrt(np.maximum(1.0 - np.square(yr / lsy), 1e-12))
    boundary = np.abs(xr) / lateral  # the LSx that puts the point on the boundary
    slower = inside & (xr <= 0) & (boundary >= lsx0)
    on_boundary = np.sqrt(vs2 + 2.0 * decel * np.maximum(boundary - lsx0, 0.0))
    vx = np.where(slower, on_boundary, vx)
    stuck = inside & ~slower
    if not stuck.any():
        return xr, yr, vx
    steps = np.arange(xr.shape[1])
    last = np.maximum.accumulate(np.where(stuck, -1, steps), axis=1)  # last step not stuck
    last = np.where(stuck & (last >= 0), last, steps)
    pick = (np.arange(xr.shape[0])[:, None], last)
    return xr[pick], yr[pick], np.broadcast_to(vx, xr.shape)[pick]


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


@dataclass(frozen=True)
class _Step:
    """What every hypothesis of one MPC step shares (problem frame: x from the ego)."""

    state: np.ndarray  # measured x, y, vx, vy (absolute)
    v_ref: float
    decel: np.ndarray  # (H,) a_k = η·μ̂_k·g [m/s²]
    vx_upper: np.ndarray  # (H,) v̄_k of eq. 25 with speed to sight [m/s]
    y_min: float  # eq. 28 bounds [m]
    y_max: float
    predicted: np.ndarray  # (n, H, 2) obstacle centres at k = 1…H, x from the ego
    obstacle_vx: np.ndarray  # (n,)


@dataclass
class _Outcome:
    """One hypothesis solved: its status and, when optimal, its plan (absolute frame)."""

    status: str
    cost: float = math.inf
    states: np.ndarray | None = None
    inputs: np.ndarray | None = None
    solves: int = 0


class EgoMpc:
    """The model.md §8/§14 MPC at step Δt = `dt` [s], built once; :meth:`plan` (the lateral
    hypotheses) or :meth:`solve` (one given lane centre) once per MPC step.

    ``y_bounds`` = (y_min, y_max) [m]: the road edges in the frame of the state's y, given here
    or with each :meth:`solve` (a road whose width changes: the bounds are Parameters).
    ``constants`` may be a `[mpc]` section, taken with η = 1. ``bound`` and ``slots`` switch
    the two devices of the module doc that save work without changing the result (off: every
    hypothesis solved, with all max_obstacles slots; for measuring them).
    """

    def __init__(
        self,
        constants: MpcConstants | MpcConfig,
        dt: float,
        y_bounds: tuple[float, float] | None = None,
        *,
        bound: bool = True,
        slots: bool = True,
    ):
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        if not isinstance(constants, MpcConstants):
            constants = MpcConstants.of(constants)
        self.constants, self.dt, self.horizon = constants, float(dt), constants.horizon
        self.y_bounds, self.bound, self.slots = y_bounds, bound, slots
        if y_bounds is not None:
            self._eq28_bounds(y_bounds)  # refuse a road too narrow now rather than later
        m = constants.max_obstacles
        self.slot_counts = tuple(sorted({0, m, *(2**i for i in range(m.bit_length()) if 2**i < m)}))
        self._solvers = {}  # by slot count, all built now (no build in the loop's steps)
        for count in self.slot_counts:
            problem, parameters, variables = build_problem(constants, self.dt, count)
            assert problem.is_dcp(dpp=True)
            self._solvers[count] = _ClarabelData(problem, parameters, variables, constants, self.dt)
        self.problem, self.parameters = self._solvers[m].problem, self._solvers[m].parameters
        self._unconstrained = _Unconstrained(constants, self.dt)
        self._plans: dict[float, np.ndarray] = {}  # each y_ref's last plan (H+1, 4), module doc

    def reset(self) -> None:
        """Forget the previous plans (the next step linearises about the unconstrained ones)."""
        self._plans = {}

    def plan(
        self, state, mu_hat, v_ref: float, obstacles, lanes: int, lane_width: float
    ) -> MpcResult:
        """One MPC step choosing among the lateral hypotheses (module doc).

        state: the measured ego [x, y, vx, vy] (vehicle centre; road frame, y from the right
        road edge, lane i between i·lane_width and (i+1)·lane_width, left = larger y); mu_hat:
        μ̂ for the horizon's steps k = 0…H−1 (H values, μ̂_0 under the ego) or one value;
        v_ref [m/s]; obstacles (n, 4): centre x, y, vx, vy [m, m/s] of the other vehicles
        (those beyond the sensing range, and all but the max_obstacles the ego comes nearest
        to in the keep-out's measure, are ignored);
        lanes: the number of lanes; lane_width [m] (the road edges are y = 0 and
        lanes·lane_width). Never raises on a failed solve.
        """
        start = time.perf_counter()
        if isinstance(lanes, bool) or int(lanes) != lanes or lanes < 1:
            raise ValueError(f"lanes must be an integer ≥ 1, got {lanes}")
        if not (math.isfinite(lane_width) and lane_width > 0):
            raise ValueError(f"lane_width must be > 0, got {lane_width}")
        step = self._prepare(state, mu_hat, v_ref, obstacles, (0.0, lanes * lane_width))
        lane = int(np.clip(step.state[1] // lane_width, 0, lanes - 1))
        targets = [
            (name, target, (target + 0.5) * lane_width)
            for name, target in ((KEEP, lane), (LEFT, lane + 1), (RIGHT, lane - 1))
            if 0 <= target < lanes
        ]
        return self._decide(step, targets, start, lane)

    def solve(
        self, state, mu_hat, y_ref: float, v_ref: float, obstacles, y_bounds=None
    ) -> MpcResult:
        """One MPC step towards the lane centre y_ref [m] only (hypothesis keep, or fallback);
        the arguments as in :meth:`plan`, with the road edges `y_bounds` = (y_min, y_max) [m]
        (default: the constructor's; eq. 28 keeps road_lsy_m off them)."""
        start = time.perf_counter()
        step = self._prepare(state, mu_hat, v_ref, obstacles, y_bounds)
        return self._decide(step, [(KEEP, None, float(y_ref))], start, None)

    def parameter_values(
        self, state, mu_hat, y_ref: float, v_ref: float, obstacles, y_bounds=None
    ) -> dict[str, np.ndarray]:
        """The value of every Parameter of :attr:`problem` (max_obstacles slots, the most
        relevant obstacles first) for the step :meth:`solve` would solve with these arguments."""
        step = self._prepare(state, mu_hat, v_ref, obstacles, y_bounds)
        rows = self._rows(step, float(y_ref), self.reference(state, y_ref, v_ref))
        return self._values(step, float(y_ref), rows, np.arange(len(step.predicted)), None)

    def reference(self, state, y_ref: float, v_ref: float) -> np.ndarray:
        """The reference states (H+1, 4) the next step linearises the hypothesis towards lane
        centre y_ref about: its previous plan advanced one step (its last state extrapolated at
        constant velocity) and moved so that it starts at the measured position, or the
        unconstrained optimum of eq. 34 from the measured state."""
        state = np.asarray(state, float)
        plan = self._plans.get(float(y_ref))
        if plan is None:
            return self._unconstrained.plan(state, float(y_ref), float(v_ref))
        ref = np.vstack([plan[1:], plan[-1]])
        ref[-1, :2] += self.dt * plan[-1, 2:]
        ref[:, :2] += state[:2] - ref[0, :2]
        return ref

    def _prepare(self, state, mu_hat, v_ref, obstacles, y_bounds) -> _Step:
        """Check the inputs; what the hypotheses of this step share."""
        c, h = self.constants, self.horizon
        state = np.asarray(state, float)
        if state.shape != (4,) or not np.isfinite(state).all():
            raise ValueError(f"state must be 4 finite numbers x, y, vx, vy, got {state}")
        mu = np.asarray(mu_hat, float)
        mu = np.full(h, mu) if mu.ndim == 0 else mu
        if mu.shape != (h,) or not (np.isfinite(mu).all() and (mu > 0).all()):
            raise ValueError(f"mu_hat must be one or H = {h} values > 0, got {mu_hat}")
        if not math.isfinite(v_ref):
            raise ValueError(f"v_ref must be finite, got {v_ref}")
        y_min, y_max = self._eq28_bounds(self.y_bounds if y_bounds is None else y_bounds)
        decel = c.brake_margin * GRAVITY * mu
        sight = speed_to_sight(decel, c.sensing_range_m - c.lsx0_m, self.dt)
        floor = state[2] - _CATCH_UP * self.dt * np.cumsum(decel)
        obstacles = self._relevant(state, obstacles, decel)
        steps = self.dt * np.arange(1, h + 1)
        rel_xy = obstacles[:, None, :2] - np.array([state[0], 0.0])
        return _Step(
            state=state,
            v_ref=float(v_ref),
            decel=decel,
            vx_upper=np.maximum(np.minimum(c.vx_max_mps, sight), floor),
            y_min=y_min,
            y_max=y_max,
            predicted=rel_xy + steps[None, :, None] * obstacles[:, None, 2:],
            obstacle_vx=obstacles[:, 2],
        )

    def _decide(self, step: _Step, targets, start: float, lane: int | None) -> MpcResult:
        """Solve the hypotheses `targets` (name, lane, y_ref) in increasing lower bound, skip
        those that cannot win, take the cheapest feasible plan or fall back (module doc)."""
        bounds = [
            self._unconstrained.lower_bound(step.state, y_ref, step.v_ref, step.vx_upper)
            for *_, y_ref in targets
        ]
        costs, plans, feasible, failed, solves = {}, {}, [], False, 0
        for i in np.argsort(bounds, kind="stable"):
            name, _, y_ref = targets[i]
            cheapest = min((o.cost for _, o in feasible), default=math.inf)
            if self.bound and bounds[i] > cheapest * (1 + _TIE):
                costs[name] = math.nan
                continue
            outcome = self._solve_hypothesis(step, y_ref)
            solves += outcome.solves
            costs[name] = outcome.cost
            failed |= outcome.status == FALLBACK
            if outcome.states is not None:
                plans[y_ref] = outcome.states
            if outcome.status == OPTIMAL:
                feasible.append((targets[i], outcome))
        best = None
        if feasible:  # the cheapest; among plans tied to solver precision: keep, left, right
            cheapest = min(o.cost for _, o in feasible)
            tied = [f for f in feasible if f[1].cost <= cheapest * (1 + _TIE)]
            best = min(tied, key=lambda f: (KEEP, LEFT, RIGHT).index(f[0][0]))
        self._plans = plans
        if best is None:
            states, inputs = self._braking_plan(step.state, step.decel)
            name, y_ref, cost = FALLBACK, math.nan, math.inf
            status = FALLBACK if failed else INFEASIBLE
        else:
            (name, lane, y_ref), outcome = best
            states, inputs, cost, status = outcome.states, outcome.inputs, outcome.cost, OPTIMAL
        ax, ay = limit_to_friction_circle(inputs[0, 0], inputs[0, 1], step.decel[0] / GRAVITY)
        solve_ms = 1e3 * (time.perf_counter() - start)
        return MpcResult(
            float(ax), float(ay), status, solve_ms, states, inputs, name, lane, y_ref, cost,
            costs, solves,
        )  # fmt: skip

    def _solve_hypothesis(self, step: _Step, y_ref: float) -> _Outcome:
        """Solve towards y_ref about its reference with the obstacles that matter, adding any
        whose dropped rows the plan violates (module doc: slots). The outcome carries the plan
        whenever Clarabel solved the problem (also one that enters a keep-out: the relaxation's
        plan, the next linearisation point of this hypothesis)."""
        ref = self.reference(step.state, y_ref, step.v_ref)
        rows = self._rows(step, y_ref, ref)
        n = len(step.predicted)
        if self.slots:
            # each obstacle's closest approach of the reference to its rows [m] (unit normals)
            margin = self._row_values(rows, ref[1:] - [step.state[0], y_ref, step.v_ref, 0.0])
            closest = margin.min(axis=1, initial=np.inf)
            chosen = np.argsort(closest, kind="stable")[: np.sum(closest < _SLOT_MARGIN_M)]
        else:
            chosen = np.arange(n)
        solves = 0
        while True:
            count = next(k for k in self.slot_counts if k >= len(chosen))
            count = count if self.slots else self.constants.max_obstacles
            status, solution = self._solvers[count].solve(
                self._values(step, y_ref, rows, chosen, count)
            )
            solves += 1
            if solution is None:
                return _Outcome(status, solves=solves)
            deviations, inputs, cost = solution
            left_out = np.ones(n, bool)
            left_out[chosen] = False
            dropped = np.flatnonzero(left_out)
            violated = (self._row_values(rows, deviations, dropped) < -_ROW_TOL_M).any(axis=1)
            if status != OPTIMAL or not violated.any():
                break  # (a relaxation that enters a keep-out: so does the full problem)
            chosen = np.concatenate([chosen, dropped[violated]])
        offset = np.array([step.state[0], y_ref, step.v_ref, 0.0])
        states = np.vstack([step.state, deviations + offset])
        if status != OPTIMAL:
            return _Outcome(status, states=states, solves=solves)
        return _Outcome(OPTIMAL, cost, states, inputs, solves)

    def _rows(self, step: _Step, y_ref: float, ref: np.ndarray) -> np.ndarray:
        """The linearised keep-out rows (4, n, H) of every obstacle about the reference — moved
        onto the line of a vehicle in the lane of y_ref, at least 0.01·LSy aside of one passed
        (module doc) — in the problem's frame (x from the ego, δy = y − y_ref, δvx = vx − v_ref)."""
        c = self.constants
        refs = np.repeat(ref[None, 1:] - [step.state[0], 0.0, 0.0, 0.0], len(step.predicted), 0)
        obstacle_y = step.predicted[..., 1]
        side = np.sign(y_ref - obstacle_y)  # where the plan's lane is from the vehicle
        passed = side * (refs[..., 1] - obstacle_y)
        beside = obstacle_y + side * np.maximum(passed, _PASSING_SIDE * c.lsy_m)
        followed = np.abs(obstacle_y - y_ref) < c.lsy_m
        refs[..., 1] = np.where(followed, obstacle_y, beside)
        mu = step.decel / GRAVITY
        nx, ny, nv, r = keep_out_half_planes(
            refs, step.predicted, step.obstacle_vx, mu, c.lsx0_m, c.lsy_m
        )
        return np.stack([nx, ny, nv, r - ny * y_ref - nv * step.v_ref])

    @staticmethod
    def _row_values(rows: np.ndarray, deviations: np.ndarray, which=slice(None)) -> np.ndarray:
        """nx·x + ny·δy + nv·δvx − r (n, H) of the rows `which` at the deviations (H, 4) [m]."""
        nx, ny, nv, r = rows[:, which]
        return nx * deviations[:, 0] + ny * deviations[:, 1] + nv * deviations[:, 2] - r

    def _values(self, step: _Step, y_ref: float, rows, chosen, slots) -> dict[str, np.ndarray]:
        """Parameter values of the problem with `slots` keep-out slots (None: all) holding the
        rows of the obstacles `chosen`."""
        slots = self.constants.max_obstacles if slots is None else slots
        slot_rows = np.empty((4, slots, self.horizon))
        slot_rows[:] = np.asarray(_INACTIVE_SLOT)[:, None, None]
        slot_rows[:, : len(chosen)] = rows[:, chosen]
        _, y, vx, vy = step.state
        values = {
            "x0": np.array([0.0, y - y_ref, vx - step.v_ref, vy]),
            "mu_g": step.decel,
            "vx_upper": step.vx_upper,
            "y_ref": np.asarray(y_ref),
            "v_ref": np.asarray(step.v_ref),
            "y_min": np.asarray(step.y_min),
            "y_max": np.asarray(step.y_max),
        }
        if slots:
            values.update(nx=slot_rows[0], ny=slot_rows[1], nv=slot_rows[2], r=slot_rows[3])
        return values

    def _eq28_bounds(self, y_bounds) -> tuple[float, float]:
        """y_min + LSy_road and y_max − LSy_road [m] (eq. 28) of the road edges `y_bounds`."""
        if y_bounds is None:
            raise ValueError("no road bounds: give y_bounds to EgoMpc or to solve")
        lsy = self.constants.road_lsy_m
        y_min, y_max = y_bounds[0] + lsy, y_bounds[1] - lsy
        if not y_min <= y_max:
            raise ValueError(f"road bounds {y_bounds} leave no room for road_lsy_m")
        return float(y_min), float(y_max)

    def _relevant(self, state: np.ndarray, obstacles, decel: np.ndarray) -> np.ndarray:
        """The obstacles (rows x, y, vx, vy) within the sensing range, at most max_obstacles of
        them: those the ego comes nearest to in the keep-out's own measure first — the least
        |q| of eq. 29 over the horizon, the ego and they at constant velocity, LSx of eqs.
        30–31 at the ego's speed. (The nearest by distance would fill the slots with
        vehicles on the other carriageway or behind, and leave out a vehicle stopped far
        ahead in the ego's lane, the one that matters on ice.)"""
        c = self.constants
        obstacles = np.asarray(obstacles, float).reshape(-1, 4)
        if not np.isfinite(obstacles).all():
            raise ValueError("obstacles must be finite")
        seen = np.hypot(obstacles[:, 0] - state[0], obstacles[:, 1] - state[1])
        obstacles = obstacles[seen <= c.sensing_range_m]
        if len(obstacles) <= c.max_obstacles:
            return obstacles
        t = self.dt * np.arange(self.horizon + 1)
        relative = state[:2] - obstacles[:, :2]  # the ego relative to each, (n, 2)
        path = relative[:, None] + t[None, :, None] * (state[2:] - obstacles[:, 2:])[:, None]
        xr, yr = path[..., 0], path[..., 1]  # (n, H+1)
        mu = decel[0] / GRAVITY
        front = longitudinal_safety_distance(state[2], obstacles[:, 2], mu, c.lsx0_m)[:, None]
        depth = np.hypot(xr / np.where(xr <= 0, front, c.lsx0_m), yr / c.lsy_m).min(axis=1)
        return obstacles[np.argsort(depth, kind="stable")[: c.max_obstacles]]

    def _braking_plan(self, state: np.ndarray, decel: np.ndarray):
        """The contingency plan (module doc): in lane — the lateral speed damped first,
        ay_k = clip(−vy_k/Δt, ±a_k) — braking with the rest of the circle a_k = η·μ̂_k·g, not
        below standstill; its states (H+1, 4), inputs (H, 2)."""
        dt, rows, inputs = self.dt, [tuple(state)], []
        for limit in decel.tolist():  # (a loop over floats: 20 numpy calls would cost more)
            vx, vy = rows[-1][2:]
            ay = min(max(-vy / dt, -limit), limit)
            ax = -min(math.sqrt(max(limit * limit - ay * ay, 0.0)), max(vx, 0.0) / dt)
            inputs.append((ax, ay))
            rows.append(tuple(advance(rows[-1], inputs[-1], dt)))
        return np.array(rows), np.array(inputs)


class _Unconstrained:
    """Eq. 34 without its inequality constraints, solved once for every initial state: the
    optimal inputs are linear and the optimal cost quadratic in the initial deviations
    z0 = (0, y0 − y_ref, vx0 − v_ref, vy0) (batch least squares over the double integrator).
    Its plan is the reference of a hypothesis that has no previous plan, its cost the base of
    the lower bound (module doc)."""

    def __init__(self, c: MpcConstants, dt: float):
        h = c.horizon
        a = np.eye(4)
        a[0, 2] = a[1, 3] = dt
        b = np.array([[dt**2 / 2, 0.0], [0.0, dt**2 / 2], [dt, 0.0], [0.0, dt]])
        powers = [np.linalg.matrix_power(a, k) for k in range(h + 1)]
        phi = np.vstack(powers[1:])  # (4H, 4): z_k = A^k·z0 + Σ A^(k−1−j)·B·u_j
        gamma = np.zeros((4 * h, 2 * h))
        for k in range(1, h + 1):
            for j in range(k):
                gamma[4 * (k - 1) : 4 * k, 2 * j : 2 * j + 2] = powers[k - 1 - j] @ b
        q = np.tile([0.0, c.alpha_y, c.w_v, 0.0], h)
        hessian = gamma.T @ (q[:, None] * gamma) + np.diag(np.tile([c.s_ax, c.s_ay], h))
        gain = -np.linalg.solve(hessian, gamma.T @ (q[:, None] * phi))  # u* = gain·z0
        self._states = phi + gamma @ gain  # (4H, 4): the optimal z_k from z0
        self._cost = phi.T @ (q[:, None] * phi) + phi.T @ (q[:, None] * (gamma @ gain))
        self._dt, self._h, self._w_v = dt, h, c.w_v

    def _deviation(self, state, y_ref, v_ref) -> np.ndarray:
        return np.array([0.0, state[1] - y_ref, state[2] - v_ref, state[3]])

    def lower_bound(self, state, y_ref: float, v_ref: float, vx_upper: np.ndarray) -> float:
        """A lower bound of the constrained optimum from `state` with the speed bounds v̄_k
        (H,). Eq. 34 and the dynamics split into a longitudinal part (δvx, ax) and a lateral
        one (δy, vy, ay), each at least its unconstrained optimum; the longitudinal part is
        also at least w_v·Σ max(v_ref − v̄_k, 0)², since eq. 25 keeps δvx_k ≤ v̄_k − v_ref."""
        longitudinal = self._cost[2, 2] * (state[2] - v_ref) ** 2
        capped = self._w_v * np.sum(np.square(np.maximum(v_ref - vx_upper, 0.0)))
        lateral = np.array([0.0, state[1] - y_ref, 0.0, state[3]])
        return float(max(longitudinal, capped) + lateral @ self._cost @ lateral)

    def plan(self, state, y_ref: float, v_ref: float) -> np.ndarray:
        """Its states (H+1, 4) in the absolute frame, row 0 the measured state."""
        z = (self._states @ self._deviation(state, y_ref, v_ref)).reshape(self._h, 4)
        t = self._dt * np.arange(1, self._h + 1)
        z[:, 0] += state[0] + v_ref * t
        z[:, 1:3] += [y_ref, v_ref]
        return np.vstack([state, z])


def build_problem(c: MpcConstants, dt: float, slots: int | None = None):
    """The cvxpy problem of the module docstring with `slots` keep-out slots (default
    max_obstacles), its Parameters and its variables by name.

    It is posed over the predicted states k = 1…H in deviations from the reference — x from the
    ego's measured position, δy = y − y_ref, δvx = vx − v_ref — so that eq. 34 is a plain sum of
    squares of variables (no auxiliary variables, a cost of natural scale for the solver's
    relative tolerances); the keep-out offsets r are given in the same frame. Without slots
    the along-road position x, which only the keep-out rows need, is no variable (≈ 15 % of
    the solve time; :class:`_ClarabelData` integrates it).
    """
    h, m = c.horizon, c.max_obstacles if slots is None else slots
    names = ("x", "dy", "dvx", "vy", "ax", "ay") if m else ("dy", "dvx", "vy", "ax", "ay")
    var = {name: cp.Variable(h, name=name) for name in names}
    par = {
        "x0": cp.Parameter(4, name="x0"),  # measured state: 0, δy, δvx, vy
        "mu_g": cp.Parameter(h, nonneg=True, name="mu_g"),  # a_k = η·μ̂_k·g [m/s²]
        "vx_upper": cp.Parameter(h, name="vx_upper"),  # v̄_k, eq. 25 with speed to sight
        "y_ref": cp.Parameter(name="y_ref"),
        "v_ref": cp.Parameter(name="v_ref"),
        "y_min": cp.Parameter(name="y_min"),  # road bounds less LSy_road (eq. 28)
        "y_max": cp.Parameter(name="y_max"),
    }
    x0, y_ref, v_ref = par["x0"], par["y_ref"], par["v_ref"]

    def at_previous_step(name: str, i: int):
        """The value one step earlier: x0's component i, then the predictions 1…H−1."""
        return cp.hstack([x0[i : i + 1], var[name][:-1]]) if h > 1 else x0[i : i + 1]

    tan_beta, half_dt2 = math.tan(c.beta_max_rad), 0.5 * dt**2
    dy, dvx, vy, ax, ay = (var[name] for name in ("dy", "dvx", "vy", "ax", "ay"))
    vx = dvx + v_ref
    constraints = [  # eq. 23 with the ½·u·Δt² term
        dy == at_previous_step("dy", 1) + dt * at_previous_step("vy", 3) + half_dt2 * ay,
        dvx == at_previous_step("dvx", 2) + dt * ax,  # eq. 20
        vy == at_previous_step("vy", 3) + dt * ay,  # eq. 22
        cp.SOC(par["mu_g"], cp.vstack([ax, ay]), axis=0),  # eq. 24
        vx >= 0,
        vx <= par["vx_upper"],  # eq. 25, speed to sight
        vy <= tan_beta * vx,
        -vy <= tan_beta * vx,  # eq. 27
        dy + y_ref >= par["y_min"],
        dy + y_ref <= par["y_max"],  # eq. 28
    ]
    cost = (
        c.alpha_y * cp.sum_squares(dy)
        + c.w_v * cp.sum_squares(dvx)
        + c.s_ax * cp.sum_squares(ax)
        + c.s_ay * cp.sum_squares(ay)
    )  # eq. 34
    if m:
        x = var["x"]
        for name in ("nx", "ny", "nv", "r"):
            par[name] = cp.Parameter((m, h), name=name)
        var["slack"] = slack = cp.Variable(m, name="slack")  # each slot's largest violation [m]
        previous_vx = at_previous_step("dvx", 2) + v_ref
        constraints += [  # eq. 21 with the ½·u·Δt² term, eqs. 29–31
            x == at_previous_step("x", 0) + dt * previous_vx + half_dt2 * ax,
            cp.multiply(par["nx"], x[None, :])
            + cp.multiply(par["ny"], dy[None, :])
            + cp.multiply(par["nv"], dvx[None, :])
            + slack[:, None]
            >= par["r"],
            slack >= 0,
        ]
        penalty = KEEP_OUT_PENALTY * max(c.alpha_y, c.w_v, c.s_ax, c.s_ay)
        cost += penalty * cp.sum(slack)  # the exact penalty of the softened keep-out
    return cp.Problem(cp.Minimize(cost), constraints), par, var


class _ClarabelData:
    """cvxpy's canonicalisation of the problem for Clarabel as an affine map from the
    Parameter values to Clarabel's data, and a persistent Clarabel solver updated with it.

    cvxpy's parametrised cone program holds the map as sparse tensors: ``q`` ((n+1) × (p+1))
    gives [q; offset] and ``A`` (m·(n+1) × (p+1)) the entries of [A_c | b_c] in column-major
    order, from the parameter vector [θ; 1] (each Parameter flattened in column-major order at
    its column). Its constraints read A_c·x + b_c ∈ K; Clarabel's A·x + s = b, s ∈ K, so
    A = −A_c and b = b_c. P and q hold only the constant weights; of A only the entries that
    depend on a Parameter are updated.
    """

    def __init__(self, problem, parameters: dict, variables: dict, c: MpcConstants, dt: float):
        self.problem, self.parameters, self._dt = problem, parameters, dt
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
        columns = {name: np.arange(n)[cut] for name, cut in self._var_slices.items()}
        self._state_columns = np.column_stack([columns[v] for v in ("dy", "dvx", "vy")])
        self._input_columns = np.column_stack([columns[v] for v in ("ax", "ay")])

        tensor = sp.csr_array(prog.A)
        m = tensor.shape[0] // (n + 1)
        entries = np.flatnonzero(np.diff(tensor.indptr))  # rows of the tensor that are used
        in_a = entries < m * n
        a_rows, a_cols = entries[in_a] % m, entries[in_a] // m  # column-major: CSC order
        map_a = -tensor[entries[in_a]]
        self._a_varying = np.flatnonzero(np.diff(sp.csr_array(map_a[:, :-1]).indptr) > 0)
        if constant_column != prog.total_param_size:
            raise RuntimeError("cvxpy's parameter vector does not end with its constant")
        self._map_a = map_a[self._a_varying]
        self._map_b, self._b_rows = tensor[entries[~in_a]], entries[~in_a] - m * n
        map_q = sp.csr_array(prog.q)[:n]
        if map_q[:, :-1].nnz:
            raise RuntimeError("the cost of the MPC must not depend on a Parameter")
        self._b = np.zeros(m)
        self._keep_out_slack = c.keep_out_slack_m
        q = map_q @ self._theta
        a = sp.csc_array(
            (map_a @ self._theta, a_rows, np.searchsorted(a_cols, np.arange(n + 1))), (m, n)
        )
        p_full, *_ = prog.apply_parameters(quad_obj=True)
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False  # data updates need the problem as given
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = c.tol
        settings.max_iter = c.max_iter
        # ≈ 30 % of the solve time; without it the statuses of 4500 random solves and the
        # tests' 1e-5 agreement with other solvers are unchanged (regularisation stays on)
        settings.iterative_refinement_enable = False
        self._solver = clarabel.DefaultSolver(
            sp.triu(p_full).tocsc(), q, a, self._evaluate_b({}), dims_to_solver_cones(data["dims"]),
            settings,
        )  # fmt: skip
        self._check_against_cvxpy(prog, a)

    def _evaluate_b(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """Set the parameter vector to these values; Clarabel's b for it."""
        for name, value in values.items():
            flat = np.ravel(value, order="F")
            column = self._columns[name]
            self._theta[column : column + flat.size] = flat
        self._b[self._b_rows] = self._map_b @ self._theta
        return self._b.copy()

    def _check_against_cvxpy(self, prog, a_pattern) -> None:
        """The map reproduces cvxpy's own data at random values (guards against a change of
        cvxpy's internal layout); leaves those values in the Parameters."""
        rng = np.random.default_rng(0)
        values = {name: rng.uniform(0.5, 1.5, p.shape) for name, p in self.parameters.items()}
        for name, value in values.items():
            self.parameters[name].value = value
        _, _, _, a_ref, b_ref = prog.apply_parameters(quad_obj=True)
        b = self._evaluate_b(values)
        a = a_pattern.copy()
        a.data[self._a_varying] = self._map_a @ self._theta
        if not (np.allclose(b, b_ref) and np.allclose(a.toarray(), -a_ref.toarray())):
            raise RuntimeError("cvxpy's parameter-to-data map has an unexpected layout")

    def solve(self, values: dict[str, np.ndarray]):
        """Status (optimal | infeasible | fallback) and, when Clarabel solved it (optimal, or
        infeasible by a keep-out entered), the predicted states (H, 4) in the problem's frame,
        the inputs (H, 2) and the cost; else None."""
        b = self._evaluate_b(values)
        self._solver.update(A=(self._a_varying, self._map_a @ self._theta), b=b)
        solution = self._solver.solve()
        status = str(solution.status)
        if status in _INFEASIBLE:
            return INFEASIBLE, None
        if status not in _SOLVED:
            return FALLBACK, None
        z = np.asarray(solution.x)
        inputs = z[self._input_columns]
        if "x" in self._var_slices:
            x = z[self._var_slices["x"]]
        else:  # eq. 21 with the ½·u·Δt² term, from x − x_ego = 0
            dvx = z[self._var_slices["dvx"]]
            vx = np.r_[values["x0"][2], dvx[:-1]] + values["v_ref"]
            x = np.cumsum(self._dt * vx + 0.5 * self._dt**2 * inputs[:, 0])
        states = np.column_stack([x, z[self._state_columns]])
        slack = z[self._var_slices["slack"]] if "slack" in self._var_slices else np.zeros(1)
        status = INFEASIBLE if slack.max() > self._keep_out_slack else OPTIMAL
        return status, (states, inputs, float(solution.obj_val))
