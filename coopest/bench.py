"""`coopest bench`: cost of the full co-simulation step against the bare SUMO step.

The bench scenario is fixed so that figures compare across versions: a 3-lane
ring with 30 m of ring per vehicle (1000 vehicles → a 10 km ring, ≈ 33 veh/km/lane, ≈ 60
neighbours within 300 m), every vehicle connected, 300 m radio with the default radio model,
default estimator and consensus rates, recording at 1 Hz, and the ego driven by its MPC through
SUMO's continuous lane change (`ego.lateral = "lane_change"`: no sublane model, so the bare
step stays the ring's; `ego=False` leaves it out). Each fleet size runs in its own
process (one libsumo per process). After a warm-up, blocks of bare `simulationStep` calls
alternate with blocks of full loop steps, so that the noise of a shared machine hits both alike;
the medians over blocks are reported. A bare step measured in the same process flatters a slow
SUMO run, so every fleet size also runs bare SUMO alone in a separate process on the same ring
and demand (the ego inserted as the loop inserts it and then driven by SUMO, no coopest loop):
`sumo_separate_ms_per_step` and `ratio_separate`. Each record names the machine it was measured
on.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing as mp
import os
import platform
import resource
import statistics
import tempfile
import time
from pathlib import Path

from coopest import config
from coopest.recording import RunFolder

PARTS = ("sumo", "graph", "physics", "consensus", "map", "mpc", "record")
BLOCKS, WARMUP = 5, 100  # timed blocks per measurement, untimed steps before them
RING_M_PER_VEHICLE = 30.0
RING_LANES = 3


# The bench's ego: in the middle lane of the ring, at the ring traffic's speed
EGO = ("ego.enabled=true", 'ego.lateral="lane_change"', "ego.lane=1", "ego.depart_speed_mps=25")


def bench_experiment(
    vehicles: int,
    steps: int,
    blocks: int,
    warmup: int,
    ego: bool = True,
    overrides: tuple[str, ...] = (),
) -> config.Experiment:
    """The bench scenario (module docstring), then `overrides` (`--set`) on top."""
    ring_m = vehicles * RING_M_PER_VEHICLE / RING_LANES
    duration = (warmup + 2 * steps * blocks + 10) * 0.1
    return config.load(
        None,
        [
            "scenario.name=bench",
            'scenario.net="ring"',
            f"scenario.ring_length_m={ring_m}",
            f"scenario.duration_s={duration}",
            f"fleet.vehicles={vehicles}",
            "fleet.penetration=1.0",
            "record.interval_s=1.0",
            *(EGO if ego else ()),
            *overrides,
        ],
    )


def machine() -> dict:
    """What the figures were measured on."""
    cpu = platform.processor()
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "system": platform.platform(),
        "python": platform.python_version(),
    }


def measure_bare(
    vehicles: int, steps: int, blocks: int, warmup: int, ego: bool, overrides: tuple[str, ...]
) -> float:
    """Median ms per `simulationStep` of SUMO alone on the bench ring, in this (fresh) process,
    after as many steps as the loop's measurement had run before its own timed blocks. With
    `ego`, SUMO runs with the ego's options and the ego is inserted at t = 0 as the loop inserts
    it (its vType, speed and lane-change modes); SUMO then drives it."""
    from coopest.ego import Ego
    from coopest.sim.sumo import SumoSimulation

    exp = bench_experiment(vehicles, steps, blocks, warmup, ego, overrides)
    with tempfile.TemporaryDirectory(prefix="coopest-bench-") as work:
        sim = SumoSimulation(exp, Path(work) / "sumo")
        try:
            if ego:
                Ego(exp, sim, exp.scenario.step_length_s).before_step(0.0, ())
            for _ in range(warmup):
                sim.bare_step()
            bare = []
            for _ in range(blocks):
                t0 = time.perf_counter()
                for _ in range(steps):
                    sim.bare_step()
                bare.append((time.perf_counter() - t0) / steps * 1e3)
                for _ in range(steps):  # where the loop's full steps were
                    sim.bare_step()
        finally:
            sim.close()
    return statistics.median(bare)


def _measure(
    vehicles: int, steps: int, blocks: int, warmup: int, ego: bool, overrides: tuple[str, ...]
) -> dict:
    from coopest.loop import CoSimulation
    from coopest.runtime import tune_malloc
    from coopest.sim.sumo import SumoSimulation

    tune_malloc()
    exp = bench_experiment(vehicles, steps, blocks, warmup, ego, overrides)
    with tempfile.TemporaryDirectory(prefix="coopest-bench-") as work:
        work = Path(work)
        folder = RunFolder(work / "run")
        sim = SumoSimulation(exp, work / "sumo")
        try:
            cosim = CoSimulation(exp, sim, folder)
            for _ in range(warmup):
                cosim.step()
            bare, full = [], []
            parts = {p: [] for p in PARTS}
            for _ in range(blocks):
                t0 = time.perf_counter()
                for _ in range(steps):
                    sim.bare_step()
                t1 = time.perf_counter()
                before = dict(cosim.timings.seconds)
                for _ in range(steps):
                    cosim.step()
                t2 = time.perf_counter()
                bare.append((t1 - t0) / steps * 1e3)
                full.append((t2 - t1) / steps * 1e3)
                for p in PARTS:
                    parts[p].append((cosim.timings.seconds[p] - before.get(p, 0.0)) / steps * 1e3)
            present = len(cosim.fleet) - int(ego)  # the ring's vehicles (the ego is "ego")
        finally:
            sim.close()
            folder.discard()
    return {
        "vehicles": vehicles,
        "ego": ego,
        "set": list(overrides),
        "vehicles_present": present,
        "steps": steps * blocks,
        "sumo_ms_per_step": statistics.median(bare),
        "total_ms_per_step": statistics.median(full),
        "ratio": statistics.median(full) / statistics.median(bare),
        "breakdown_ms_per_step": {p: statistics.median(v) for p, v in parts.items()},
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def run_bench(
    vehicles: list[int],
    steps: int,
    blocks: int = BLOCKS,
    warmup: int = WARMUP,
    out: Path | None = None,
    ego: bool = True,
    overrides: tuple[str, ...] = (),
) -> list[dict]:
    """One record per fleet size (JSON, docs/results.md), each measured in a fresh process;
    `ego`: with the bench's ego (`"ego": true` in the record); `overrides`: `--set` keys on
    the bench scenario (`"set"` in the record)."""
    ctx = mp.get_context("spawn")
    records = []
    for n in vehicles:
        args = (n, max(1, steps // blocks), blocks, warmup, ego, overrides)
        with ctx.Pool(1) as pool:
            record = pool.apply(_measure, args)
        with ctx.Pool(1) as pool:
            separate = pool.apply(measure_bare, args)
        record["sumo_separate_ms_per_step"] = separate
        record["ratio_separate"] = record["total_ms_per_step"] / separate
        record["machine"] = machine()
        print(json.dumps(record), flush=True)
        records.append(record)
    if out is not None:
        out.write_text(json.dumps(records, indent=2) + "\n", encoding="utf-8")
    return records
