"""`coopest sweep`: one experiment over a grid of keys and seeds, run by run (docs/sweeps.md).

Points. The `[sweep]` axes (dotted keys, or several keys set together) span a grid, their
Cartesian product in file order (the last axis varies fastest); every grid point is run once
per replicate seed of `sweep.seeds` (`scenario.seed` when empty). Point (g, r), with g the grid
index and r the replicate seed, is the run `p<g>-seed<r>`; its `scenario.seed` is

    SeedSequence(r).spawn(grid points)[g].generate_state(1)[0] & 0x7FFFFFFF

(equivalently ``SeedSequence(r, spawn_key=(g,))``; the top bit is cleared because SUMO's
``--seed`` is a signed 32-bit integer), or with ``sweep.paired = true`` the same value of
``SeedSequence(r)`` for every g (common random numbers). A point's seed depends only on (r, g),
so the results cannot depend on the number or kind of workers, nor on the order runs finish.

Execution. Every point is a fresh process that runs SUMO in-process (one libsumo per process)
and publishes its run folder atomically (`coopest.recording.RunFolder`). A point that raises,
exceeds `sweep.timeout_s` or whose process dies is recorded as failed with its error; the
partial folder is removed and the other points go on. Locally at most `workers` such processes
run at once (threads only wait on them), each forked from the sweep's forkserver
(multiprocessing), a process that has imported coopest, numpy, scipy, pandas and numba's
kernels' modules (`FORKSERVER_PRELOAD`) but never libsumo, so that a point does not pay ≈ 1 s
of imports; it gets the sweep's environment and working directory at its start. With a Dask
scheduler each point is one Dask task that starts ``python -m coopest.sweep FOLDER`` (the point's
resolved experiment on stdin) on a worker, so Dask schedules, and a Dask worker never holds
SUMO itself (its processes are daemonic: multiprocessing forks none from them).

Faults. On Linux a point process dies with the process that started it (a killed sweep or Dask
worker), so a point Dask reruns elsewhere never meets a stale one still writing. An interrupted
sweep (SIGINT, SIGTERM) stops its running points: each is sent SIGINT (its run removes its
temporary folders) and killed if it is still there after `STOP_GRACE_S`; the points not started
never start; the table holds the points that finished, so that `--resume` runs the others.

Test-only hook: the environment variable ``COOPEST_TEST_CRASH_AT="RUN_ID:MODE[,RUN_ID:MODE]"``
makes the process of each named point fail at the first recorded step of its run, while its
run folder is being written: MODE `exit` kills it with SIGKILL (a dying worker), `raise` raises
RuntimeError in the run. It is read only by the point processes and has no effect when unset.
"""

from __future__ import annotations

import contextlib
import copy
import ctypes
import dataclasses
import itertools
import json
import math
import multiprocessing
import multiprocessing.connection
import multiprocessing.context
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
import traceback
import uuid
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from coopest import config, interrupts
from coopest.errors import BadInput

RUNS_DIR = "runs"
SWEEP_TABLE = "sweep"  # sweep.parquet and sweep.csv
SWEEP_CONFIG = "sweep.toml"  # the resolved experiment, [sweep] included
CRASH_ENV = "COOPEST_TEST_CRASH_AT"
WALL_COLUMNS = ("wall_s", "real_time_factor")  # the only columns that vary between repeats
_SEED_MASK = 0x7FFFFFFF
POLL_S = 0.5  # how often a waiting point checks whether it has to stop
STOP_GRACE_S = 10.0  # a point process asked to stop (SIGINT) is killed after this long
_PR_SET_PDEATHSIG = 1  # linux/prctl.h
INTERRUPTED = "interrupted"  # the error of a point stopped by an interrupted sweep
# imported by the forkserver of a local sweep before it forks the points (not coopest.sim.sumo,
# whose libsumo each point imports for itself: one libsumo per process); "__main__", the
# program that runs the sweep, imported once there rather than again by every point
# (multiprocessing's rule: a script that sweeps guards its work with `if __name__ == "__main__"`)
FORKSERVER_PRELOAD = ("__main__", "coopest.sweep", "coopest.runner", "coopest.loop")


@dataclass(frozen=True)
class Point:
    """One run of a sweep: grid point `index` with replicate seed `replicate`."""

    index: int
    replicate: int
    seed: int
    run_id: str
    values: dict[str, Any]  # swept dotted key → value (raw TOML value)
    experiment: config.Experiment


