"""Faults of the run machinery on the real thing: a Dask worker process SIGKILLed mid-sweep,
SIGINT / SIGTERM of `coopest sweep` and `coopest run`, `coopest run --gui` without a display.
Real processes, a real Dask LocalCluster, real SUMO; the signals are sent to the running
processes while their run folders are being written."""

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil
import pytest

from tests.conftest import ROOT
from tests.integration.test_sweep import assert_csv_equals_parquet, run_folders, table_of

pytestmark = pytest.mark.long

# p000 is short, p001 long (several seconds of recording): a fault lands while p001 runs
FAULT_SWEEP = """
[scenario]
name = "fault_sweep"
duration_s = 8.0
net = "highway"

[fleet]
density_veh_per_km = 6.0

[record]
interval_s = 1.0

[sweep]
seeds = [1]
"scenario.duration_s" = [4, 90]
"""
SHORT, LONG = "p000-seed1", "p001-seed1"
WAIT_S = 120  # for a state the test waits for (the machine may be busy)


@pytest.fixture(autouse=True)
def sigint_not_ignored():
    """Children get SIGINT's default action (a shell's background job may start with it
    ignored, and an ignored signal stays ignored across exec)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.fixture
def experiment(tmp_path):
    path = tmp_path / "faults.toml"
    path.write_text(FAULT_SWEEP)
    return path


def coopest(*args, env: dict | None = None, cwd: Path = ROOT) -> subprocess.Popen:
    """`coopest ARGS` started in a fresh interpreter (not waited for)."""
    return subprocess.Popen(
        [sys.executable, "-m", "coopest.cli", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd, env=env,
    )  # fmt: skip


def finish(proc: subprocess.Popen, timeout: float = 600) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def wait_for(condition, what: str, proc: subprocess.Popen | None = None):
    """Poll `condition()` until it gives something true; fail if `proc` ends first."""
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        found = condition()
        if found:
            return found
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"ended before {what}: {proc.communicate()}")
        time.sleep(0.05)
    pytest.fail(f"no {what} after {WAIT_S} s")


def recording(parent: Path, name: str) -> Path | None:
    """The temporary folder of run folder `parent/name` once its vehicles table is open."""
    for tmp in parent.glob(f".{name}.*"):
        if (tmp / "vehicles.parquet").exists():
            return tmp
    return None


def point_processes(folder: Path) -> list[psutil.Process]:
    """The live processes running the point of run folder `folder`: those with a file open in
    its temporary folder (`.NAME.*`: the tables it is recording). A local sweep forks its points
    from a forkserver, so their command line is the forkserver's."""
    prefix = str(folder.with_name(f".{folder.name}."))
    found = []
    for p in psutil.process_iter(["status"]):
        if p.info["status"] == psutil.STATUS_ZOMBIE:
            continue
        with contextlib.suppress(psutil.AccessDenied, psutil.NoSuchProcess):
            if any(f.path.startswith(prefix) for f in p.open_files()):
                found.append(p)
    return found


@pytest.fixture
def short_tmp():
    """An empty folder with a short path (an AF_UNIX socket's path has at most 108 bytes)."""
    folder = Path(tempfile.mkdtemp(prefix="coopest-"))
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


def libsumo_loaded(process: psutil.Process) -> bool:
    """Whether libsumo's shared library is mapped into `process` (one libsumo per process)."""
    return any("libsumo" in Path(m.path).name for m in process.memory_maps())


def start_time(out: Path, run: str) -> str:
    return json.loads((out / "runs" / run / "meta.json").read_text())["start_time"]


def sweep_args(experiment: Path, out: Path, *args: str) -> list[str]:
    return ["sweep", str(experiment), "--out", str(out), "--quiet", *args]


def assert_nothing_half_written(out: Path) -> None:
    assert not [name for name in run_folders(out) if name.startswith(".")]
    assert not list(out.glob(".sweep.*"))  # the table's temporaries
    assert_csv_equals_parquet(out)


