"""The paper's experiments end to end on tiny grids: sweeps, tables, figures, results.md."""

from __future__ import annotations

import csv
import importlib
import json
import sqlite3
import subprocess
import sys
import textwrap
from html.parser import HTMLParser
from pathlib import Path

import mediapy
import numpy as np
import pytest

from aipol_mj import cli, experiments, render
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.experiments.sweep import ResultStore, experiment_records
from aipol_mj.reports.claims import VERDICTS, claims_of
from aipol_mj.reports.figures import write_csv
from aipol_mj.reports.results import estimate_paper_seconds
from aipol_mj.reports.videos import record_videos
from aipol_mj.reproduce import reproduce

AGENTS_DIR = Path(__file__).resolve().parents[1] / "agents"

TINY = {
    experiments.FRICTION: {"frictions": [0.01], "runs": 1},
    experiments.BICYCLE: {
        "n_cds": [1],
        "cd_lengths": [5],
        "runs": 1,
        "steps": 40,
        "target_cells": [],
        "recipes": ["paper"],
        "models": ["mujoco"],
    },
    experiments.MAPS: {"resolution": 5},
    experiments.PENDULUM: {"Cs": [1e-5], "gammas": [0.5], "runs": 1, "units": ["scaled"]},
}


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as handle:
        return list(csv.DictReader(handle))


def _count(db: Path) -> int:
    with sqlite3.connect(db) as connection:
        return connection.execute("SELECT COUNT(*) FROM runs").fetchone()[0]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    report = reproduce(out, quick=True, grids=TINY, videos=False, workers=2, progress=False)
    return out, report


def test_reproduce_writes_tables_figures_and_claims(tiny_run):
    out, report = tiny_run
    # The pendulum runs its cell and its control (a constant U).
    assert (report.sweep.executed, report.sweep.failed) == (3 + 1 + 1 + 2, 0)
    for name in experiments.EXPERIMENTS:
        assert (out / f"{name}.csv").stat().st_size > 0
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The tables hold what the runs stored.
    with ResultStore(report.database) as store:
        built = experiments.build(experiments.FRICTION, quick=True, **TINY[experiments.FRICTION])
        records = experiment_records(store, built)
    rows = _rows(out / f"{experiments.FRICTION}.csv")
    assert [row["method"] for row in rows] == list(experiments.METHODS)
    for row, record in zip(rows, records, strict=True):
        assert float(row["steps_mean"]) == record.result["steps"]
    assert len(records[2].result["learning_steps"]) == 100  # SARSA's 100 learning episodes
    grid = _rows(out / f"{experiments.MAPS}_grid.csv")
    assert len(grid) == 5 * 5
    assert {row["pi_sarsa"] for row in grid} <= {"backward", "neutral", "forward"}
    text = (out / "results.md").read_text()
    for name in experiments.EXPERIMENTS:
        assert f"| {name} |" in text and f"![{name}]({name}.png)" in text
    assert "Estimated paper scale" in text
    assert "20 CDs of length 5" not in text  # that cell is not in the tiny grid


def test_rerun_resumes_and_bad_input_loses_nothing(tiny_run):
    out, report = tiny_run
    stored = _count(report.database)
    again = reproduce(out, quick=True, grids=TINY, videos=False, progress=False)
    assert (again.sweep.executed, again.sweep.skipped) == (0, stored)
    bad = [
        ({"experiments": ["fig5"]}, "Unknown experiment 'fig5'"),
        ({"backend": "slurm"}, "valid: 'local', 'ray'"),
        ({"grids": {experiments.FRICTION: {"frictions": []}}}, "frictions is empty"),
        ({"grids": {experiments.FRICTION: {"frictions": [0.3]}}}, r"in \[0.0, 0.05\]"),
        ({"grids": {experiments.PENDULUM: {"Cs": [0.0]}}}, "> 0"),
        ({"grids": {experiments.BICYCLE: {"cd_lengths": [1]}}}, ">= 2"),
        ({"grids": {experiments.MAPS: {"colour": "red"}}}, "Unknown parameters"),
        ({"experiments": [experiments.MAPS], "grids": {experiments.BICYCLE: {}}}, "not chosen"),
    ]
    for kwargs, message in bad:
        arguments = {"quick": True, "videos": False, "progress": False} | kwargs
        with pytest.raises(ValueError, match=message):
            reproduce(out, **arguments)
    assert _count(report.database) == stored


