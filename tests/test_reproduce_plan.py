"""What a user meets around a reproduction: its plan and estimate before the work, the
confirmation of long work, cost-weighted progress, the timings file's checks, cached videos,
the report's tables and columns."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest
import test_sweep

from aipol_mj import catalog, cli, experiments, render, suite
from aipol_mj.experiments import evaluation, pendulum, sweep
from aipol_mj.experiments.store import ResultStore, RunRecord
from aipol_mj.experiments.sweep import Experiment, config_hash, run_sweep
from aipol_mj.reports import claims as claims_module
from aipol_mj.reports import html, results, videos
from aipol_mj.reports.claims import Claim, claims_of
from aipol_mj.reproduce import (
    BICYCLE_CPU_PER_STEP_S,
    CONFIRM_CPU_S,
    DOCUMENTED_RUN_CPU_S,
    RunCosts,
    reproduce,
)

DOCS_QUICK = Path(__file__).resolve().parents[1] / "docs" / "quick"
TINY_PENDULUM = {experiments.PENDULUM: {"Cs": [1e-5], "gammas": [0.5], "runs": 1,
                                        "units": ["scaled"]}}


def _runs(db: Path) -> int:
    if not db.exists():
        return 0
    with sqlite3.connect(db) as connection:
        return connection.execute("SELECT COUNT(*) FROM runs").fetchone()[0]


def _record(experiment, config, seed=0, status="finished", result=None, error=None):
    return RunRecord(experiment, config_hash(config), seed, config, status, result, error,
                     "", "", 1.0, None, "0")


# The plan, its estimate and --yes --------------------------------------------------------


def test_paper_scale_prints_its_plan_and_refuses_without_yes(tmp_path, capsys):
    out = tmp_path / "paper"
    status = cli.main(["reproduce", "--out", str(out), "--no-videos", "--no-progress"])
    captured = capsys.readouterr()
    assert status == 2
    total = sum(len(experiments.build(name)) for name in experiments.EXPERIMENTS)
    assert f"scale: paper; output folder: {out}" in captured.out
    assert f"runs: {total:,} to do, 0 already stored (of {total:,})" in captured.out
    assert "estimated CPU time of the runs to do:" in captured.out
    assert "bicycle_cds: 8,200 to do, 0 stored" in captured.out
    assert "(per-run cost from documented figures)" in captured.out
    assert "add --yes" in captured.err and len(captured.err.strip().splitlines()) == 1
    assert _runs(out / "results.sqlite") == 0  # refused before any run


def test_small_work_needs_no_confirmation_and_its_session_counts_the_runs(tmp_path):
    lines = []
    report = reproduce(tmp_path, experiments=[experiments.PENDULUM], grids=TINY_PENDULUM,
                       videos=False, progress=False, workers=1, announce=lines.append)
    assert report.sweep.executed == 2
    assert any(line.startswith("runs: 2 to do, 0 already stored (of 2)") for line in lines)
    (session,) = json.loads((tmp_path / "timings.json").read_text())
    assert (session["executed"], session["reused"], session["total"]) == (2, 0, 2)
    assert session["scale"] == "paper" and session["estimated_cpu_s"] > 0
    # A rerun: its plan costs the stored runs' own CPU time, and it reuses them all.
    again_lines = []
    again = reproduce(tmp_path, experiments=[experiments.PENDULUM], grids=TINY_PENDULUM,
                      videos=False, progress=False, announce=again_lines.append)
    assert again.sweep.executed == 0
    assert any("0 to do, 2 stored" in line and "2 stored runs" in line for line in again_lines)
    sessions = json.loads((tmp_path / "timings.json").read_text())
    assert [(s["executed"], s["reused"]) for s in sessions] == [(2, 0), (0, 2)]


def test_work_above_the_threshold_needs_yes(tmp_path, monkeypatch):
    monkeypatch.setattr("aipol_mj.reproduce.CONFIRM_CPU_S", 1.0)
    with pytest.raises(ValueError, match=r"2 runs to do.*add --yes \(yes=True\)"):
        reproduce(tmp_path, experiments=[experiments.PENDULUM], grids=TINY_PENDULUM,
                  videos=False, progress=False)
    assert _runs(tmp_path / "results.sqlite") == 0
    assert CONFIRM_CPU_S == 30 * 60.0


def test_run_costs_come_from_stored_runs_else_documented_figures():
    bicycle = experiments.build(experiments.BICYCLE, quick=True)
    friction = experiments.build(experiments.FRICTION, quick=True)
    config = dict(bicycle.grid[0], steps=30_000)
    stored = {
        bicycle.name: [
            _record(bicycle.name, dict(config, steps=100), 0, result={"cpu_s": 2.0,
                                                                       "success": True}),
            _record(bicycle.name, dict(config, steps=100), 1, result={"cpu_s": 1.0,
                                                                       "success": False}),
        ],
        friction.name: [],
    }
    costs = RunCosts(stored)
    # The balanced run scales with the steps asked for; the fallen one counts as it is.
    assert costs(bicycle, config) == pytest.approx((2.0 * 300 + 1.0) / 2)
    assert costs.basis == {bicycle.name: "2 stored runs", friction.name: "documented figures"}
    assert costs(friction, friction.grid[0]) == DOCUMENTED_RUN_CPU_S[friction.name]
    # Without stored runs, a bicycle run's documented cost grows with its steps.
    empty = RunCosts({bicycle.name: []})
    grown = empty(bicycle, config) - empty(bicycle, dict(config, steps=3_000))
    assert grown == pytest.approx(BICYCLE_CPU_PER_STEP_S * 27_000)


class _Bar:
    """A stand-in for tqdm that keeps what the sweep gives it."""

    made: list = []

    def __init__(self, *args, total=None, disable=False, **kwargs):
        self.total, self.updates = total, []
        _Bar.made.append(self)

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        return False

    def update(self, n=1):
        self.updates.append(n)

    def set_postfix_str(self, *args, **kwargs):
        pass

    set_postfix = set_postfix_str


def test_the_sweep_bar_advances_by_expected_cost(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep, "tqdm", _Bar)
    _Bar.made = []
    experiment = Experiment("product", test_sweep.product_run, [{"x": 1}, {"x": 10}], seeds=[0])
    report = run_sweep(experiment, tmp_path / "db.sqlite", workers=1,
                       cost=lambda e, config: float(config["x"]))
    assert report.executed == 2
    (bar,) = _Bar.made
    assert bar.total == 11.0 and sorted(bar.updates) == [1.0, 10.0]


def test_a_bad_cost_is_refused_before_any_run(tmp_path):
    experiment = Experiment("product", test_sweep.product_run, [{"x": 1}], seeds=[0])
    with pytest.raises(ValueError, match="cost of an product run must be a number > 0"):
        run_sweep(experiment, tmp_path / "db.sqlite", cost=lambda e, c: 0.0, progress=False)
    assert _runs(tmp_path / "db.sqlite") == 0


# The timings file and failed rows, checked before the work ----------------------------------


@pytest.mark.parametrize(
    "sessions, message",
    [
        ([{"executed": 3, "workers": 2}], "entry 0 ran runs .* but has no sweep_wall_s"),
        ([{"executed": 0}, {"executed": 3, "sweep_wall_s": "ten"}],
         "entry 1 has sweep_wall_s 'ten', not a number of seconds"),
        ([{"executed": "3", "sweep_wall_s": 1.0}], "entry 0 has executed '3', not an integer"),
        ([7], "entry 0 is a JSON int, not an object"),
        ({"executed": 3}, "holds a JSON dict, not a list of sessions"),
    ],
)
def test_a_bad_timings_file_is_refused_before_the_sweep(tmp_path, sessions, message):
    (tmp_path / "timings.json").write_text(json.dumps(sessions))
    with pytest.raises(ValueError, match=message) as error:
        reproduce(tmp_path, experiments=[experiments.PENDULUM], grids=TINY_PENDULUM,
                  videos=False, progress=False)
    assert str(tmp_path / "timings.json") in str(error.value)
    assert "\n" not in str(error.value)
    assert _runs(tmp_path / "results.sqlite") == 0


def test_a_timings_file_that_is_not_json_is_refused(tmp_path):
    (tmp_path / "timings.json").write_text("[{")
    with pytest.raises(ValueError, match="timings.json is not JSON"):
        results.read_sessions(tmp_path)


@pytest.mark.parametrize("error", [None, "", "  \n "])
def test_a_failed_row_without_its_error_is_refused_before_the_sweep(tmp_path, error):
    built = experiments.build(experiments.PENDULUM, **TINY_PENDULUM[experiments.PENDULUM])
    digest, seed, config = built.keys()[0]
    with ResultStore(tmp_path / "results.sqlite") as store:
        store.record(built.name, digest, seed, config, status="failed", result_json=None,
                     error=error, started=0.0, finished=1.0)
        with pytest.raises(ValueError, match="is corrupt: it is failed without its error text"):
            store.records(built.name)
    with pytest.raises(ValueError, match="failed without its error text"):
        reproduce(tmp_path, experiments=[experiments.PENDULUM], grids=TINY_PENDULUM,
                  videos=False, progress=False)
    assert _runs(tmp_path / "results.sqlite") == 1  # nothing run, nothing replaced


def test_the_last_line_of_an_error_never_fails():
    assert sweep.last_line("Traceback\n  x\nValueError: bad\n\n") == "ValueError: bad"
    assert sweep.last_line(None) == sweep.last_line("  ") == "(no error text stored)"


# The committed quick reproduction -----------------------------------------------------------


def test_docs_quick_is_one_complete_fresh_invocation():
    sessions = json.loads((DOCS_QUICK / "timings.json").read_text())
    assert len(sessions) == 1, "docs/quick must come from one invocation"
    (session,) = sessions
    total = sum(len(experiments.build(n, quick=True)) for n in experiments.EXPERIMENTS)
    assert session["total"] == total
    assert (session["executed"], session["reused"], session["failed"]) == (total, 0, 0)
    assert session["scale"] == "quick"
    text = (DOCS_QUICK / "results.md").read_text()
    assert f"{total} runs executed, 0 reused" in text
    for name in experiments.EXPERIMENTS:
        assert (DOCS_QUICK / f"{name}.csv").is_file() and (DOCS_QUICK / f"{name}.png").is_file()


# Videos -------------------------------------------------------------------------------------


def test_videos_are_reused_when_their_key_matches(tmp_path, monkeypatch):
    (path,) = videos.record_videos(tmp_path, domains=("mountain_car",), seconds=0.4)
    key = json.loads(path.with_suffix(".json").read_text())
    assert key == videos.video_key("mountain_car", 0, 0.4)
    assert key["agent"]["u_C"] is not None and key["frame_size"] == [320, 240]
    if videos.webm_available():
        assert path.with_suffix(".webm").stat().st_size > 0
    made = path.stat().st_mtime_ns

    def refuse(*args, **kwargs):
        raise AssertionError("rendered again")

    monkeypatch.setattr(render, "record_video", refuse)
    assert videos.record_videos(tmp_path, domains=("mountain_car",), seconds=0.4) == [path]
    assert path.stat().st_mtime_ns == made
    # Another length is another video: rendered anew.
    with pytest.raises(AssertionError, match="rendered again"):
        videos.record_videos(tmp_path, domains=("mountain_car",), seconds=0.6)
    assert not path.with_suffix(".json").exists()  # no key names the old video now


def test_the_page_offers_a_webm_source_beside_the_mp4():
    content = results.ReportContent(
        title="t", facts=[], note="", claims=[], figures=[], videos=["videos/pendulum.mp4"],
        runs=[], timings=[], failed=[], warnings=[], webm=["videos/pendulum.webm"],
    )
    page = html.report_html(content)
    assert '<source src="videos/pendulum.mp4" type="video/mp4">' in page
    assert '<source src="videos/pendulum.webm" type="video/webm">' in page


# The report's tables ------------------------------------------------------------------------


def test_the_package_own_claims_go_to_a_table_beyond_the_paper():
    mine = Claim("x", "the defaults balance", claims_module.NOT_IN_PAPER, "3 of 3", "reproduced",
                 beyond=True)
    paper = Claim("x", "the paper's claim", "success", "0 of 3", "not reproduced")
    content = results.ReportContent(
        title="t", facts=[("runs", "2 runs executed, 0 reused from results.sqlite")], note="",
        claims=[mine, paper], figures=[], videos=[], runs=[], timings=[], failed=[],
        warnings=[],
    )
    text = results.results_markdown(content)
    head, beyond = text.split("## Beyond the paper")
    assert "the paper's claim" in head and "the defaults balance" not in head
    assert "the defaults balance" in beyond and "**reproduced** (1)" in beyond
    assert "**reproduced**" not in head.split("Verdicts:")[1]
    page = html.report_html(content)
    assert '<h2 id="beyond">Beyond the paper</h2>' in page and "`" not in page


def test_every_not_in_the_paper_claim_is_beyond():
    from aipol_mj.aipol.config import AIPoLConfig

    bicycle = AIPoLConfig.for_domain("bicycle")

    def row(n, length, start, successes, recipe="default"):
        return {"model": "mujoco", "recipe": recipe, "n_cds": n, "cd_length": length,
                "cd_start": start, "runs": 3, "successes": successes, "steps": 3000}

    rows = [row(1, 5, "target", 0), row(20, 5, "random", 0),
            row(bicycle.cd.n_cds, bicycle.cd.length, bicycle.cd.start, 3)]
    found = claims_of(experiments.BICYCLE, rows)
    for claim in found:
        assert claim.beyond == (claim.paper == claims_module.NOT_IN_PAPER)
    few = next(c for c in found if c.claim.startswith("few, short CDs"))
    # Only the defaults' large budget balances: the claim of few, short CDs is not reproduced.
    assert few.verdict == "not reproduced", few
    rows[0]["successes"] = 1
    few = next(c for c in claims_of(experiments.BICYCLE, rows)
               if c.claim.startswith("few, short CDs"))
    assert few.verdict == "partly" and "1 x 5 (target start), 1 of 3 runs balance" in few.measured


def test_a_friction_range_outside_the_grid_is_not_tested():
    rows = [{"friction": 0.01, "method": m, "runs": 2, "successes": 2, "steps_mean": 200.0,
             "steps_std": 1.0} for m in experiments.METHODS]
    found = {c.claim.split(":")[0]: c for c in claims_of(experiments.FRICTION, rows)}
    assert found["moderate friction ].01, .02]"].verdict == "not tested"
    assert found["high friction"].verdict == "not tested"
    rows += [{"friction": 0.03, "method": m, "runs": 2, "successes": 0, "steps_mean": 1000.0,
              "steps_std": 0.0} for m in experiments.METHODS]
    high = {c.claim.split(":")[0]: c for c in claims_of(experiments.FRICTION, rows)}
    assert high["high friction"].verdict == "reproduced"


def test_qualitative_is_only_for_proxies_of_words_or_pictures():
    # The friction claims are measured directly (steps to the goal): never qualitative.
    rows = [{"friction": f, "method": m, "runs": 2, "successes": 0 if f > 0.015 else 2,
             "steps_mean": 1000.0 if f > 0.015 else 200.0, "steps_std": 0.0}
            for f in (0.0, 0.01, 0.02, 0.03) for m in experiments.METHODS]
    assert all(c.verdict != "qualitative" for c in claims_of(experiments.FRICTION, rows))


def test_pendulum_times_are_mean_and_median_of_the_same_quantity_and_controls_cite_no_cell():
    config = {"cds": "paper", "agent": {"u_C": 1.0, "u_gamma": 2.2, "feature_units": "scaled"}}
    results_ = [
        {"success": True, "time_first_up": 1.0, "time_to_up": 2.0, "train_seconds": 1.0},
        {"success": True, "time_first_up": 3.0, "time_to_up": 8.0, "train_seconds": 1.0},
        {"success": False, "time_first_up": 5.0, "time_to_up": None, "train_seconds": 1.0},
    ]
    records = [_record(pendulum.NAME, config, k, result=r) for k, r in enumerate(results_)]
    (row,) = pendulum.table(records)
    assert (row["time_first_up_mean"], row["time_first_up_median"]) == (3.0, 3.0)
    assert (row["time_up_for_good_mean"], row["time_up_for_good_median"]) == (5.0, 5.0)
    assert "time_to_up_mean" not in row and "time_to_up_median" not in row
    control = dict(config, control=True)
    records = [_record(pendulum.NAME, control, k, result=r) for k, r in enumerate(results_)]
    rows = pendulum.table(records) + [dict(row, gamma=g) for g in (0.5, 2.2)]
    control_claim = next(c for c in claims_of(experiments.PENDULUM, rows) if "control" in c.claim)
    assert "cells:" not in control_claim.measured and "C 1," not in control_claim.measured
    assert control_claim.beyond


# Evaluation: decision cost and the step bar -------------------------------------------------


class _Planner:
    """An agent whose every 10th decision is slow (a replanning), the others reading a plan."""

    def __init__(self, env):
        self.env, self.actions_, self.calls = env, [np.zeros(1)], 0

    def act_now(self):
        self.calls += 1
        if self.calls % 10 == 1:
            import time

            time.sleep(0.02)  # 4 of 40 decisions: a mean of 2 ms, a median near 0
        return 0


def test_evaluate_reports_the_mean_decision_cost_beside_the_median(capsys):
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    record = evaluation.run_episode(_Planner(env), env, seed=0, max_steps=40)
    assert record["decision_mean_us"] > 1000 > record["decision_us"]
    summary = evaluation.summarize([record])
    assert summary["decision_mean_us"]["mean"] == pytest.approx(record["decision_mean_us"])
    assert "decision cost per step (us)" in cli.evaluate.format_summary(summary)
    assert capsys.readouterr().err == ""  # no step bar unless asked


def test_a_long_episode_shows_a_step_bar(capsys):
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    evaluation.run_episode(_Planner(env), env, seed=0, max_steps=30, progress=True)
    assert "episode" in capsys.readouterr().err
    # tqdm's convention: None shows it on a terminal only (pytest's stderr is not one).
    evaluation.run_episode(_Planner(env), env, seed=0, max_steps=30, progress=None)
    assert "episode" not in capsys.readouterr().err


# The tour -----------------------------------------------------------------------------------


def test_tour_help_gives_its_defaults_and_duration(capsys):
    with pytest.raises(SystemExit):
        cli.main(["tour", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "default: runs/tour" in text and "default: 10.0" in text and "minutes" in text


def test_tour_gives_every_task_its_return(tmp_path, monkeypatch, capsys):
    tasks = [t for t in catalog.all_tasks()
             if t[:2] == catalog.REFERENCE_TASK or t[0] == "pendulum"]
    monkeypatch.setattr(cli.tasks, "all_tasks", lambda: tasks)
    assert cli.main(["tour", "--out", str(tmp_path), "--seconds", "0.2"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary) == len(tasks) >= 2
    assert all(isinstance(entry["return"], float) for entry in summary.values())
    assert "tour" in capsys.readouterr().err  # the bar over the tasks
    # The video's own episode gives the return: the same as an unrendered one.
    (pendulum_task,) = [t for t in tasks if t[0] == "pendulum"]
    env = suite.load(pendulum_task[0], pendulum_task[1], task_kwargs={"random": 0})
    assert summary["/".join(pendulum_task[:2])]["return"] == pytest.approx(
        cli.tasks._random_episode(env, 0.2, 0)
    )
