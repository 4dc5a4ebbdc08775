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
without videos lists the videos already there, and one with videos reuses those whose key
matches (`aipol_mj.reports.videos`). This module only orchestrates; ``aipol-mj reproduce`` is
its command line (`aipol_mj.cli`).

Before any run, `plan_reproduction` counts the runs to do and those stored, and estimates
their CPU time from measured per-run costs (`RunCosts`): the CPU time of the finished runs
this output's database holds, per experiment, or else the documented figures
`DOCUMENTED_RUN_CPU_S`. Work estimated above `CONFIRM_CPU_S` starts only with ``yes=True``
(``--yes``); the progress bar advances by the same expected costs, so that its ETA holds.
"""

from __future__ import annotations

import dataclasses
import datetime
import functools
import os
import resource
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import psutil
from tqdm import tqdm

from aipol_mj import experiments as ex  # `experiments` names reproduce's argument
from aipol_mj.experiments.store import ResultStore, RunRecord
from aipol_mj.experiments.sweep import (
    Experiment,
    SweepReport,
    available_cpus,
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

__all__ = [
    "CONFIRM_CPU_S",
    "DOCUMENTED_RUN_CPU_S",
    "ReproducePlan",
    "ReproduceReport",
    "RunCosts",
    "check_experiments",
    "plan_reproduction",
    "prepare_output",
    "reproduce",
]

#: Work estimated above this many CPU seconds starts only when confirmed (``yes``, ``--yes``).
CONFIRM_CPU_S = 30 * 60.0
#: CPU seconds per run where no run of the experiment is stored yet, measured by a fresh
#: ``aipol-mj reproduce --quick`` (docs/quick) on one core of a 2-core x86_64 machine. The
#: bicycle's is per run of 3,000 steps (quick scale); a run's cost there grows with the steps
#: it balances, so a config of S steps counts ``fixed + per_step * S`` (`RunCosts`).
DOCUMENTED_RUN_CPU_S = {
    ex.FRICTION: 7.3,
    ex.BICYCLE: 4.3,
    ex.MAPS: 16.4,
    ex.PENDULUM: 2.5,
}
#: The bicycle's per-step part of a run's cost, from the same measurements: the runs that
#: balanced all 3,000 steps against those that fell early (CPU seconds per step).
BICYCLE_CPU_PER_STEP_S = 1.19e-3
_DOCUMENTED_STEPS = 3_000


class RunCosts:
    """The expected CPU seconds of a run of each experiment, from measured per-run costs.

    For an experiment with finished runs in ``stored``, their mean CPU time (``cpu_s``; a
    bicycle run that balanced every step scaled to the steps asked for, as it would balance
    as long, one that fell counted as it is); for the others, `DOCUMENTED_RUN_CPU_S`.
    ``basis`` says which, per experiment.
    """

    def __init__(self, stored: dict[str, list[RunRecord]]) -> None:
        self._measured: dict[str, list[tuple[float, int | None, bool]]] = {}
        for name, records in stored.items():
            timed = [
                (float(r.result["cpu_s"]), r.config.get("steps"), bool(r.result.get("success")))
                for r in records
                if r.status == "finished" and isinstance(r.result.get("cpu_s"), (int, float))
            ]
            if timed:
                self._measured[name] = timed
        self.basis = {
            name: f"{len(self._measured[name])} stored runs" if name in self._measured
            else "documented figures" for name in stored
        }

    def __call__(self, experiment: Experiment, config: dict) -> float:
        """The expected CPU seconds of one run of ``config`` (`sweep.run_sweep`'s ``cost``)."""
        steps = config.get("steps") if experiment.name == ex.BICYCLE else None
        measured = self._measured.get(experiment.name)
        if measured:
            seconds = [
                cpu * (steps / done if success and steps and done else 1.0)
                for cpu, done, success in measured
            ]
            return max(sum(seconds) / len(seconds), 1e-3)
        documented = DOCUMENTED_RUN_CPU_S[experiment.name]
        if steps:
            fixed = documented - BICYCLE_CPU_PER_STEP_S * _DOCUMENTED_STEPS
            return fixed + BICYCLE_CPU_PER_STEP_S * steps
        return documented


@dataclasses.dataclass
class ReproducePlan:
    """What a `reproduce` call is about to do, before it runs anything."""

    out: Path
    scale: str
    #: Per experiment: (runs in its grid, runs already stored, expected CPU seconds to do).
    experiments: dict[str, tuple[int, int, float]]
    basis: dict[str, str]
    workers: int | None
    backend: str

    @property
    def total(self) -> int:
        return sum(total for total, _, _ in self.experiments.values())

    @property
    def stored(self) -> int:
        return sum(stored for _, stored, _ in self.experiments.values())

    @property
    def cpu_s(self) -> float:
        return sum(cpu for _, _, cpu in self.experiments.values())

    def lines(self) -> list[str]:
        """The plan in words: scale, runs, estimated CPU (and wall) time, output folder."""
        wall = (
            f", about {_duration(self.cpu_s / self.workers)} of wall time on {self.workers} "
            "workers" if self.workers and self.backend == "local" else ""
        )
        lines = [
            f"scale: {self.scale}; output folder: {self.out}",
            f"runs: {self.total - self.stored:,} to do, {self.stored:,} already stored "
            f"(of {self.total:,})",
            f"estimated CPU time of the runs to do: {_duration(self.cpu_s)}{wall}",
        ]
        for name, (total, stored, cpu) in self.experiments.items():
            lines.append(
                f"  {name}: {total - stored:,} to do, {stored:,} stored, {_duration(cpu)} "
                f"(per-run cost from {self.basis[name]})"
            )
        return lines


def _duration(seconds: float) -> str:
    """'45 s', '12.5 CPU-min' style durations: seconds, minutes or hours."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:,.1f} min"
    return f"{seconds / 3600:,.1f} h"


def plan_reproduction(
    built: Sequence[Experiment],
    store: ResultStore,
    out: Path,
    quick: bool,
    backend: str = "local",
    workers: int | None = None,
    retry_failed: bool = False,
) -> tuple[ReproducePlan, RunCosts]:
    """The plan of a reproduction (runs to do, stored, their expected CPU time), and the
    per-run costs it used; reads the stored rows, so a corrupt one is refused here, before
    any run."""
    stored = _stored(store, built)
    costs = RunCosts(stored)
    counts = {}
    for experiment in built:
        done = {
            (r.config_hash, r.seed) for r in stored[experiment.name]
            if r.status == "finished" or not retry_failed
        }
        todo = [c for d, s, c in experiment.keys() if (d, s) not in done]
        counts[experiment.name] = (
            len(experiment), len(experiment) - len(todo),
            sum(costs(experiment, config) for config in todo),
        )
    if backend == "local":
        workers = min(workers or available_cpus(), available_cpus())
    return (
        ReproducePlan(
            out=out, scale="quick (reduced)" if quick else "paper", experiments=counts,
            basis=costs.basis, workers=workers, backend=backend,
        ),
        costs,
    )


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
    yes: bool = False,
    announce: Callable[[str], None] | None = None,
    reuse_videos: bool = True,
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
      yes: Start work estimated above `CONFIRM_CPU_S` (without it, such a call refuses).
      announce: Called with each line of the plan (`ReproducePlan.lines`) before any run.
      reuse_videos: Keep a video whose key matches (`aipol_mj.reports.videos`).

    Raises:
      ValueError: for an unknown experiment or backend, bad grid values, an output folder
        that cannot be written, a database file that is not this package's (or a corrupt
        row), a timings file that is not one of a reproduction, or unconfirmed work above
        `CONFIRM_CPU_S`; all before any run.
    """
    begin = time.perf_counter()
    names = check_experiments(experiments)
    check_backend(backend, address, workers)
    built = _build(names, grids, quick)
    out = prepare_output(out)
    database = default_database(out)
    earlier = read_sessions(out)  # a bad timings file is refused now, not after the work
    session: dict[str, Any] = {  # this invocation's entry of the timings file
        "started": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "backend": backend, "scale": "quick" if quick else "paper",
    }
    report, stored = _sweep_and_tables(
        built, out, database, session, quick, announce, yes, backend=backend, address=address,
        workers=workers, retry_failed=retry_failed, progress=progress)
    report.sessions = [*earlier, session]
    report.files += [out / "results.md", out / "index.html"]
    write = functools.partial(_write_report, report, session, begin, built, stored, quick,
                              backend, workers)
    report.videos = existing_videos(out)  # a rerun without videos keeps those it finds
    write()  # before the videos, so that a failed video loses no table
    if videos:
        _record_videos(report, session, progress, reuse_videos)
        write()
    return report


def _record_videos(report: ReproduceReport, session: dict[str, Any], progress: bool,
                   reuse: bool) -> None:
    """One video per domain into the report (its wall time into ``session``); without
    OpenGL or ffmpeg, a warning in the report instead."""
    started = time.perf_counter()
    try:
        report.videos = record_videos(report.out, progress=progress, reuse=reuse)
        session["videos_wall_s"] = time.perf_counter() - started
    except (RuntimeError, ValueError, OSError) as error:  # no OpenGL, no ffmpeg
        report.warnings.append(f"videos not recorded: {error}")


def _sweep_and_tables(built: Sequence[Experiment], out: Path, database: Path,
                      session: dict[str, Any], quick: bool,
                      announce: Callable[[str], None] | None, yes: bool,
                      **options: Any) -> tuple[ReproduceReport, dict[str, list[RunRecord]]]:
    """The plan announced and confirmed, the runs made, the figures and claims written:
    the report so far, and the stored runs of each experiment."""
    with ResultStore(database) as store:
        plan, costs = plan_reproduction(built, store, out, quick, options["backend"],
                                        options["workers"], options["retry_failed"])
        for line in plan.lines() if announce else ():
            announce(line)
        _confirm(plan, yes)
        sweep = _sweep(built, store, plan, costs, session, **options)
        report = ReproduceReport(out=out, database=database, sweep=sweep)
        _figures_and_claims(report, built, store, options["progress"], session)
        return report, _stored(store, built)


def _sweep(built: Sequence[Experiment], store: ResultStore, plan: ReproducePlan,
           costs: RunCosts, session: dict[str, Any], **options: Any) -> SweepReport:
    """The runs not stored yet, made by `run_sweep` with ``options``; their counts and
    times recorded in ``session``."""
    cpu = CpuClock()
    # Fig. 3's few long runs first, so that no core idles at the end.
    sweep = run_sweep(sorted(built, key=lambda e: e.name != ex.MAPS), store, cost=costs,
                      **options)
    session.update(
        executed=sweep.executed, reused=sweep.skipped, total=plan.total,
        failed=sweep.failed, workers=sweep.workers,
        estimated_cpu_s=plan.cpu_s,
        sweep_wall_s=sweep.seconds,
        # Ray's workers run elsewhere: their CPU time is not this machine's to read.
        sweep_cpu_s=cpu.seconds() if options["backend"] == "local" else None,
    )
    return sweep


def _write_report(report: ReproduceReport, session: dict[str, Any], begin: float,
                  built: Sequence[Experiment], stored: dict[str, list[RunRecord]],
                  quick: bool, backend: str, workers: int | None) -> None:
    """results.md, index.html and the timings file, as they stand now."""
    report.seconds = session["total_wall_s"] = time.perf_counter() - begin
    content = report_content(report, built, stored, quick, backend, workers)
    (report.out / "results.md").write_text(results_markdown(content))
    (report.out / "index.html").write_text(report_html(content))
    write_sessions(report.out, report.sessions)


def _build(names: Sequence[str], grids: dict[str, dict[str, Any]] | None,
           quick: bool) -> list[Experiment]:
    """The chosen experiments at their scale, ``grids`` applied, each run CPU-timed."""
    grids = dict(grids or {})
    unknown = sorted(set(grids) - set(names))
    if unknown:
        raise ValueError(f"grids for experiments not chosen: {unknown}; chosen: {list(names)}.")
    return [
        dataclasses.replace(experiment, run=_CPU_TIMED[experiment.name])
        for experiment in (ex.build(name, quick=quick, **grids.get(name, {})) for name in names)
    ]


def _confirm(plan: ReproducePlan, yes: bool) -> None:
    """Refuses work estimated above `CONFIRM_CPU_S` unless ``yes``."""
    if plan.cpu_s > CONFIRM_CPU_S and not yes:
        raise ValueError(
            f"this reproduction ({plan.scale} scale) has {plan.total - plan.stored:,} runs "
            f"to do, an estimated {_duration(plan.cpu_s)} of CPU time (over "
            f"{_duration(CONFIRM_CPU_S)}); add --yes (yes=True) to start it, or --quick "
            "for the reduced scale."
        )


def _figures_and_claims(report: ReproduceReport, built: Sequence[Experiment],
                        store: ResultStore, progress: bool, session: dict[str, Any]) -> None:
    """Each experiment's figures and tables written, its claims read from its table; their
    wall time into ``session``."""
    started = time.perf_counter()
    for experiment in tqdm(built, desc="figures and tables", unit="figure",
                           disable=not progress):
        report.files.extend(write_experiment(experiment, store, report.out))
        table = ex.table(experiment.name, experiment_records(store, experiment))
        report.claims.extend(claims_of(experiment.name, table))
    session["figures_wall_s"] = time.perf_counter() - started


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