def test_unusable_output_folder_or_database(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ValueError, match="Unusable output folder .*cannot create it"):
        reproduce(blocker / "out", quick=True, videos=False, progress=False)
    out = tmp_path / "foreign"
    out.mkdir()
    with sqlite3.connect(out / "results.sqlite") as connection:
        connection.execute("CREATE TABLE notes (text TEXT)")
    with pytest.raises(ValueError, match="something else"):
        reproduce(out, quick=True, grids=TINY, videos=False, progress=False)
    assert sorted(p.name for p in out.iterdir()) == ["results.sqlite"]


def test_cli_reports_bad_input(tmp_path, capsys):
    code = cli.main(["reproduce", "--quick", "--experiments", "fig5", "--out", str(tmp_path)])
    assert code == 2
    assert "Unknown experiment 'fig5'" in capsys.readouterr().err


def test_agent_scripts_parse_their_grids(tmp_path, capsys, monkeypatch):
    monkeypatch.syspath_prepend(str(AGENTS_DIR))
    cases = {
        "mountain_car_friction": (["--frictions", "0.01,0.01"], "repeats a value"),
        "bicycle_cds": (["--n-cds", "1,x"], "not an integer"),
        "mountain_car_maps": (["--resolution", "2"], ">= 3"),
        "pendulum_sensitivity": (["--gammas", ""], "gammas is empty"),
    }
    for name, (argv, message) in cases.items():
        script = importlib.import_module(name)
        assert script.main([*argv, "--quick", "--out", str(tmp_path / name)]) == 2
        assert message in capsys.readouterr().err
        assert not (tmp_path / name).exists()  # refused before anything was written


def test_agent_script_runs_its_experiment(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(AGENTS_DIR))
    script = importlib.import_module("pendulum_sensitivity")
    argv = ["--quick", "--Cs", "1e-5", "--gammas", "0.5", "--runs", "1", "--no-progress"]
    assert script.main([*argv, "--units", "scaled", "--out", str(tmp_path)]) == 0
    rows = _rows(tmp_path / "pendulum_sensitivity.csv")
    cells = [(r["units"], float(r["C"]), float(r["gamma"]), r["control"], int(r["runs"]))
             for r in rows]
    # The cell, then the control: the same planner on a constant U, which never swings up.
    default = AIPoLConfig.for_domain("pendulum")
    assert cells == [
        ("scaled", 1e-5, 0.5, "False", 1),
        ("scaled", default.u.ranker.C, default.u.ranker.gamma, "True", 1),
    ]
    assert rows[1]["successes"] == "0"
    assert (tmp_path / "pendulum_sensitivity.png").exists()


def test_claims_compare_methods():
    def row(friction, method, steps, successes=1):
        return {
            "friction": friction,
            "method": method,
            "runs": 2,
            "successes": successes,
            "steps_mean": steps,
            "steps_std": 1.0,
        }

    rows = [
        row(0.0, "model_based", 900.0),
        row(0.0, "sarsa", 150.0),
        row(0.015, "model_based", 240.0),
        row(0.015, "sarsa", 400.0),
        row(0.02, "model_based", 1000.0, 0),
        row(0.02, "sarsa", 1000.0, 0),
    ]
    claims = {c.claim.split(":")[0]: c for c in claims_of(experiments.FRICTION, rows)}
    moderate = claims["moderate friction ].01, .02]"]
    assert moderate.measured == (
        "AIPoL (known model) needs fewer mean steps at 1 of the 1 frictions where either "
        "reaches the goal (AIPoL vs SARSA: at 0.015, 240 vs 400); both miss the goal (1,000 "
        "steps, the cap) at 0.02: the claim holds at 1 of the 2 frictions of its range"
    )
    # Neither method reaches the goal on half the claimed range: not the whole range.
    assert moderate.verdict == "partly"
    low = claims["low friction"]
    assert low.measured.startswith("SARSA needs fewer mean steps at 1 of the 1 frictions")
    assert low.verdict == "reproduced"
    high = claims["high friction"]
    # "Above .02": a grid that stops at .02 does not test it.
    assert high.measured == "the grid stops at friction 0.02: no run above .02"
    assert high.verdict == "not tested"
    # SARSA wins at the moderate friction: AIPoL's claim is then not reproduced there.
    rows[3]["steps_mean"] = 200.0
    claims = {c.claim.split(":")[0]: c for c in claims_of(experiments.FRICTION, rows)}
    moderate = claims["moderate friction ].01, .02]"]
    assert moderate.verdict == "not reproduced"
    assert "SARSA needs fewer at 0.015, 240 vs 200" in moderate.measured


