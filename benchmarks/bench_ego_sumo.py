"""What the ego costs SUMO itself: the bench ring's bare `simulationStep` with the bench's ego
(`ego.lateral = "lane_change"`: SUMO's continuous lane change, no sublane model) against the
same ring without the ego (target of model.md §14: within 1.2×).

    .venv/bin/python benchmarks/bench_ego_sumo.py [--vehicles 100 1000] [--steps 200] [--pairs 5]
                                                  [--set KEY=VALUE ...]

Each measurement is `coopest bench`'s bare-SUMO measurement in a fresh process (its warm-up,
then blocks of bare `simulationStep` calls, the median over blocks). With the ego, SUMO runs
with the ego's options (`--lanechange.duration`) and the ego is inserted at t = 0 as the loop
inserts it; SUMO then drives it (the MPC's commands are the loop's cost, not SUMO's). With
and without the ego alternate pair by pair, so that the noise of a shared machine hits both
alike; the ratio of each pair and the median over the pairs are printed, one JSON record per
fleet size. `--set ego.lateral="sublane" --set scenario.lateral_resolution_m=0.8` measures
what the sublane model would cost instead.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import statistics

from coopest.bench import BLOCKS, WARMUP, machine, measure_bare


def measure(vehicles: int, steps: int, pairs: int, overrides: tuple[str, ...]) -> dict:
    ctx = mp.get_context("spawn")
    with_ego, without = [], []
    for _ in range(pairs):
        for ego, into in ((True, with_ego), (False, without)):
            with ctx.Pool(1) as pool:
                args = (vehicles, max(1, steps // BLOCKS), BLOCKS, WARMUP, ego, overrides)
                into.append(pool.apply(measure_bare, args))
    ratios = [a / b for a, b in zip(with_ego, without, strict=True)]
    return {
        "vehicles": vehicles,
        "set": list(overrides),
        "pairs": pairs,
        "bare_ms_with_ego": with_ego,
        "bare_ms_without_ego": without,
        "ratio_per_pair": ratios,
        "ratio_median": statistics.median(ratios),
        "machine": machine(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vehicles", type=int, nargs="+", default=[100, 1000])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--pairs", type=int, default=5)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    for n in args.vehicles:
        print(json.dumps(measure(n, args.steps, args.pairs, tuple(args.set))), flush=True)


if __name__ == "__main__":
    main()