def axis_keys(sweep: config.SweepConfig) -> list[str]:
    """Every swept dotted key, in grid order (an axis "a,b" gives a and b)."""
    return [key for axis, _ in sweep.grid for key in axis.split(",")]


def point_seed(replicate: int, grid_index: int, paired: bool = False) -> int:
    """The `scenario.seed` of grid point `grid_index` in replicate `replicate` (module doc)."""
    seq = np.random.SeedSequence(replicate, spawn_key=() if paired else (grid_index,))
    return int(seq.generate_state(1)[0]) & _SEED_MASK


def expand(exp: config.Experiment) -> list[Point]:
    """The points of `exp`'s sweep, each a complete experiment checked like `coopest run`'s
    (BadInput naming the point and key); grid-major, then replicates in `seeds` order."""
    from coopest.checks import check_experiment

    sweep = exp.sweep
    replicates = sweep.seeds or (exp.scenario.seed,)
    if len(set(replicates)) != len(replicates):
        raise BadInput("sweep.seeds: every seed must be different")
    axes = [(axis.split(","), values) for axis, values in sweep.grid]
    combos = list(itertools.product(*(values for _, values in axes)))
    width = max(3, len(str(len(combos) - 1)))
    base = config.to_dict(dataclasses.replace(exp, sweep=config.SweepConfig()))
    points = []
    for g, combo in enumerate(combos):
        values: dict[str, Any] = {}
        for (keys, _), value in zip(axes, combo, strict=True):
            values.update(zip(keys, value if len(keys) > 1 else (value,), strict=True))
        for r in replicates:
            run_id = f"p{g:0{width}d}-seed{r}"
            seed = point_seed(r, g, sweep.paired)
            data = copy.deepcopy(base)
            for key, value in {**values, "scenario.seed": seed}.items():
                *sections, name = key.split(".")
                node = data
                for s in sections:
                    node = node.setdefault(s, {})
                node[name] = value
            try:
                point_exp = config.from_dict(data)
                check_experiment(point_exp)
            except BadInput as exc:
                raise BadInput(f"sweep point {run_id} ({_describe(values)}): {exc}") from None
            points.append(Point(g, r, seed, run_id, values, point_exp))
    return points


def _describe(values: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in values.items()) or "no swept key"


# ------------------------------------------------------------------------------ one point


def point_task(point: Point, runs: Path, timeout_s: float, argv: list[str]) -> dict[str, Any]:
    """The task of `run_point` for `point`, its run folder to be made in `runs` (absolute)."""
    return {
        "run_id": point.run_id,
        "runs_dir": str(runs),
        "toml": config.to_toml(point.experiment),
        "timeout_s": timeout_s,
        "argv": argv,
    }


def _never() -> bool:
    return False


def run_point(
    task: dict[str, Any],
    stop: Callable[[], bool] = _never,
    forkserver: multiprocessing.context.BaseContext | None = None,
) -> dict[str, Any]:
    """Run one point in a fresh process and wait for it (a local thread or a Dask task).

    `task` holds `run_id`, `runs_dir` (absolute), `toml` (the point's experiment),
    `timeout_s` (0 = none) and `argv` (recorded in meta.json); the point is stopped (module
    doc) once `stop()` is true. The process is forked from `forkserver` (a multiprocessing
    forkserver context whose server has imported coopest) or, without one, started as
    ``python -m coopest.sweep``. Returns `status` (ok or failed), `error` (one line, empty when
    ok) and `summary` (summary.json, empty when failed).
    """
    runs = Path(task["runs_dir"])
    folder = runs / task["run_id"]
    if (folder / "summary.json").is_file():  # an earlier attempt (its Dask worker died later)
        return _ok(folder)
    remove_partial(runs, task["run_id"])  # of an earlier attempt killed with its Dask worker
    if stop():
        return _failed(INTERRUPTED)
    child_task = {"toml": task["toml"], "argv": task["argv"]}
    if forkserver is None:
        payload = json.dumps({**child_task, "parent": os.getpid()})
        cmd = [sys.executable, "-m", "coopest.sweep", str(folder)]
        pipes = {"stdin": subprocess.PIPE, "stdout": subprocess.PIPE, "stderr": subprocess.PIPE}
        proc = subprocess.Popen(cmd, **pipes, text=True, env=_point_environment())
    else:  # its parent is the forkserver, whose pid it asks for itself
        payload = json.dumps(child_task)
        proc = _ForkedPoint(forkserver, folder, payload)
    with proc:
        try:
            stderr, why = _wait(proc, payload, task["timeout_s"], stop)
        finally:
            if proc.poll() is None:  # this thread failed (e.g. stop() raised)
                proc.kill()
    timed_out = why not in (None, INTERRUPTED)
    if proc.returncode == 0 and not timed_out:  # finished, if need be as it was being stopped
        return _ok(folder)
    remove_partial(runs, task["run_id"])
    if timed_out:  # it may have finished all the same (a signal lost at its start)
        shutil.rmtree(folder, ignore_errors=True)
    return _failed(why or _process_error(proc.returncode, stderr))