def test_paper_scale_estimate_scales_balanced_bicycle_runs(tiny_run):
    _, report = tiny_run
    with ResultStore(report.database) as store:
        built = experiments.build(experiments.BICYCLE, quick=True, **TINY[experiments.BICYCLE])
        records = experiment_records(store, built)
    record = records[0]
    per_run = record.result["cpu_s"] * (30_000 / 40 if record.result["success"] else 1.0)
    paper_runs = len(experiments.build(experiments.BICYCLE))
    estimate = estimate_paper_seconds({built.name: records}, [built], workers=2)
    assert estimate[built.name] == pytest.approx(per_run * paper_runs / 2)


def test_video_of_a_trained_agent(tmp_path):
    (path,) = record_videos(tmp_path, domains=("mountain_car",), seconds=0.4)
    assert path == tmp_path / "videos" / "mountain_car.mp4"
    frames = mediapy.read_video(path)
    assert frames.shape[0] == 21  # the reset state and 20 control steps of 0.02 s


def test_pendulum_claims_per_unit_reading_with_the_control_and_the_defaults_neighbours():
    default = AIPoLConfig.for_domain("pendulum")

    def row(units, C, gamma, successes, control=False):
        return {"cds": "default", "units": units, "C": C, "gamma": gamma, "control": control,
                "runs": 10, "successes": successes, "reached_up": 10,
                "time_up_for_good_mean": 5.0 if successes else None}

    rows = [row(u, C, g, 2 if g == 10.0 else 10) for u in ("scaled", "paper")
            for C in (1e-5, default.u.ranker.C, 1.0) for g in (2.2, default.u.ranker.gamma, 10.0)]
    rows.append(row("scaled", default.u.ranker.C, default.u.ranker.gamma, 0, control=True))
    found = claims_of(experiments.PENDULUM, rows)
    claims = {c.claim: c.measured for c in found}
    verdicts = {c.claim: c.verdict for c in found}
    good = ("[paper units, default CDs] C = 1, 1/sigma^2 in [1.7, 2.7]: up in about 3 s, "
            "and stays")
    assert claims[good].startswith("10 of 10 runs swing up and stay up; up for good after 5.0 s")
    assert verdicts[good] == "partly"  # up and stayed up, but after 5 s rather than about 3
    mine = next(k for k in claims if k.startswith("[scaled units, default CDs] this"))
    # Its neighbours include the cells at 1/sigma^2 10, which fail 8 runs of 10.
    assert claims[mine].startswith("10 of 10 runs")
    assert claims[mine].endswith(
        "its worst neighbouring cell (C 1e-05, 1/sigma^2 10): 2 of 10 runs"
    )
    assert verdicts[mine] == "partly"
    control = "[scaled units, default CDs] control: the same planner on a constant U fails " \
        "(U does the work)"
    assert claims[control].startswith("0 of 10 runs") and verdicts[control] == "reproduced"
    assert not any(k.startswith("[paper units, default CDs] control") for k in claims)


class _References(HTMLParser):
    """The files a page refers to (img, video, source, a), and its table cells."""

    def __init__(self):
        super().__init__()
        self.files, self.cells, self.tags = [], [], []
        self._cell = None

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        attrs = dict(attrs)
        for key in ("src", "href"):
            if attrs.get(key):
                self.files.append(attrs[key])
        if tag == "td":
            self._cell = ""

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data

    def handle_endtag(self, tag):
        if tag == "td":
            self.cells.append(self._cell)
            self._cell = None


def test_the_html_report_refers_only_to_files_beside_it(tiny_run):
    out, report = tiny_run
    page = out / "index.html"
    assert page in report.files
    parser = _References()
    parser.feed(page.read_text())
    assert parser.files, "the page shows no figure"
    for reference in parser.files:
        assert "://" not in reference and not reference.startswith("/"), reference
        assert (out / reference).is_file(), reference
    for name in experiments.EXPERIMENTS:
        assert f"{name}.png" in parser.files
    verdicts = [cell for cell in parser.cells if cell in VERDICTS]
    assert len(verdicts) == len(report.claims) > 0  # one verdict per claim row
    assert "script" not in parser.tags and "link" not in parser.tags  # nothing fetched
    text = (out / "results.md").read_text()
    assert "| verdict |" in text
    assert all(f"| **{c.verdict}** |" in text for c in report.claims)


