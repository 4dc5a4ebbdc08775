"""Reproduce the paper's experiments with one call: sweeps, figures, tables, results.md, videos.

    from aipol_mj.reproduce import reproduce
    report = reproduce("runs/quick", quick=True)                 # local processes
    report = reproduce("runs/paper", backend="ray", address="auto")  # every worker of a cluster

All runs of the chosen experiments go through one `aipol_mj.experiments.sweep.run_sweep` call
(one pool, so no core idles between experiments) into ``OUT/results.sqlite``; rerunning
resumes. Then each experiment's table goes to ``OUT/<experiment>.csv`` and its figure to
``OUT/<experiment>.png``, ``OUT/results.md`` and ``OUT/index.html`` (the same report as a page
to open in a browser) set each claim of the paper beside the measured value with a verdict,
and ``OUT/videos/<domain>.mp4`` shows one episode of a model-based AIPoL agent per domain
(`aipol_mj.reports`). ``OUT/timings.json`` keeps the wall and CPU time of every invocation, so
that a rerun reusing the stored runs reports the timings of those that ran them; a rerun
without videos lists the videos already there. This module only orchestrates; ``aipol-mj
reproduce`` is its command line (`aipol_mj.cli`).
"""

from __future__ import annotations

import dataclasses
import datetime
import os
import resource
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import psutil
from tqdm import tqdm

from aipol_mj import experiments as ex  # `experiments` names reproduce's argument
from aipol_mj.experiments.store import ResultStore, RunRecord
from aipol_mj.experiments.sweep import (
    Experiment,
    check_backend,
    default_database,
    experiment_records,
    run_sweep,
)
from aipol_mj.reports.claims import claims_of
from aipol_mj.reports.html import report_html
from aipol_mj.reports.results import (
    ReproduceReport,
    read_sessions,
    report_content,
    results_markdown,
    write_experiment,
    write_sessions,
)
from aipol_mj.reports.videos import existing_videos, record_videos
from aipol_mj.validation import validate_output_folder

__all__ = ["ReproduceReport", "check_experiments", "prepare_output", "reproduce"]


def check_experiments(names: Sequence[str] | None) -> tuple[str, ...]:
    """The experiment names to run (all by default); a ValueError names the valid ones."""
    if names is None:
        return ex.EXPERIMENTS
    names = tuple(names)
    if not names:
        raise ValueError(f"No experiment chosen; valid: {', '.join(ex.EXPERIMENTS)}.")
    for name in names:
        ex.check_name(name)
    if len(set(names)) != len(names):
        raise ValueError(f"Experiments repeat: {list(names)}.")
    return names


def prepare_output(out: str | os.PathLike) -> Path:
    """Creates ``out`` if needed; a ValueError if no file can be written in it."""
    return validate_output_folder(out)


def reproduce(
    out: str | os.PathLike = "runs/reproduce",
    *,
    quick: bool = False,
    backend: str = "local",
    address: str | None = None,
    workers: int | None = None,
    experiments: Sequence[str] | None = None,
    grids: dict[str, dict[str, Any]] | None = None,
    videos: bool = True,
    retry_failed: bool = False,
    progress: bool = True,
) -> ReproduceReport:
    """Runs the paper's experiments and writes their figures, tables, results.md and videos.

    Args:
      out: Output folder (created); the SQLite file ``results.sqlite`` lives there.
      quick: The reduced scale (`aipol_mj.experiments.QUICK`) instead of the paper's.
      backend, address, workers: Where the runs go, as in `aipol_mj.experiments.sweep.run_sweep`.
      experiments: Names among `aipol_mj.ex.EXPERIMENTS` (default: all four).
      grids: Per experiment, grid parameters replacing the scale's (see `experiments.build`).
      videos: Record one MP4 per domain.
      retry_failed: Run the runs stored as failed again.

    Raises:
      ValueError: for an unknown experiment or backend, bad grid values, an output folder
        that cannot be written, or a database file that is not this package's.
    """
    begin = time.perf_counter()
    names = check_experiments(experiments)
    check_backend(backend, address, workers)
    grids = dict(grids or {})
    unknown = sorted(set(grids) - set(names))
    if unknown:
        raise ValueError(f"grids for experiments not chosen: {unknown}; chosen: {list(names)}.")
    built = [
        dataclasses.replace(experiment, run=_CPU_TIMED[experiment.name])
        for experiment in (ex.build(name, quick=quick, **grids.get(name, {})) for name in names)
    ]
    out = prepare_output(out)
    database = default_database(out)
    session: dict[str, Any] = {
        "started": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "backend": backend,
    }
    with ResultStore(database) as store:
        cpu = CpuClock()
        # Fig. 3's few long runs first, so that no core idles at the end.
        sweep = run_sweep(
            sorted(built, key=lambda e: e.name != ex.MAPS),
            store,
            backend=backend,
            address=address,
            workers=workers,
            retry_failed=retry_failed,
            progress=progress,
        )
        session.update(
            executed=sweep.executed, failed=sweep.failed, workers=sweep.workers,
            sweep_wall_s=sweep.seconds,
            # Ray's workers run elsewhere: their CPU time is not this machine's to read.
            sweep_cpu_s=cpu.seconds() if backend == "local" else None,
        )
        report = ReproduceReport(out=out, database=database, sweep=sweep)
        started = time.perf_counter()
        for experiment in tqdm(built, desc="figures and tables", unit="figure",
                               disable=not progress):
            report.files.extend(write_experiment(experiment, store, out))
            table = ex.table(experiment.name, experiment_records(store, experiment))
            report.claims.extend(claims_of(experiment.name, table))
        session["figures_wall_s"] = time.perf_counter() - started
        stored = _stored(store, built)
    sessions = [*read_sessions(out), session]
    report.sessions = sessions
    results, page = out / "results.md", out / "index.html"
    report.files += [results, page]

    def write_report() -> None:
        report.seconds = session["total_wall_s"] = time.perf_counter() - begin
        content = report_content(report, built, stored, quick, backend, workers)
        results.write_text(results_markdown(content))
        page.write_text(report_html(content))
        write_sessions(out, sessions)

    report.videos = existing_videos(out)  # a rerun without videos keeps those it finds
    write_report()  # before the videos, so that a failed video loses no table
    if videos:
        started = time.perf_counter()
        try:
            report.videos = record_videos(out, progress=progress)
            session["videos_wall_s"] = time.perf_counter() - started
        except (RuntimeError, ValueError, OSError) as error:  # no OpenGL, no ffmpeg
            report.warnings.append(f"videos not recorded: {error}")
        write_report()
    return report