# Held while a forked point's process is started or its exit status read: Process.start reaps
# the other points' ended processes, and two threads reading one exit status at once leave one
# of them with 255 (multiprocessing's forkserver reads it from a pipe, once).
_REAPING = threading.Lock()


class _ForkedPoint:
    """A point process forked from a forkserver: the part of subprocess.Popen's interface that
    run_point uses. Its task goes in as an argument, its stdout to /dev/null and its stderr to
    a file beside the run folder (`.RUN_ID.stderr`, removed with the partial folders), read
    once it has ended."""

    def __init__(self, forkserver, folder: Path, payload: str):
        self.stderr_path = folder.with_name(f".{folder.name}.stderr")
        self._process = forkserver.Process(
            target=_forked_main,
            args=(str(folder), payload, str(self.stderr_path), os.getcwd(), _point_environment()),
            name=f"coopest point {folder.name}",
        )
        self._exitcode: int | None = None  # kept once the process object is closed
        with _REAPING:
            self._process.start()

    @property
    def returncode(self) -> int | None:
        if self._exitcode is None:
            with _REAPING:
                return self._process.exitcode
        return self._exitcode

    def poll(self) -> int | None:
        return self.returncode

    def communicate(self, _input: str | None = None, timeout: float | None = None):
        """(None, its stderr) once it has ended; TimeoutExpired if it is still running."""
        if not multiprocessing.connection.wait([self._process.sentinel], timeout):
            raise subprocess.TimeoutExpired(self._process.name, timeout)
        with _REAPING:
            self._process.join()
        try:
            return None, self.stderr_path.read_text(encoding="utf-8", errors="replace")
        except FileNotFoundError:  # killed before it opened the file
            return None, ""

    def send_signal(self, sig: int) -> None:
        if self.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self._process.pid, sig)

    def kill(self) -> None:
        self._process.kill()

    def __enter__(self) -> _ForkedPoint:
        return self

    def __exit__(self, *exc) -> None:
        multiprocessing.connection.wait([self._process.sentinel])
        with _REAPING:
            self._process.join()
            self._exitcode = self._process.exitcode
            self._process.close()
        self.stderr_path.unlink(missing_ok=True)


def _wait(
    proc: subprocess.Popen, stdin: str, timeout_s: float, stop: Callable[[], bool]
) -> tuple[str, str | None]:
    """Give a point process its task and wait for it: (its stderr, None) when it ended by
    itself, else (stderr, why it was stopped: `stop()` or `timeout_s` elapsed, 0 = none)."""
    deadline = time.monotonic() + timeout_s if timeout_s else math.inf
    pending: str | None = stdin  # communicate() takes the input once
    while True:
        wait_s = min(POLL_S, max(deadline - time.monotonic(), 0.0))
        try:
            return proc.communicate(pending, timeout=wait_s)[1], None
        except subprocess.TimeoutExpired:
            pending = None
        if stop():
            why = INTERRUPTED
        elif time.monotonic() >= deadline:
            why = f"timed out after {timeout_s:g} s (sweep.timeout_s)"
        else:
            continue
        proc.send_signal(signal.SIGINT)  # its run unwinds and removes its temporary folders
        try:
            return proc.communicate(timeout=STOP_GRACE_S)[1], why
        except subprocess.TimeoutExpired:
            proc.kill()
            return proc.communicate()[1], why


def _ok(folder: Path) -> dict[str, Any]:
    return {"status": "ok", "error": "", "summary": _read_summary(folder)}


def _failed(error: str) -> dict[str, Any]:
    return {"status": "failed", "error": error, "summary": {}}


