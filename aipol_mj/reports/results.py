"""What a reproduction writes besides the sweep: each experiment's CSV and figure, results.md."""

from __future__ import annotations

import dataclasses
import json
import os
import platform
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from aipol_mj import experiments
from aipol_mj.experiments.maps import grid_rows
from aipol_mj.experiments.store import ResultStore, RunRecord
from aipol_mj.experiments.sweep import Experiment, SweepReport, experiment_records, last_line
from aipol_mj.reports import figures
from aipol_mj.reports.claims import VERDICT_MEANINGS, VERDICTS, Claim

#: Where a reproduction keeps the timings of its invocations, beside results.sqlite.
TIMINGS_FILE = "timings.json"


@dataclasses.dataclass
class ReproduceReport:
    """What `reproduce` wrote, and how long it took.

    ``sessions`` holds the timings of every invocation on this output folder (`TIMINGS_FILE`),
    this one last: a rerun that reuses the stored runs keeps the timings of those that ran them.
    """

    out: Path
    database: Path
    sweep: SweepReport
    files: list[Path] = dataclasses.field(default_factory=list)
    videos: list[Path] = dataclasses.field(default_factory=list)
    claims: list[Claim] = dataclasses.field(default_factory=list)
    seconds: float = 0.0
    warnings: list[str] = dataclasses.field(default_factory=list)
    sessions: list[dict[str, Any]] = dataclasses.field(default_factory=list)


#: The fields of a session of `TIMINGS_FILE`: integer counts, seconds (a number, or None
#: where unmeasured), and text.
_SESSION_COUNTS = ("executed", "failed", "workers", "reused", "total")
_SESSION_SECONDS = ("sweep_wall_s", "sweep_cpu_s", "figures_wall_s", "total_wall_s",
                    "videos_wall_s", "estimated_cpu_s")
_SESSION_TEXT = ("started", "backend", "scale")


def read_sessions(out: Path) -> list[dict[str, Any]]:
    """The timings of the earlier invocations on ``out`` ([] if there is no file yet).

    Raises:
      ValueError: one line naming the file and the entry, for a file that is not a JSON list
        of sessions as `write_sessions` writes them (an entry not an object, a count not an
        integer, seconds not a number, a session that ran runs without its sweep's wall time).
    """
    path = out / TIMINGS_FILE
    try:
        text = path.read_text()
    except FileNotFoundError:
        return []
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"Cannot read {path}: {error}; move it away to start it anew.") from None
    try:
        sessions = json.loads(text)
    except ValueError as error:
        raise ValueError(f"{path} is not JSON ({error}); fix it or move it away (it only "
                         "keeps the timings of earlier invocations).") from None
    if not isinstance(sessions, list):
        raise ValueError(f"{path} holds a JSON {type(sessions).__name__}, not a list of "
                         "sessions; fix it or move it away.")
    for index, session in enumerate(sessions):
        problem = _session_problem(session)
        if problem:
            raise ValueError(f"{path}: entry {index} {problem}; fix or delete that entry (or "
                             "move the file away), then rerun.")
    return sessions


def _session_problem(session: Any) -> str | None:
    """What is wrong with one entry of `TIMINGS_FILE`, or None."""
    if not isinstance(session, dict):
        return f"is a JSON {type(session).__name__}, not an object"
    for key in _SESSION_COUNTS:
        value = session.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                  or value < 0):
            return f"has {key} {value!r}, not an integer >= 0"
    for key in _SESSION_SECONDS:
        value = session.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))
                                  or not 0 <= value < float("inf")):
            return f"has {key} {value!r}, not a number of seconds >= 0"
    for key in _SESSION_TEXT:
        if session.get(key) is not None and not isinstance(session[key], str):
            return f"has {key} {session[key]!r}, not a string"
    if session.get("executed") and session.get("sweep_wall_s") is None:
        return "ran runs (executed > 0) but has no sweep_wall_s"
    return None


def write_sessions(out: Path, sessions: Sequence[dict[str, Any]]) -> Path:
    """Writes the timings of every invocation (JSON), atomically."""
    path = out / TIMINGS_FILE
    partial = path.with_name(path.name + ".partial")
    partial.write_text(json.dumps(list(sessions), indent=2))
    os.replace(partial, path)
    return path