def _cpu_timed(run, config: dict, seed: int) -> dict[str, Any]:
    """``run(config, seed)``'s result with the CPU time it took (its worker process, every
    thread) as ``cpu_s``: the cost of a run, whatever else loads the machine."""
    started = time.process_time()
    result = dict(run(config, seed))
    result["cpu_s"] = time.process_time() - started
    return result


# The experiments' runs, CPU-timed; module-level, for the workers to import them by name.
def _friction_run(config: dict, seed: int) -> dict[str, Any]:
    return _cpu_timed(ex.friction.run, config, seed)


def _bicycle_run(config: dict, seed: int) -> dict[str, Any]:
    return _cpu_timed(ex.bicycle_cds.run, config, seed)


def _maps_run(config: dict, seed: int) -> dict[str, Any]:
    return _cpu_timed(ex.maps.run, config, seed)


def _pendulum_run(config: dict, seed: int) -> dict[str, Any]:
    return _cpu_timed(ex.pendulum.run, config, seed)


_CPU_TIMED = {
    ex.FRICTION: _friction_run,
    ex.BICYCLE: _bicycle_run,
    ex.MAPS: _maps_run,
    ex.PENDULUM: _pendulum_run,
}


class CpuClock:
    """CPU time (user + system) of this process and its child processes since its creation.

    The sweep's local workers are children; those alive at both ends count their difference,
    those that ended and were reaped in between count through ``RUSAGE_CHILDREN``. That counter
    holds a reaped child's whole life, so a direct child already alive at the start gives back
    the seconds it had used by then.
    """

    def __init__(self) -> None:
        self._process = psutil.Process()
        self._self = time.process_time()
        self._reaped = self._reaped_seconds()
        self._children = self._child_seconds(recursive=True)
        self._direct = self._child_seconds(recursive=False, with_reaped=True)

    @staticmethod
    def _reaped_seconds() -> float:
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        return usage.ru_utime + usage.ru_stime

    def _child_seconds(self, recursive: bool, with_reaped: bool = False) -> dict[int, float]:
        """Each child's CPU seconds; ``with_reaped`` adds those of the children it reaped."""
        seconds = {}
        for child in self._process.children(recursive=recursive):
            try:
                times = child.cpu_times()
            except psutil.Error:  # ended meanwhile
                continue
            seconds[child.pid] = times.user + times.system
            if with_reaped:
                seconds[child.pid] += times.children_user + times.children_system
        return seconds

    def seconds(self) -> float:
        """CPU seconds used since the clock was made."""
        now = self._child_seconds(recursive=True)
        children = sum(value - self._children.get(pid, 0.0) for pid, value in now.items())
        used_before = sum(used for pid, used in self._direct.items() if pid not in now)
        reaped = self._reaped_seconds() - self._reaped - used_before
        return time.process_time() - self._self + max(children, 0.0) + max(reaped, 0.0)


def _stored(store: ResultStore, built: Sequence[Experiment]) -> dict[str, list[RunRecord]]:
    """The stored runs (finished and failed) of each experiment's grid."""
    return {e.name: experiment_records(store, e) for e in built}