def _point_environment() -> dict[str, str]:
    """The environment of a point process: this process's, except, on a Dask worker, the
    variables its nanny set for the worker alone (`distributed.nanny.pre-spawn-environ`:
    MALLOC_TRIM_THRESHOLD_ = 65536 and single-threaded BLAS). They tune the worker's own memory
    use; inherited, the trim threshold slows a SUMO run by ≈ 10 % on a small VM, so a point
    would run slower on Dask than locally."""
    env = dict(os.environ)
    try:
        from distributed import get_worker

        get_worker()
    except (ImportError, ValueError):  # not on a Dask worker
        return env
    import dask

    for key, value in dask.config.get("distributed.nanny.pre-spawn-environ", {}).items():
        if env.get(key) == str(value):
            del env[key]
    return env


def _read_summary(folder: Path) -> dict[str, Any]:
    return json.loads((folder / "summary.json").read_text(encoding="utf-8"))


def _process_error(returncode: int, stderr: str) -> str:
    """One line: the point's last stderr line, or how its process died."""
    if returncode < 0:
        try:
            name = signal.Signals(-returncode).name
        except ValueError:
            name = f"signal {-returncode}"
        return f"run process killed by {name}"
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    last = lines[-1] if lines else "no error message"
    return f"exit status {returncode}: {last}"


def remove_partial(runs: Path, run_id: str | None = None) -> None:
    """Remove the temporary folders (and files) of unfinished runs (of `run_id`, or of every
    run)."""
    pattern = f".{run_id}.*" if run_id else ".*"
    for tmp in runs.glob(pattern):
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        else:  # a forked point's stderr file
            tmp.unlink(missing_ok=True)


def _child_main(argv: list[str]) -> int:
    """Entry of a point's process started as ``python -m coopest.sweep FOLDER``: the
    experiment (JSON {toml, argv}) on stdin → run folder."""
    return _point_main(Path(argv[0]), json.loads(sys.stdin.read()))


