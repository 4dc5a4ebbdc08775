"""Reproduce the paper's experiments with one call: sweeps, figures, tables, results.md, videos.

    from aipol_mj.reproduce import reproduce
    report = reproduce("runs/quick", quick=True)                 # local processes
    report = reproduce("runs/paper", backend="ray", address="auto")  # every worker of a cluster

All runs of the chosen experiments go through one `aipol_mj.sweep.run_sweep` call (one pool, so
no core idles between experiments) into ``OUT/results.sqlite``; rerunning resumes. Then each
experiment's table goes to ``OUT/<experiment>.csv`` and its figure to ``OUT/<experiment>.png``,
``OUT/results.md`` sets each claim of the paper beside the measured value, and
``OUT/videos/<domain>.mp4`` shows one episode of a model-based AIPoL agent per domain.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from aipol_mj import experiments as ex
from aipol_mj import figures
from aipol_mj.claims import Claim, claims_of
from aipol_mj.sweep import (
    BACKENDS,
    Experiment,
    ResultStore,
    RunRecord,
    SweepReport,
    check_backend,
    default_database,
    experiment_records,
    run_sweep,
)

VIDEO_DOMAINS = {"mountain_car": "climb", "bicycle": "balance", "pendulum": "swingup"}
VIDEO_SECONDS = {"mountain_car": 20.0, "bicycle": 10.0, "pendulum": 20.0}


@dataclasses.dataclass
class ReproduceReport:
    """What `reproduce` wrote, and how long it took."""

    out: Path
    database: Path
    sweep: SweepReport
    files: list[Path] = dataclasses.field(default_factory=list)
    videos: list[Path] = dataclasses.field(default_factory=list)
    claims: list[Claim] = dataclasses.field(default_factory=list)
    seconds: float = 0.0
    warnings: list[str] = dataclasses.field(default_factory=list)


def check_experiments(names: Sequence[str] | None) -> tuple[str, ...]:
    """The experiment names to run (all by default); a ValueError names the valid ones."""
    if names is None:
        return ex.EXPERIMENTS
    names = tuple(names)
    if not names:
        raise ValueError(f"No experiment chosen; valid: {', '.join(ex.EXPERIMENTS)}.")
    for name in names:
        ex._check_name(name)
    if len(set(names)) != len(names):
        raise ValueError(f"Experiments repeat: {list(names)}.")
    return names


def prepare_output(out: str | os.PathLike) -> Path:
    """Creates ``out`` if needed; a ValueError if it cannot be written."""
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(f"Cannot create the output folder {out}: {error}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise ValueError(f"Cannot write the output folder {out}; choose another --out.")
    return out


def write_experiment(experiment: Experiment, store: ResultStore, out: Path) -> list[Path]:
    """Writes the CSV table(s) and the PNG figure of one experiment from its stored runs."""
    records = experiment_records(store, experiment)
    rows = ex.table(experiment.name, records)
    stem = out / experiment.name
    files = [figures.write_csv(stem.with_suffix(".csv"), rows)]
    if experiment.name == ex.MAPS:
        from aipol_mj.maps import grid_rows

        finished = [r for r in records if r.status == "finished"]
        grid = [row for record in finished for row in grid_rows(record)]
        files.append(figures.write_csv(out / f"{experiment.name}_grid.csv", grid))
        if finished:
            files.append(
                figures.maps_figure(
                    finished[0].result, stem.with_suffix(".png"), seed=finished[0].seed
                )
            )
    else:
        draw = {
            ex.FRICTION: figures.friction_figure,
            ex.BICYCLE: figures.bicycle_figure,
            ex.PENDULUM: figures.pendulum_figure,
        }[experiment.name]
        files.append(draw(rows, stem.with_suffix(".png")))
    return files


def record_videos(
    out: Path,
    domains: Sequence[str] = tuple(VIDEO_DOMAINS),
    seed: int = 0,
    seconds: float | None = None,
) -> list[Path]:
    """One MP4 per domain of a model-based AIPoL episode (Table 1 defaults), off-screen.

    Each video lasts until the episode ends or ``seconds`` of simulated time (by default
    `VIDEO_SECONDS` of the domain); it is written to ``out/videos/<domain>.mp4``.
    """
    from aipol_mj import render, suite
    from aipol_mj.aipol import AIPoL

    paths = []
    for domain in domains:
        env = suite.load(domain, VIDEO_DOMAINS[domain], task_kwargs={"random": seed})
        agent = AIPoL.for_domain(domain).fit(env, seed=seed)
        path = out / "videos" / f"{domain}.mp4"
        limit = seconds if seconds is not None else VIDEO_SECONDS[domain]
        paths.append(render.record_video(env, agent.policy, path, seconds=limit))
    return paths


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
      backend, address, workers: Where the runs go, as in `aipol_mj.sweep.run_sweep`.
      experiments: Names among `aipol_mj.experiments.EXPERIMENTS` (default: all four).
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
    built = [ex.build(name, quick=quick, **grids.get(name, {})) for name in names]
    out = prepare_output(out)
    database = default_database(out)
    with ResultStore(database) as store:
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
        report = ReproduceReport(out=out, database=database, sweep=sweep)
        tables = {}
        for experiment in built:
            report.files.extend(write_experiment(experiment, store, out))
            tables[experiment.name] = ex.table(
                experiment.name, experiment_records(store, experiment)
            )
            report.claims.extend(claims_of(experiment.name, tables[experiment.name]))
        stored = _stored(store, built)
    results = out / "results.md"
    report.files.append(results)
    workers_used = report.sweep.workers or workers

    def write_results() -> None:
        report.seconds = time.perf_counter() - begin
        results.write_text(results_markdown(report, built, stored, quick, backend, workers_used))

    write_results()  # before the videos, so that a failed video loses no table
    if videos:
        try:
            report.videos = record_videos(out)
        except (RuntimeError, ValueError, OSError) as error:  # no OpenGL, no ffmpeg
            report.warnings.append(f"videos not recorded: {error}")
        write_results()
    return report


def _stored(store: ResultStore, built: Sequence[Experiment]) -> dict[str, list[RunRecord]]:
    """The stored runs (finished and failed) of each experiment's grid."""
    return {e.name: experiment_records(store, e) for e in built}