def write_experiment(experiment: Experiment, store: ResultStore, out: Path) -> list[Path]:
    """Writes the CSV table(s) and the PNG figure of one experiment from its stored runs."""
    records = experiment_records(store, experiment)
    rows = experiments.table(experiment.name, records)
    stem = out / experiment.name
    files = [figures.write_csv(stem.with_suffix(".csv"), rows)]
    if experiment.name == experiments.MAPS:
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
            experiments.FRICTION: figures.friction_figure,
            experiments.BICYCLE: figures.bicycle_figure,
            experiments.PENDULUM: figures.pendulum_figure,
        }[experiment.name]
        files.append(draw(rows, stem.with_suffix(".png")))
    return files


def estimate_paper_seconds(
    finished: dict[str, list[RunRecord]],
    measured: Sequence[Experiment],
    workers: int,
    cpu_per_wall: float = 1.0,
) -> dict[str, float]:
    """Wall seconds of each paper-scale experiment on ``workers`` dedicated cores.

    The mean CPU time of a measured run (its ``cpu_s``; for a run stored without it, its wall
    time times ``cpu_per_wall``, the sweep's CPU time over its runs' summed wall time: below 1
    on a loaded machine) times the paper's number of runs, over the workers. A bicycle run that
    balanced all its steps is scaled to the paper's steps (its cost grows with them); one that
    fell would fall as early at paper scale.
    """
    estimates = {}
    for experiment in measured:
        records = finished.get(experiment.name) or []
        if not records:
            continue
        paper = experiments.build(experiment.name)
        seconds = []
        for record in records:
            scale = 1.0
            if experiment.name == experiments.BICYCLE and record.result["success"]:
                scale = paper.grid[0]["steps"] / record.config["steps"]
            cpu = record.result.get("cpu_s")
            cpu = record.duration_s * cpu_per_wall if cpu is None else cpu
            seconds.append(cpu * scale)
        estimates[experiment.name] = sum(seconds) / len(seconds) * len(paper) / workers
    return estimates


#: A caption per experiment's figure, for results.md and index.html.
FIGURE_CAPTIONS = {
    experiments.FRICTION: "Fig. 1, mountain car: steps to the goal against friction, for AIPoL "
    "with and without the model and SARSA(lambda). Points: the mean over runs; bars and bands: "
    "one standard deviation, clipped to the 1,000-step cap (a run that misses the goal counts "
    "1,000).",
    experiments.BICYCLE: "Fig. 2, bicycle: the fraction of runs that balance, against the number "
    "and the length of the counter-demonstrations, on the MuJoCo bicycle and the paper's "
    "bicycle, for Table 1's recipe and the package's defaults.",
    experiments.MAPS: "Fig. 3, mountain car over its state plane: the counter-demonstration, U "
    "(rescaled to [0, 1]), SARSA's value, one model-free AIPoL trajectory, and the policy maps "
    "of pi_U, pi_Q and SARSA.",
    experiments.PENDULUM: "Fig. 4, pendulum: the success rate (up, and stayed up) and the mean "
    "time to the up-state over the RankSVM's C and 1/sigma^2.",
}


def _minutes(seconds: float | None) -> str:
    return "-" if seconds is None else f"{seconds / 60:.1f} min"


def _plural(count: int, noun: str) -> str:
    return f"{count:,} {noun}" + ("" if count == 1 else "s")


@dataclasses.dataclass
class ReportContent:
    """What results.md and index.html show, in words and paths (relative to the output)."""

    title: str
    facts: list[tuple[str, str]]
    note: str
    claims: list[Claim]
    figures: list[tuple[str, str]]  # (file name, caption)
    videos: list[str]  # paths relative to the output folder
    runs: list[tuple[str, str, int, str, str]]  # (experiment, finished/total, failed, mean
    # wall time per run, mean CPU time per run)
    timings: list[str]
    failed: list[str]
    warnings: list[str]
    #: The WebM copies of ``videos`` that exist (relative paths), for browsers without H.264.
    webm: list[str] = dataclasses.field(default_factory=list)