def _forked_main(folder: str, payload: str, stderr_path: str, cwd: str, env: dict) -> None:
    """Entry of a point's process forked from the sweep's forkserver: the environment and
    working directory of the sweep at the point's start (as a started process would have
    them), stdout to /dev/null, stderr into `stderr_path`."""
    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    tempfile.tempdir = None  # found again from this TMPDIR, not the forkserver's
    with open(os.devnull, "wb") as null:
        os.dup2(null.fileno(), 1)
    error = os.open(stderr_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    os.dup2(error, 2)
    os.close(error)
    sys.exit(_point_main(Path(folder), json.loads(payload)))


def _point_main(folder: Path, task: dict[str, Any]) -> int:
    """Run the point's experiment into `folder` (exit status 0, or 1 with the error's line
    last on stderr)."""
    from coopest.runner import run_experiment

    _die_with_parent(task.get("parent"))
    try:
        exp = config.from_dict(tomllib.loads(task["toml"]))
        faults = _test_faults(folder)
        with interrupts.unwinding():  # SIGINT: the sweep stops this point
            run_experiment(exp, out=folder, progress=False, argv=task["argv"], observers=faults)
    except Exception as exc:
        traceback.print_exc()
        message = " ".join(str(exc).split())  # one line
        print(f"{type(exc).__name__}: {message}", file=sys.stderr)
        return 1
    finally:
        sys.stderr.flush()
    return 0


def _die_with_parent(parent: int | None) -> None:
    """Linux: SIGKILL this process when the thread that started it ends, i.e. when its sweep,
    Dask worker or forkserver process dies (the sweep's forkserver ends with the sweep), and
    at once if `parent` (default: its parent now) is gone already; elsewhere nothing."""
    if not sys.platform.startswith("linux"):
        return
    parent = os.getppid() if parent is None else parent
    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # it died before prctl
        os._exit(1)


class _TestFault:
    """Test-only (module doc): an observer of the run that fails it at its first recorded
    step, when the tables of its temporary folder are open."""

    def __init__(self, mode: str):
        self.mode = mode

    def observe(self, snapshot) -> None:
        if not snapshot.record:
            return
        if self.mode == "exit":
            os.kill(os.getpid(), signal.SIGKILL)
        raise RuntimeError(f"test fault ({CRASH_ENV})")


def _test_faults(folder: Path) -> list[_TestFault]:
    wanted = dict(item.rsplit(":", 1) for item in os.environ.get(CRASH_ENV, "").split(",") if item)
    mode = wanted.get(folder.name)
    if mode is None:
        return []
    if mode not in ("exit", "raise"):
        raise BadInput(f"{CRASH_ENV}: mode {mode!r} is not exit or raise")
    return [_TestFault(mode)]


def default_sweep_folder(exp: config.Experiment) -> Path:
    """results/<experiment-name>/ (docs/results.md)."""
    from coopest.runner import RESULTS_DIR

    return RESULTS_DIR / exp.scenario.name


def _done(points: list[Point], runs: Path) -> set[str]:
    """Run ids already complete in `runs` (for --resume); BadInput if a folder there was run
    with a different experiment than its point now has."""
    done = set()
    for p in points:
        folder = runs / p.run_id
        if not folder.exists():
            continue
        try:
            text = (folder / "config.toml").read_text(encoding="utf-8")
            same = config.from_dict(tomllib.loads(text)) == p.experiment
        except (OSError, tomllib.TOMLDecodeError, BadInput):
            same = False
        if not same or not (folder / "summary.json").is_file():
            raise BadInput(
                f"{folder}: was not run with this experiment's point {p.run_id} "
                "(grid or keys changed?): choose another --out"
            )
        done.add(p.run_id)
    return done


def run_sweep(
    exp: config.Experiment,
    out: Path | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
    argv: list[str] | None = None,
) -> tuple[Path, pd.DataFrame]:
    """Run every point of `exp`'s sweep into `out` (default results/<name>/) and write
    `sweep.parquet` / `sweep.csv`; returns the folder and the table (one row per point).

    `workers` local processes at once (default: the CPU count), or the Dask cluster at
    `scheduler` (``tcp://HOST:PORT``). With `resume`, points whose run folder is complete are
    kept and only failed or missing points run. Bad input raises BadInput before anything is
    written.
    """
    out = Path(out) if out is not None else default_sweep_folder(exp)
    runs = (out / RUNS_DIR).resolve()
    workers = (os.cpu_count() or 1) if workers is None else workers
    if workers < 1:
        raise BadInput(f"--workers: must be at least 1, got {workers}")
    points = expand(exp)
    if not resume and (runs.exists() or (out / f"{SWEEP_TABLE}.parquet").exists()):
        raise BadInput(f"{out}: holds a sweep already (use --resume, or another --out)")
    done = _done(points, runs) if resume else set()
    todo = [p for p in points if p.run_id not in done]
    submit = _dask_runner(scheduler) if scheduler else _local_runner(workers)

    runs.mkdir(parents=True, exist_ok=True)
    remove_partial(runs)
    (out / SWEEP_CONFIG).write_text(config.to_toml(exp), encoding="utf-8")
    argv = list(argv if argv is not None else sys.argv)
    tasks = [point_task(p, runs, exp.sweep.timeout_s, argv) for p in todo]
    results = {p.run_id: _ok(runs / p.run_id) for p in points if p.run_id in done}
    bar = tqdm(total=len(tasks), unit="run", desc=exp.scenario.name, disable=not progress)
    failed = 0
    try:
        # closing: on an interrupt the runner stops its running points before the table
        with bar, contextlib.closing(submit(tasks)) as finished:
            for run_id, result in finished:
                results[run_id] = result
                failed += result["status"] != "ok"
                bar.set_postfix(failed=failed, refresh=False)
                bar.update()
    finally:
        remove_partial(runs)  # of points killed with their Dask worker and not rerun
        for p in points:  # published while the sweep was being interrupted
            if p.run_id not in results and (runs / p.run_id / "summary.json").is_file():
                results[p.run_id] = _ok(runs / p.run_id)
        table = sweep_table(points, results, exp.scenario.name)
        write_table(table, out)
    return out, table


# (run id, result) of every point as it finishes; closed early, it stops the running points
# and returns once they have ended
Runner = Callable[[list[dict]], Iterator[tuple[str, dict]]]


def _local_runner(workers: int) -> Runner:
    """At most `workers` point processes at once on this machine."""

    def submit(tasks: list[dict]) -> Iterator[tuple[str, dict]]:
        stop = threading.Event()
        forkserver = _forkserver()
        with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="sweep") as pool:
            futures = {
                pool.submit(run_point, task, stop.is_set, forkserver): task["run_id"]
                for task in tasks
            }
            try:
                for future in as_completed(futures):
                    yield futures[future], future.result()
            finally:
                stop.set()
                for future in futures:
                    future.cancel()

    return submit