def estimate_paper_seconds(
    finished: dict[str, list[RunRecord]], measured: Sequence[Experiment], workers: int
) -> dict[str, float]:
    """Wall seconds of each paper-scale experiment on ``workers`` cores, from measured runs.

    The mean time of a measured run times the paper's number of runs, over the workers. A
    bicycle run that balanced all its steps is scaled to the paper's steps (its cost grows with
    them); one that fell would fall as early at paper scale.
    """
    estimates = {}
    for experiment in measured:
        records = finished.get(experiment.name) or []
        if not records:
            continue
        paper = ex.build(experiment.name)
        seconds = []
        for record in records:
            scale = 1.0
            if experiment.name == ex.BICYCLE and record.result["success"]:
                scale = paper.grid[0]["steps"] / record.config["steps"]
            seconds.append(record.duration_s * scale)
        estimates[experiment.name] = sum(seconds) / len(seconds) * len(paper) / workers
    return estimates


def results_markdown(
    report: ReproduceReport,
    built: Sequence[Experiment],
    stored: dict[str, list[RunRecord]],
    quick: bool,
    backend: str,
    workers: int | None = None,
) -> str:
    """The text of results.md: claims beside measurements, then figures and timings."""
    scale = "quick (reduced)" if quick else "paper"
    lines = [
        "# AIPoL (Sebag et al., ECML-PKDD 2016): the paper's claims and this run's measurements",
        "",
        f"Scale: {scale}. Backend: {backend}, {report.sweep.executed} runs executed now, "
        f"{report.sweep.skipped} reused from `{report.database.name}`, "
        f"{report.sweep.failed} failed now. Wall time: {report.seconds / 60:.1f} min "
        f"(sweep {report.sweep.seconds / 60:.1f} min on {report.sweep.workers or '-'} workers; "
        f"this machine: {os.cpu_count()} cores, {platform.machine()}).",
        "",
        "The suite's dynamics are not the paper's: its friction is the fraction of speed the "
        "mountain car loses per 0.02 s step, its kernel widths apply to features scaled to "
        "[0, 1]; compare shapes and orders of magnitude rather than exact values.",
        "",
        "| experiment | claim | paper | measured here |",
        "|---|---|---|---|",
    ]
    for claim in report.claims:
        lines.append(f"| {claim.experiment} | {claim.claim} | {claim.paper} | {claim.measured} |")
    lines += ["", "## Figures", ""]
    for path in report.files:
        if path.suffix == ".png":
            lines += [f"![{path.stem}]({path.name})", ""]
    lines += [
        "## Runs and timings",
        "",
        "| experiment | runs finished | runs failed | CPU min (finished runs) |",
        "|---|---|---|---|",
    ]
    finished = {
        name: [r for r in records if r.status == "finished"] for name, records in stored.items()
    }
    failed = [r for records in stored.values() for r in records if r.status == "failed"]
    for experiment in built:
        measured = [r.duration_s for r in finished[experiment.name]]
        n_failed = len(stored[experiment.name]) - len(measured)
        lines.append(
            f"| {experiment.name} | {len(measured)}/{len(experiment)} | {n_failed} | "
            f"{sum(measured) / 60:.1f} |"
        )
    if quick:
        workers = workers or os.cpu_count() or 1
        estimates = estimate_paper_seconds(finished, built, workers)
        total = sum(estimates.values()) / 60
        parts = ", ".join(f"{name} {seconds / 60:.0f} min" for name, seconds in estimates.items())
        lines += [
            "",
            f"Estimated paper scale on {workers} cores: {total:.0f} min ({parts}); "
            "from the mean measured run times here.",
        ]
    if report.videos:
        lines += ["", "## Videos", ""] + [f"- [{p.stem}](videos/{p.name})" for p in report.videos]
    if failed:
        lines += ["", f"## Failed runs ({len(failed)}; errors in `{report.database.name}`)", ""]
        lines += [
            f"- {r.experiment} seed {r.seed}: `{r.error.strip().splitlines()[-1]}`"
            for r in failed[:20]
        ]
    if report.warnings:
        lines += ["", "## Warnings", ""] + [f"- {w}" for w in report.warnings]
    return "\n".join(lines) + "\n"