def resume_completes(experiment: Path, out: Path, *args: str, kept: dict[str, str]) -> None:
    """`--resume` runs the missing points, keeps the finished ones (their start time)."""
    rc, _, err = finish(coopest(*sweep_args(experiment, out, "--resume", *args)))
    assert rc == 0, err
    table = table_of(out)
    assert list(table["run"]) == [SHORT, LONG] and (table["status"] == "ok").all()
    assert run_folders(out) == [SHORT, LONG]
    assert_nothing_half_written(out)
    for run, start in kept.items():
        assert start_time(out, run) == start


# ------------------------------------------------------------------------------ Dask


@pytest.fixture(params=["retried", "failed"])
def cluster(request, tmp_path, monkeypatch):
    """Two single-thread Dask worker processes under nannies, with TMPDIR `tmp_path / "tmp"`
    (their points' too); with "failed" the scheduler gives a task up when its first worker
    dies (allowed-failures 0: KilledWorker)."""
    import dask
    from dask.distributed import LocalCluster

    failures = {"retried": 3, "failed": 0}[request.param]
    (tmp_path / "tmp").mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    with (
        dask.config.set({"distributed.scheduler.allowed-failures": failures}),
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True) as c,
    ):
        yield request.param, c.scheduler_address


def test_a_dask_worker_killed_mid_sweep(experiment, tmp_path, cluster):
    mode, address = cluster
    out = tmp_path / "dask"
    sweep = coopest(*sweep_args(experiment, out, "--scheduler", address))
    runs = out / "runs"
    wait_for(lambda: recording(runs, LONG), f"{LONG} recording", sweep)
    (point,) = point_processes(runs / LONG)
    worker = psutil.Process(point.ppid())
    assert "coopest.sweep" not in worker.cmdline()  # the Dask worker, not a point
    worker.send_signal(signal.SIGKILL)
    point.wait(timeout=10)  # the point died with its worker, it does not write on
    rc, stdout, err = finish(sweep)

    table = table_of(out).set_index("run")
    assert table.loc[SHORT, "status"] == "ok"  # the other point finished
    assert_nothing_half_written(out)
    # the killed point's SUMO files were in its run's temporary folder, removed with it
    assert not [p.name for p in (tmp_path / "tmp").rglob("*") if p.suffix in (".xml", ".log")]
    if mode == "retried":  # Dask reran the point on a live worker
        assert rc == 0, err
        assert table.loc[LONG, "status"] == "ok" and run_folders(out) == [SHORT, LONG]
    else:
        assert rc == 1 and "1 ok, 1 failed" in stdout
        assert table.loc[LONG, "status"] == "failed"
        assert table.loc[LONG, "error"].startswith("KilledWorker")
        assert run_folders(out) == [SHORT]
        resume_completes(experiment, out, "--scheduler", address,
                         kept={SHORT: start_time(out, SHORT)})  # fmt: skip


# ------------------------------------------------------------------------------ interrupts


@pytest.mark.parametrize("where", ["local", "dask"])
def test_sigint_of_a_sweep_keeps_the_finished_points_and_resume_reruns_the_rest(
    experiment, tmp_path, short_tmp, where
):
    if where == "dask":
        from dask.distributed import LocalCluster

        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True)
        runner = ["--scheduler", cluster.scheduler_address]
    else:
        cluster, runner = None, ["--workers", "2"]
    # the points' TMPDIR (their SUMO work folders), short: the forkserver's socket lives there
    scratch = short_tmp
    env = {**os.environ, "TMPDIR": str(scratch)}
    out = tmp_path / where
    runs = out / "runs"
    try:
        sweep = coopest(*sweep_args(experiment, out, *runner), env=env)
        wait_for(lambda: (runs / SHORT).is_dir() and recording(runs, LONG), "one point done "
                 f"and {LONG} recording", sweep)  # fmt: skip
        (point,) = point_processes(runs / LONG)
        if where == "local":  # forked from a forkserver that never loads SUMO itself
            server = psutil.Process(point.ppid())
            assert server.pid != sweep.pid and server.ppid() == sweep.pid
            assert libsumo_loaded(point) and not libsumo_loaded(server)
        started = time.monotonic()
        sweep.send_signal(signal.SIGINT)
        rc, _, err = finish(sweep, timeout=60)
        stopped_s = time.monotonic() - started

        assert rc == 130
        assert err.splitlines() == [
            "coopest: interrupted by SIGINT: the finished points are kept; --resume runs the others"
        ]
        assert stopped_s < 15, stopped_s  # the running point was stopped, not waited for
        assert not point.is_running()
        table = table_of(out)
        assert list(table["run"]) == [SHORT] and list(table["status"]) == ["ok"], (
            run_folders(out),
            err,
        )
        assert run_folders(out) == [SHORT]
        assert_nothing_half_written(out)
        if where == "local":  # the point unwound its run (its host's TMPDIR is the worker's)
            assert not list(scratch.iterdir())
        resume_completes(experiment, out, *runner, kept={SHORT: start_time(out, SHORT)})
    finally:
        if cluster is not None:
            cluster.close()