def _forkserver() -> multiprocessing.context.BaseContext | None:
    """The multiprocessing forkserver that forks this sweep's points, its server having
    imported coopest's modules (never libsumo: each point imports its own), so that a point
    does not pay the imports (≈ 1 s); None where there is none (Windows) or it cannot start:
    the points are then started as new processes."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return None
    from multiprocessing import forkserver  # POSIX only

    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(list(FORKSERVER_PRELOAD))
    try:
        forkserver.ensure_running()  # now, rather than in a point's thread
    except OSError:  # e.g. a TMPDIR too long for the path of its socket (AF_UNIX: 108 bytes)
        return None
    return context


def _dask_runner(address: str) -> Runner:
    """Every point a task on the Dask cluster at `address` (BadInput if it is unreachable)."""
    from dask.distributed import Client, Event, wait
    from dask.distributed import as_completed as dask_completed

    try:  # connect timeout: Dask's distributed.comm.timeouts.connect
        client = Client(address, set_as_default=False)
    except (OSError, ValueError, TypeError) as exc:
        raise BadInput(f"--scheduler {address}: cannot connect ({exc})") from None

    def submit(tasks: list[dict]) -> Iterator[tuple[str, dict]]:
        token = uuid.uuid4().hex[:8]
        stop = f"coopest-stop-{token}"
        with client:
            futures = {}
            for task in tasks:
                key = f"coopest-{task['run_id']}-{token}"
                futures[client.submit(_dask_point, task, stop, key=key)] = task["run_id"]
            try:
                for future in dask_completed(futures, loop=client.loop):
                    try:
                        result = future.result()
                    except Exception as exc:  # the Dask worker itself died (KilledWorker) …
                        result = _failed(f"{type(exc).__name__}: {' '.join(str(exc).split())}")
                    yield futures[future], result
            finally:  # Dask cannot interrupt a running task: the tasks watch the event
                Event(stop, client=client).set()
                with client.as_current(), contextlib.suppress(TimeoutError):
                    wait(list(futures), timeout=STOP_GRACE_S + 5 * POLL_S)
                client.cancel(list(futures))

    return submit


def _dask_point(task: dict[str, Any], stop: str) -> dict[str, Any]:
    """run_point on a Dask worker, stopped once the client sets the Dask event `stop`."""
    from distributed import Event

    return run_point(task, Event(stop).is_set)


# ------------------------------------------------------------------------------ the table


def sweep_table(points: list[Point], results: dict[str, dict], experiment: str) -> pd.DataFrame:
    """One row per finished point, in point order: run, point, the swept keys, replicate,
    seed, status, error, run_dir, then every summary.json key (missing for failed runs);
    without any, no row but those columns."""
    rows = [_row(p, results[p.run_id], experiment) for p in points if p.run_id in results]
    if not rows:
        return pd.DataFrame(columns=list(_row(points[0], _failed(""), experiment)))
    return pd.DataFrame(rows)


def _row(p: Point, result: dict[str, Any], experiment: str) -> dict[str, Any]:
    summary = {k: _number(v) for k, v in result["summary"].items()}
    return {
        "run": p.run_id,
        "point": p.index,
        **{k: _cell(v) for k, v in p.values.items()},
        "replicate": p.replicate,
        "seed": p.seed,
        "status": result["status"],
        "error": result["error"],
        "run_dir": f"{RUNS_DIR}/{p.run_id}",
        "experiment": experiment,
        **{k: v for k, v in summary.items() if k != "seed"},
    }


def _number(value: Any) -> Any:
    """summary.json's null (undefined) and "inf" strings back to floats."""
    if value is None:
        return math.nan
    if isinstance(value, str) and value in ("inf", "-inf"):
        return float(value)
    return value


def _cell(value: Any) -> Any:
    """A swept value as a table cell: scalars as they are, arrays and tables as JSON text."""
    if isinstance(value, list | tuple | dict):
        return json.dumps(value)
    return value


def write_table(table: pd.DataFrame, out: Path) -> None:
    """sweep.parquet and sweep.csv, each replaced atomically, both written before either is
    replaced (an interrupt in between leaves the old pair or the new pair, barring a moment)."""
    written = []
    for suffix, write in (
        ("parquet", lambda df, path: df.to_parquet(path, index=False)),
        ("csv", lambda df, path: df.to_csv(path, index=False)),
    ):
        path = out / f"{SWEEP_TABLE}.{suffix}"
        tmp = path.with_name(f".{path.name}.tmp")
        write(table, tmp)
        written.append((tmp, path))
    for tmp, path in written:
        os.replace(tmp, path)


if __name__ == "__main__":
    sys.exit(_child_main(sys.argv[1:]))