# Command lines: ``aipol-mj reproduce`` and the scripts of agents/ share these. ----------------


def add_arguments(parser: argparse.ArgumentParser, choose_experiments: bool = True) -> None:
    """Adds the options of a reproduction run (scale, backend, output) to ``parser``."""
    parser.add_argument(
        "--quick",
        action="store_true",
        help="reduced scale, a few minutes on a laptop (default: paper scale)",
    )
    parser.add_argument(
        "--backend",
        default="local",
        choices=BACKENDS,
        help="local processes (default) or a Ray cluster",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="Ray cluster address ('auto' on a cluster node, ray://HEAD:10001); "
        "default: a local Ray",
    )
    parser.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: one per core)"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: runs/quick or runs/paper)"
    )
    parser.add_argument(
        "--retry-failed", action="store_true", help="run again the runs stored as failed"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    if choose_experiments:
        parser.add_argument(
            "--experiments",
            default=None,
            help=f"comma-separated subset of: {', '.join(ex.EXPERIMENTS)}",
        )
        parser.add_argument("--no-videos", action="store_true", help="skip the MP4 videos")


def parse_list(text: str | None, kind: type = float) -> tuple | None:
    """A comma-separated command-line list as a tuple of ``kind``; None stays None.

    Raises a ValueError naming the bad item (the builders then check ranges and repeats).
    """
    if text is None:
        return None
    items = [item.strip() for item in text.split(",") if item.strip()]
    values = []
    for item in items:
        try:
            values.append(
                kind(float(item)) if kind is int and float(item).is_integer() else kind(item)
            )
        except ValueError:
            what = "an integer" if kind is int else "a number"
            raise ValueError(f"{item!r} in {text!r} is not {what}.") from None
    return tuple(values)


def run_from_args(
    args: argparse.Namespace,
    experiments: Sequence[str] | None = None,
    grids: dict[str, dict[str, Any]] | None = None,
    videos: bool | None = None,
) -> int:
    """Runs `reproduce` from parsed `add_arguments` options; prints what it wrote."""
    if experiments is None and getattr(args, "experiments", None) is not None:
        experiments = [name.strip() for name in args.experiments.split(",") if name.strip()]
        experiments = check_experiments(experiments)
    if videos is None:
        videos = not getattr(args, "no_videos", False)
    out = args.out if args.out is not None else Path("runs") / ("quick" if args.quick else "paper")
    report = reproduce(
        out,
        quick=args.quick,
        backend=args.backend,
        address=args.address,
        workers=args.workers,
        experiments=experiments,
        grids=grids,
        videos=videos,
        retry_failed=args.retry_failed,
        progress=not args.no_progress,
    )
    print(report.sweep)
    for path in report.files + report.videos:
        print(f"wrote {path}")
    for warning in report.warnings:
        print(f"warning: {warning}")
    print(f"done in {report.seconds / 60:.1f} min; see {report.out / 'results.md'}")
    return 0