def _sweep_sessions(sessions: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return [s for s in sessions if s.get("executed")]


def report_content(
    report: ReproduceReport,
    built: Sequence[Experiment],
    stored: dict[str, list[RunRecord]],
    quick: bool,
    backend: str,
    workers: int | None = None,
) -> ReportContent:
    """The content of the report, from the stored runs and the timings of every invocation."""
    finished = {
        name: [r for r in records if r.status == "finished"] for name, records in stored.items()
    }
    failed = [r for records in stored.values() for r in records if r.status == "failed"]
    total_runs = sum(len(e) for e in built)
    done = sum(len(v) for v in finished.values())
    facts = [
        ("scale", "quick (reduced)" if quick else "paper"),
        ("runs", f"{done:,} of {total_runs:,} finished, {len(failed)} failed"),
        ("this invocation", f"{_plural(report.sweep.executed, 'run')} executed, "
                            f"{report.sweep.skipped:,} reused from {report.database.name}"),
        ("backend", backend),
        ("machine", f"{os.cpu_count()} cores, {platform.machine()}"),
    ]
    timings, ratio, cores = _timing_lines(report, stored, workers)
    if quick and any(finished.values()):
        timings.append(_paper_scale_line(finished, built, cores, ratio))
    return ReportContent(
        title="AIPoL (Sebag et al., ECML-PKDD 2016): the paper's claims and this reproduction",
        facts=facts,
        note="The suite's dynamics are not the paper's: its friction is the fraction of speed "
        "the mountain car loses per 0.02 s step, its kernel widths apply to features scaled to "
        "[0, 1]; compare shapes and orders of magnitude rather than exact values.",
        claims=list(report.claims),
        figures=[
            (path.name, FIGURE_CAPTIONS.get(path.stem, path.stem))
            for path in report.files
            if path.suffix == ".png"
        ],
        videos=[path.relative_to(report.out).as_posix() for path in report.videos],
        webm=[
            webm.relative_to(report.out).as_posix() for path in report.videos
            if (webm := path.with_suffix(".webm")).is_file() and webm.stat().st_size > 0
        ],
        runs=_run_rows(built, stored, finished),
        timings=timings,
        failed=[
            f"{r.experiment} seed {r.seed}: {last_line(r.error)}" for r in failed[:20]
        ],
        warnings=list(report.warnings),
    )


def _run_rows(built: Sequence[Experiment], stored: dict[str, list[RunRecord]],
              finished: dict[str, list[RunRecord]]) -> list[tuple[str, str, int, str, str]]:
    """Per experiment: finished/total, failed, mean wall and CPU time per run."""
    runs = []
    for experiment in built:
        measured = [r.duration_s for r in finished[experiment.name]]
        cpus = [r.result.get("cpu_s") for r in finished[experiment.name]]
        mean = f"{sum(measured) / len(measured):.1f} s" if measured else "-"
        cpu = (
            f"{sum(cpus) / len(cpus):.1f} s" if cpus and all(c is not None for c in cpus)
            else "-"
        )
        runs.append((
            experiment.name, f"{len(measured)}/{len(experiment)}",
            len(stored[experiment.name]) - len(measured), mean, cpu,
        ))
    return runs


def _paper_scale_line(finished: dict[str, list[RunRecord]], built: Sequence[Experiment],
                      cores: int, ratio: float | None) -> str:
    """The estimate of the paper-scale run's time, from a quick run's measured runs."""
    estimates = estimate_paper_seconds(finished, built, cores, ratio or 1.0)
    total = sum(estimates.values()) / 60
    parts = ", ".join(f"{name} {seconds / 60:,.0f} min" for name, seconds in estimates.items())
    timed = all(
        r.result.get("cpu_s") is not None for group in finished.values() for r in group
    )
    basis = (
        "each run's own CPU time" if timed
        else f"each run's wall time times the sweep's CPU/wall ratio {ratio:.2f}, the runs "
        "having been stored without their own CPU time: a rough figure where the machine's "
        "load varied during the sweep" if ratio is not None
        else "each run's wall time (no CPU time was measured)"
    )
    return (
        f"Estimated paper scale on {cores} dedicated cores: {total:,.0f} min ({parts}); "
        f"from the CPU time per run measured here ({basis})."
    )


def _timing_lines(
    report: ReproduceReport, stored: dict[str, list[RunRecord]], workers: int | None
) -> tuple[list[str], float | None, int]:
    """The timing sentences, the sweep's CPU/wall ratio (None if unmeasured), its cores."""
    sessions = _sweep_sessions(report.sessions)
    lines = []
    ratio = None
    cores = max((s.get("workers") or 0 for s in sessions), default=0)
    cores = cores or report.sweep.workers or workers or os.cpu_count() or 1
    if sessions:
        wall = sum(s["sweep_wall_s"] for s in sessions)
        cpus = [s.get("sweep_cpu_s") for s in sessions]
        executed = sum(s["executed"] for s in sessions)
        when = sessions[0].get("started", "?")
        cpu_text = (
            f", {_minutes(sum(cpus))} CPU time (the process and its workers)"
            if all(c is not None for c in cpus)
            else " (CPU time not measured: Ray workers)"
        )
        lines.append(
            f"The sweep ran {_plural(executed, 'run')} on {cores} workers in {_minutes(wall)} of "
            f"wall time{cpu_text}, in {_plural(len(sessions), 'invocation')} from {when}."
        )
        records = [r for group in stored.values() for r in group]
        # The ratio is only known when the recorded invocations ran every stored run.
        if all(c is not None for c in cpus) and executed >= len(records):
            run_wall = sum(r.duration_s for r in records)
            ratio = sum(cpus) / run_wall if run_wall > 0 else None
    else:
        lines.append("The runs' timings were not recorded (they ran before timings.json existed).")
    last = {}
    for session in report.sessions:
        for key in ("figures_wall_s", "videos_wall_s"):
            if session.get(key) is not None:
                last[key] = session[key]
    if last:
        lines.append(
            f"Figures and tables: {_minutes(last.get('figures_wall_s'))}; videos: "
            f"{_minutes(last.get('videos_wall_s'))} of wall time (their latest making)."
        )
    lines.append(f"This invocation: {_minutes(report.seconds)} of wall time.")
    return lines, ratio, cores


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def split_claims(claims: Sequence[Claim]) -> tuple[list[Claim], list[Claim]]:
    """The paper's claims, and this package's own (``beyond``), each in its order."""
    return [c for c in claims if not c.beyond], [c for c in claims if c.beyond]


def verdict_summary(claims: Sequence[Claim]) -> str:
    """'Verdicts: **reproduced** (3): ...; ...' over ``claims``, the verdicts given only."""
    counts = {v: sum(c.verdict == v for c in claims) for v in VERDICTS}
    if not claims:
        return "No claims measured."
    return "Verdicts: " + "; ".join(
        f"**{verdict}** ({counts[verdict]}): {meaning}"
        for verdict, meaning in VERDICT_MEANINGS.items()
        if counts[verdict]
    ) + "."


def _claims_table(claims: Sequence[Claim]) -> list[str]:
    lines = ["| experiment | claim | paper | measured here | verdict |", "|---|---|---|---|---|"]
    for claim in claims:
        lines.append(
            f"| {claim.experiment} | {_cell(claim.claim)} | {_cell(claim.paper)} | "
            f"{_cell(claim.measured)} | **{claim.verdict}** |"
        )
    return lines


def results_markdown(content: ReportContent) -> str:
    """The text of results.md: claims with verdicts, figures, videos, runs and timings."""
    lines = [f"# {content.title}", ""]
    lines.append(". ".join(f"{key.capitalize()}: {value}" for key, value in content.facts) + ".")
    lines += ["", content.note, ""]
    paper, beyond = split_claims(content.claims)
    lines += _claims_table(paper)
    lines += ["", verdict_summary(paper), ""]
    if beyond:
        lines += [
            "## Beyond the paper",
            "",
            "This package's own claims (its defaults, its controls), which the paper does not "
            "make:",
            "",
            *_claims_table(beyond),
            "",
            verdict_summary(beyond),
            "",
        ]
    lines += [
        "## Figures",
        "",
    ]
    for name, caption in content.figures:
        lines += [f"![{Path(name).stem}]({name})", "", f"*{caption}*", ""]
    if content.videos:
        lines += ["## Videos", ""] + [f"- [{Path(v).stem}]({v})" for v in content.videos] + [""]
    lines += [
        "## Runs and timings",
        "",
        "| experiment | runs finished | runs failed | mean wall time per run | "
        "mean CPU time per run |",
        "|---|---|---|---|---|",
    ]
    lines += [f"| {name} | {done} | {failed} | {mean} | {cpu} |" for name, done, failed, mean, cpu
              in content.runs]
    lines += [""] + content.timings
    if content.failed:
        lines += ["", "## Failed runs (their errors are in the database)", ""]
        lines += [f"- `{line}`" for line in content.failed]
    if content.warnings:
        lines += ["", "## Warnings", ""] + [f"- {w}" for w in content.warnings]
    return "\n".join(lines) + "\n"