def test_a_rerun_keeps_the_timings_and_the_videos_of_the_first(tiny_run):
    out, report = tiny_run
    first = (out / "results.md").read_text()
    assert f"The sweep ran {report.sweep.executed} runs on 2 workers" in first
    assert "CPU time (the process and its workers)" in first
    video = out / "videos" / "pendulum.mp4"
    frames = np.zeros((4, 32, 32, 3), dtype=np.uint8)
    render.write_video(video, frames, fps=20)
    again = reproduce(out, quick=True, grids=TINY, videos=False, progress=False)
    assert again.sweep.executed == 0 and again.videos == [video]
    text = (out / "results.md").read_text()
    assert f"The sweep ran {report.sweep.executed} runs on 2 workers" in text
    assert "on - workers" not in text and "0.0 min on" not in text
    assert "## Videos" in text and "(videos/pendulum.mp4)" in text
    assert '<video controls loop muted preload="metadata" src="videos/pendulum.mp4">' in (
        out / "index.html"
    ).read_text()
    sessions = json.loads((out / "timings.json").read_text())
    assert [s["executed"] for s in sessions][-1] == 0 and sessions[0]["executed"] > 0


def _in_a_fresh_process(body: str) -> None:
    """Runs ``body`` in a new interpreter: the clock counts its whole process tree, which in
    pytest's own process holds the workers other tests left behind (loky's, still busy or
    reaped later)."""
    head = "import subprocess, sys, time\nimport psutil\nfrom aipol_mj.reproduce import CpuClock\n"
    done = subprocess.run([sys.executable, "-c", head + textwrap.dedent(body)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


BUSY = "import time\nt = time.process_time()\nwhile time.process_time() - t < {}: pass\n"


def test_cpu_time_counts_busy_workers_and_not_their_waiting():
    _in_a_fresh_process(f"""
        clock = CpuClock()
        subprocess.run([sys.executable, "-c", {BUSY.format(0.6)!r}], check=True)
        assert clock.seconds() >= 0.5, clock.seconds()
        clock = CpuClock()
        started = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import time; time.sleep(1.0)"], check=True)
        assert time.perf_counter() - started >= 1.0
        assert clock.seconds() < 0.5, clock.seconds()  # a second of wall time, little CPU
    """)


def test_cpu_time_leaves_out_what_a_child_used_before_the_clock():
    _in_a_fresh_process(f"""
        child = subprocess.Popen([sys.executable, "-c", {BUSY.format(0.8)!r} + "time.sleep(1)"])
        process = psutil.Process(child.pid)
        while sum(process.cpu_times()[:2]) < 0.7 and child.poll() is None:  # busy part done
            time.sleep(0.05)
        clock = CpuClock()
        child.wait()  # reaped: RUSAGE_CHILDREN now holds its whole life
        assert clock.seconds() < 0.5, clock.seconds()
    """)


def test_the_paper_scale_estimate_uses_cpu_time(tiny_run):
    _, report = tiny_run
    with ResultStore(report.database) as store:
        built = experiments.build(experiments.FRICTION, quick=True, **TINY[experiments.FRICTION])
        records = experiment_records(store, built)
    # Each run stores its own CPU time (its worker's, every thread), at most its wall time.
    for record in records:
        assert 0 < record.result["cpu_s"] <= record.duration_s + 0.05
    paper_runs = len(experiments.build(experiments.FRICTION))
    mean_cpu = sum(r.result["cpu_s"] for r in records) / len(records)
    estimate = estimate_paper_seconds({built.name: records}, [built], workers=2)
    assert estimate[built.name] == pytest.approx(mean_cpu * paper_runs / 2)
    # Runs stored without their CPU time: their wall time times the sweep's CPU/wall ratio.
    for record in records:
        del record.result["cpu_s"]
    wall = estimate_paper_seconds({built.name: records}, [built], workers=2)
    cpu = estimate_paper_seconds({built.name: records}, [built], workers=2, cpu_per_wall=0.4)
    assert cpu[built.name] == pytest.approx(0.4 * wall[built.name])


def test_csv_floats_are_written_with_sensible_precision(tmp_path):
    path = write_csv(tmp_path / "t.csv", [{"a": 5.3500000000000005, "b": 3, "c": None,
                                           "d": 0.1 + 0.2}])
    assert path.read_text().splitlines() == ["a,b,c,d", "5.35,3,,0.3"]


def test_the_committed_quick_report_shows_every_file_it_refers_to():
    quick = Path(__file__).resolve().parents[1] / "docs" / "quick"
    parser = _References()
    parser.feed((quick / "index.html").read_text())
    local = [ref for ref in parser.files if "://" not in ref]
    assert local == parser.files  # nothing fetched from elsewhere
    for reference in local:
        assert (quick / reference).is_file(), reference
    assert any(ref.endswith(".mp4") for ref in local) and any(ref.endswith(".png") for ref in local)
    assert "| verdict |" in (quick / "results.md").read_text()
