"""Ego MPC solve time per step (SPEC §8; issue target at H = 20: median ≤ 2 ms, p95 ≤ 4 ms).

    .venv/bin/python benchmarks/bench_mpc.py [--steps 600] [--rebuild-steps 30] [--horizon 20]

A closed loop on the MPC's own point-mass model, icy-obstacle-like: a 3-lane road, the ego at
30 m/s in lane 0 with μ̂ = 0.3, a stopped vehicle 280 m ahead in its lane and four background
vehicles (ahead in lanes 1 and 2, one behind in lane 1), all within sensing range.

- ``native``: ``EgoMpc.solve`` in the loop — the whole step (parameter values, cvxpy's
  parameter-to-data map, Clarabel's native ``update`` + ``solve``, result): what the loop pays.
  Its parameter values are recorded, and the other variants replay them (so they solve the
  same problems), each charged the time the parameter values took plus:
- ``cvxpy``: ``problem.solve(solver=CLARABEL)`` on the same DPP problem (cvxpy re-applies its
  cached parameter map and builds a new Clarabel solver);
- ``cvxpy_warm``: the same with ``warm_start=True`` (cvxpy keeps the Clarabel solver and calls
  its ``update``; presolve off);
- ``rebuild`` (the first ``--rebuild-steps`` steps): building the cvxpy problem anew, then
  solving it.

Prints one JSON record per variant: median, p95, mean and max [ms] of the wall time, and the
status counts; ``native_cpu`` is the process CPU time of the native step (less sensitive to
other load on the machine than the wall time).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import cvxpy as cp
import numpy as np

from coopest.config import MpcConfig
from coopest.control.mpc import EgoMpc, advance, build_problem

DT = 0.1
ROAD = (0.0, 9.6)
MU_HAT = 0.3


def scene() -> tuple[np.ndarray, np.ndarray]:
    """Ego state and the surrounding vehicles (x, y, vx, vy) at t = 0."""
    ego = np.array([0.0, 1.6, 30.0, 0.0])
    others = np.array(
        [
            [280.0, 1.6, 0.0, 0.0],  # stopped in the ego's lane
            [60.0, 4.8, 26.0, 0.0],
            [150.0, 4.8, 28.0, 0.0],
            [90.0, 8.0, 31.0, 0.0],
            [-40.0, 4.8, 30.0, 0.0],
        ]
    )
    return ego, others


def summary(name: str, ms: list[float], statuses: list[str]) -> dict:
    ms_arr = np.asarray(ms)
    return {
        "variant": name,
        "steps": len(ms_arr),
        "median_ms": round(float(np.median(ms_arr)), 3),
        "p95_ms": round(float(np.percentile(ms_arr, 95)), 3),
        "mean_ms": round(float(ms_arr.mean()), 3),
        "max_ms": round(float(ms_arr.max()), 3),
        "statuses": {s: statuses.count(s) for s in sorted(set(statuses))},
    }


def native_loop(mpc: EgoMpc, steps: int):
    """The closed loop with EgoMpc.solve: its step wall and CPU times [ms] and statuses, and
    every step's parameter values with the time [ms] they took (what the cvxpy variants
    start from)."""
    ego, others = scene()
    times, cpu_times, statuses, recorded = [], [], [], []
    for _ in range(steps):
        args = (ego, MU_HAT, 1.6, 30.0, others, ROAD)
        start = time.perf_counter()
        values = mpc.parameter_values(*args)
        recorded.append((values, 1e3 * (time.perf_counter() - start)))
        cpu_start = time.process_time()
        result = mpc.solve(*args)
        cpu_times.append(1e3 * (time.process_time() - cpu_start))
        times.append(result.solve_ms)
        statuses.append(result.status)
        ego = advance(ego, (result.ax, result.ay), DT)
        others = others + DT * np.column_stack([others[:, 2:], np.zeros((len(others), 2))])
    return times, cpu_times, statuses, recorded


def cvxpy_replay(config: MpcConfig, recorded, rebuild: bool = False, **options):
    """The recorded steps through problem.solve: parameter values time + setting them +
    solve [ms] (+ building the cvxpy problem when `rebuild`: every step anew), and the
    statuses."""
    times, statuses = [], []
    problem, parameters, _ = build_problem(config, DT)
    for values, values_ms in recorded:
        start = time.perf_counter()
        if rebuild:
            problem, parameters, _ = build_problem(config, DT)
        for name, value in values.items():
            parameters[name].value = value
        problem.solve(solver=cp.CLARABEL, **options)
        times.append(values_ms + 1e3 * (time.perf_counter() - start))
        statuses.append(problem.status)
    return times, statuses


def bench(steps: int, rebuild_steps: int, horizon: int) -> list[dict]:
    config = dataclasses.replace(MpcConfig(), horizon=horizon)
    mpc = EgoMpc(config, DT)
    tolerances = {"tol_gap_abs": config.tol, "tol_gap_rel": config.tol, "tol_feas": config.tol}
    times, cpu_times, statuses, recorded = native_loop(mpc, steps)
    records = [summary("native", times, statuses), summary("native_cpu", cpu_times, statuses)]
    cold = cvxpy_replay(config, recorded, warm_start=False, **tolerances)
    records.append(summary("cvxpy", *cold))
    warm = cvxpy_replay(config, recorded, warm_start=True, presolve_enable=False, **tolerances)
    records.append(summary("cvxpy_warm", *warm))
    if rebuild_steps:
        rebuilt = cvxpy_replay(config, recorded[:rebuild_steps], rebuild=True, **tolerances)
        records.append(summary("rebuild", *rebuilt))
    return records


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--rebuild-steps", type=int, default=30)
    parser.add_argument("--horizon", type=int, default=20)
    args = parser.parse_args()
    for record in bench(args.steps, args.rebuild_steps, args.horizon):
        print(json.dumps({"horizon": args.horizon, **record}))


if __name__ == "__main__":
    main()
