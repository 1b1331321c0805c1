"""Sweep throughput: 1 vs 2 local workers, a Dask cluster of 2 workers vs the local pool, and
the start-up cost of a point.

One grid (the default experiment, shortened, over `--points` seeds: points of equal cost, so
that the last one does not run alone) is swept into fresh folders by `run_sweep` on 1 local
worker, on 2 local workers, and on a `dask.distributed.LocalCluster` of 2 worker processes
(1 thread each), `--repeats` times interleaved. Throughput is points per wall-clock minute of
the whole sweep, process start-up included, best of the repeats. Targets (issue 5): 2 workers
≥ 1.8 × 1 worker; Dask within 10 % of the local pool. The tables of all sweeps must be
identical (wall-clock columns aside).

Start-up of a point: one-step runs of the same experiment, one at a time, forked from the local
sweep's forkserver and started as a fresh process (as on a Dask worker), interleaved; a point's
start-up is the wall time of `run_point` minus the run's own `wall_s` (SUMO's start included
there), the median over `--startup-points`. Target (issue 12): ≤ 0.5 s.

The machine is shared: the script measures, before and after, how much parallel CPU it offers
(two CPU-bound processes at once against one alone, 2.0 on two idle cores); a ceiling below 2
caps any speed-up. Prints one JSON record. Run: ``.venv/bin/python benchmarks/bench_sweep.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from coopest import config
from coopest.sweep import WALL_COLUMNS, _forkserver, expand, point_task, run_point, run_sweep

BURN = "s = 0\nfor i in range(6_000_000):\n    s += i\n"


def parallel_ceiling() -> float:
    """Speed-up of 2 concurrent CPU-bound processes over 1 (2.0 on 2 idle cores)."""

    def wall(copies: int) -> float:
        t0 = time.perf_counter()
        procs = [subprocess.Popen([sys.executable, "-c", BURN]) for _ in range(copies)]
        for p in procs:
            p.wait()
        return time.perf_counter() - t0

    one = min(wall(1) for _ in range(2))
    two = min(wall(2) for _ in range(2))
    return 2 * one / two


def timed_sweep(exp: config.Experiment, out: Path, **kwargs) -> tuple[float, pd.DataFrame]:
    t0 = time.perf_counter()
    _, table = run_sweep(exp, out=out, progress=False, argv=["bench_sweep"], **kwargs)
    wall = time.perf_counter() - t0
    assert (table["status"] == "ok").all(), table[["run", "error"]]
    return wall, table.drop(columns=list(WALL_COLUMNS))


def startup_per_point(points: int, out: Path) -> dict[str, float]:
    """Median start-up [s] of one-step points forked from the forkserver and started as
    processes (module doc)."""
    exp = config.load(
        None, ["scenario.duration_s=0.1", f"sweep.seeds={list(range(1, points + 1))}"]
    )
    forkserver = _forkserver()
    startup: dict[str, list[float]] = {"forkserver": [], "process": []}
    for point in expand(exp):
        for name, server in (("forkserver", forkserver), ("process", None)):
            runs = out / name
            runs.mkdir(parents=True, exist_ok=True)
            task = point_task(point, runs, 0, ["bench_sweep"])
            t0 = time.perf_counter()
            result = run_point(task, forkserver=server)
            wall = time.perf_counter() - t0
            assert result["status"] == "ok", result["error"]
            startup[name].append(wall - result["summary"]["wall_s"])
    return {name: round(float(pd.Series(v).median()), 3) for name, v in startup.items()}


def main() -> None:
    # here, not at the top: the forkserver imports this script (`__main__`) before it forks the
    # points, and a Dask import there makes every fork slower
    from dask.distributed import LocalCluster

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=8, help="points (seeds of the same run)")
    ap.add_argument("--duration", type=float, default=60.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=2, help="interleaved repeats (best counts)")
    ap.add_argument("--startup-points", type=int, default=6, help="one-step points timed")
    args = ap.parse_args()
    seeds = list(range(1, args.points + 1))
    exp = config.load(None, [f"scenario.duration_s={args.duration}", f"sweep.seeds={seeds}"])
    ceiling = [parallel_ceiling()]
    walls: dict[str, list[float]] = {"local_1": [], "local_2": [], "dask_2": []}
    tables = []
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        for k in range(args.repeats):  # interleaved, so that a burst of load hits all three
            folder = Path(tmp) / str(k)
            for name, kwargs in (("local_1", {"workers": 1}), ("local_2", {"workers": 2})):
                wall, table = timed_sweep(exp, folder / name, **kwargs)
                walls[name].append(wall)
                tables.append(table)
            environ = dict(os.environ)  # LocalCluster exports its nanny settings to os.environ
            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True) as cluster:
                address = cluster.scheduler_address
                wall, table = timed_sweep(exp, folder / "dask_2", scheduler=address)
            os.environ.clear()
            os.environ.update(environ)
            walls["dask_2"].append(wall)
            tables.append(table)
        startup = startup_per_point(args.startup_points, Path(tmp) / "startup")
    ceiling.append(parallel_ceiling())
    best = {name: min(w) for name, w in walls.items()}
    record = {
        "points": args.points,
        "duration_s": args.duration,
        "repeats": args.repeats,
        "parallel_cpu_ceiling_before_after": [round(c, 3) for c in ceiling],
        "wall_s": {name: [round(v, 2) for v in w] for name, w in walls.items()},
        "points_per_min_best": {k: round(60 * args.points / v, 2) for k, v in best.items()},
        "speedup_2_vs_1": round(best["local_1"] / best["local_2"], 3),
        "dask_vs_local_2": round(best["local_2"] / best["dask_2"], 3),
        "identical_tables": all(t.equals(tables[0]) for t in tables),
        "startup_s_per_point_median": startup,
    }
    print(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