@pytest.mark.parametrize(("name", "status"), [("SIGINT", 130), ("SIGTERM", 143)])
def test_an_interrupted_run_leaves_no_folder(tmp_path, name, status):
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    out = tmp_path / "results" / "deep" / "r1"  # parents that do not exist yet
    exp = ["--set", "scenario.duration_s=90", "--set", "fleet.density_veh_per_km=6"]
    run = coopest("run", "--quiet", "--out", str(out), *exp,
                  env={**os.environ, "TMPDIR": str(scratch)})  # fmt: skip
    wait_for(lambda: recording(out.parent, out.name), "the run recording", run)
    run.send_signal(getattr(signal, name))
    rc, stdout, err = finish(run, timeout=60)
    assert rc == status, (stdout, err)
    assert err.splitlines() == [f"coopest: interrupted by {name}: no run folder was written"]
    assert stdout == ""
    assert not (tmp_path / "results").exists()  # nor the parents it created
    assert not list(scratch.iterdir())  # the SUMO work folder is gone too


# ------------------------------------------------------------------------------ sumo-gui


def gui_run(tmp_path, **display) -> tuple[int, str, float]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    started = time.monotonic()
    run = coopest("run", "--gui", "--quiet", "--out", str(tmp_path / "gui" / "r"),
                  "--set", "scenario.duration_s=5", env={**env, **display})  # fmt: skip
    rc, _, err = finish(run, timeout=120)
    assert not (tmp_path / "gui").exists()
    return rc, err, time.monotonic() - started


def test_gui_without_a_display_fails_at_once_with_one_line(tmp_path):
    rc, err, wall = gui_run(tmp_path)
    assert rc == 1
    (line,) = err.splitlines()
    assert "sumo-gui needs a display" in line and "DISPLAY" in line
    assert wall < 30, wall  # interpreter start-up only: nothing waits for sumo-gui


def test_a_sumo_gui_that_dies_at_start_up_is_reported_not_waited_for(tmp_path):
    # a display that does not exist: sumo-gui starts and dies at once (before: traci started
    # it again on port after port, for ever)
    rc, err, wall = gui_run(tmp_path, DISPLAY=":65000", XAUTHORITY=str(tmp_path / "none"))
    assert rc == 2
    assert err.splitlines()[-1].startswith("coopest: error:")
    assert "SUMO cannot load it" in err.splitlines()[-1]
    assert wall < 60, wall


def test_bad_input_found_once_sumo_runs_leaves_no_results_folder(tmp_path):
    # the edge is checked against SUMO's network, after the run folder was begun
    segment = 'road.segments=[{edge = "nope", surface = "ice"}]'
    rc, stdout, err = finish(coopest("run", "--quiet", "--set", segment, cwd=tmp_path))
    assert rc == 2 and stdout == ""
    assert err.splitlines() == [
        "coopest: error: road.segments[0].edge: 'nope' is not an edge of the network"
    ]
    assert list(tmp_path.iterdir()) == []  # not even results/<name>/
