"""`coopest run`: one experiment on SUMO into one atomically published run folder."""

from __future__ import annotations

import contextlib
import datetime as dt
import itertools
import os
import platform
import shutil
import socket
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from coopest import __version__, config, interrupts
from coopest.errors import BadInput
from coopest.loop import CoSimulation, Observer
from coopest.recording import RunFolder, write_json

RESULTS_DIR = Path("results")

# Summary keys printed by `coopest run` (all keys are in summary.json).
SUMMARY_TABLE_KEYS = (
    "vehicles_total",
    "duration_s",
    "je_local_mean",
    "je_coop_mean",
    "rmse_mu_local",
    "rmse_mu_coop",
    "collisions",
    "wall_s",
    "real_time_factor",
)


class CannotRun(RuntimeError):
    """This machine cannot run the experiment as asked (not the experiment's fault): one line;
    `coopest run` prints it and exits with status 1."""


def check_display(gui: bool) -> None:
    """sumo-gui is an X11 or Wayland program: without a display it dies at start-up, so say so
    before anything starts."""
    if gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise CannotRun(
            "--gui: sumo-gui needs a display and neither DISPLAY nor WAYLAND_DISPLAY is set "
            "(run without --gui, or under xvfb-run)"
        )


def default_run_folder(exp: config.Experiment, now: dt.datetime) -> Path:
    """results/<experiment-name>/<run-id>, run-id = start time and seed, made unique."""
    base = RESULTS_DIR / exp.scenario.name / f"{now:%Y%m%d-%H%M%S}-seed{exp.scenario.seed}"
    path, k = base, 1
    while path.exists():
        path, k = base.with_name(f"{base.name}-{k}"), k + 1
    return path


def run_experiment(
    exp: config.Experiment,
    out: Path | None = None,
    gui: bool = False,
    progress: bool = True,
    argv: list[str] | None = None,
    observers: Sequence[Observer] = (),
) -> tuple[Path, dict]:
    """Run `exp`, write its run folder, print where it is and a short summary table.
    `observers` see every step's snapshot after the metrics and the recorder. Raises
    CannotRun for `gui` without a display; on any exception (an interrupt included) no
    folder is left."""
    check_display(gui)
    from coopest.sim.sumo import SumoSimulation  # the only SUMO import, kept out of `validate`

    started = dt.datetime.now(dt.UTC)
    out = Path(out) if out is not None else default_run_folder(exp, started)
    new_parents = list(itertools.takewhile(lambda p: not p.exists(), out.parents))
    try:
        folder = RunFolder(out)
    except FileExistsError:
        raise BadInput(f"{out}: results folder exists already (choose another --out)") from None
    wall0 = time.perf_counter()
    with _removed_if_failed(new_parents), folder:
        sim = SumoSimulation(exp, folder.work, gui=gui)
        try:
            cosim = CoSimulation(exp, sim, folder)
            cosim.observers.extend([*observers, interrupts.Watch()])
            summary = cosim.run(progress=progress)
        finally:
            sim.close()
        wall = time.perf_counter() - wall0
        summary["wall_s"] = wall
        summary["real_time_factor"] = exp.scenario.duration_s / wall if wall > 0 else float("inf")
        (folder.tmp / "config.toml").write_text(config.to_toml(exp), encoding="utf-8")
        if sim.ssm_log is not None and sim.ssm_log.exists():
            shutil.copyfile(sim.ssm_log, folder.tmp / "ssm.xml")  # SUMO's own log, kept
        write_json(
            folder.tmp / "meta.json",
            {
                "coopest_version": __version__,
                "sumo_version": sim.sumo_version,
                "seed": exp.scenario.seed,
                "start_time": started.isoformat(),
                "end_time": dt.datetime.now(dt.UTC).isoformat(),
                "wall_s": wall,
                "host": socket.gethostname(),
                "python": platform.python_version(),
                "command_line": list(argv if argv is not None else sys.argv),
                "sumo_command": sim.command,
                **cosim.meta,
            },
        )
        write_json(folder.tmp / "summary.json", summary)
        path = folder.publish()
    print(f"results: {path}")
    print(format_summary(summary))
    return path, summary


@contextlib.contextmanager
def _removed_if_failed(folders: list[Path]):
    """If the block raises, remove `folders` (deepest first) that it left empty."""
    try:
        yield
    except BaseException:
        for folder in folders:
            try:
                folder.rmdir()
            except OSError:  # not empty: another run writes there too
                break
        raise


def format_summary(summary: dict) -> str:
    """A two-column text table of the main summary keys."""
    rows = []
    for key in SUMMARY_TABLE_KEYS:
        value = summary.get(key)
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        rows.append(f"  {key:<20} {shown}")
    return "\n".join(rows)
