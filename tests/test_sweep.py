"""Sweeps: resumable, failure-tolerant runs of grids x seeds on local processes and Ray."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from aipol_mj.experiments.sweep import (
    Experiment,
    ResultStore,
    config_hash,
    experiment_records,
    run_sweep,
)

TESTS_DIR = Path(__file__).resolve().parent


# Run functions: module-level, so that spawned workers and Ray import them by name.


def product_run(config: dict, seed: int) -> dict:
    time.sleep(config.get("sleep", 0.0))
    return {"product": config["x"] * seed, "pid": os.getpid()}


def flaky_run(config: dict, seed: int) -> dict:
    if seed == 1:
        raise RuntimeError(f"seed {seed} is cursed")
    return {"x": config["x"]}


def diverging_run(config: dict, seed: int) -> dict:
    """A pendulum thrown at an absurd speed: MuJoCo's solver diverges, dm_control raises."""
    from aipol_mj import suite

    env = suite.load("pendulum", "swingup", task_kwargs={"random": seed})
    env.reset()
    env.physics.data.qvel[:] = config["speed"]
    for _ in range(10):
        env.step(env.task.actions[0])
    return {"survived": True}


def nan_run(config: dict, seed: int) -> dict:
    return {"value": float("nan")}


def crashing_run(config: dict, seed: int) -> dict:
    """Seed 1 kills its own worker process, as a crash in native code would."""
    if seed == 1:
        time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGKILL)
    return {"x": config["x"]}


def _count(db: Path, status: str | None = None) -> int:
    with sqlite3.connect(db) as connection:
        if status is None:
            return connection.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
        query = "SELECT COUNT(*) FROM runs WHERE status = ?"
        return connection.execute(query, (status,)).fetchone()[0]


def test_config_hash_is_canonical():
    assert config_hash({"a": 1, "b": [1, 2]}) == config_hash({"b": [1, 2], "a": 1})
    assert config_hash({"a": 1}) != config_hash({"a": 1.5})


def test_sweep_runs_grid_and_skips_done_runs(tmp_path):
    db = tmp_path / "sweep.sqlite"
    experiment = Experiment("product", product_run, [{"x": 2}, {"x": 3}], seeds=[0, 1, 2])
    report = run_sweep(experiment, db, workers=2, progress=False)
    assert (report.executed, report.skipped, report.failed) == (6, 0, 0)
    with ResultStore(db) as store:
        records = experiment_records(store, experiment)
    assert [(r.config["x"], r.seed) for r in records] == [(x, s) for x in (2, 3) for s in (0, 1, 2)]
    assert [r.result["product"] for r in records] == [0, 2, 4, 0, 3, 6]
    assert all(r.status == "finished" and r.duration_s >= 0 for r in records)
    # Rerun, and with a bigger grid: only the new runs execute.
    again = run_sweep(experiment, db, workers=2, progress=False)
    assert (again.executed, again.skipped) == (0, 6)
    bigger = Experiment("product", product_run, [{"x": 2}, {"x": 3}, {"x": 4}], seeds=[0, 1, 2])
    more = run_sweep(bigger, db, workers=2, progress=False)
    assert (more.executed, more.skipped) == (3, 6)
    assert _count(db) == 9


def test_failed_runs_are_stored_and_the_sweep_goes_on(tmp_path):
    db = tmp_path / "sweep.sqlite"
    experiments = [
        Experiment("flaky", flaky_run, [{"x": 1}, {"x": 2}], seeds=[0, 1, 2]),
        Experiment("diverging", diverging_run, [{"speed": 1e200}], seeds=[0]),
        Experiment("nan", nan_run, [{"x": 0}], seeds=[0]),
    ]
    report = run_sweep(experiments, db, workers=2, progress=False)
    assert (report.executed, report.failed) == (8, 4)
    with ResultStore(db) as store:
        failed = {(r.experiment, r.seed): r for r in store.records(status="failed")}
        assert len(store.records("flaky", status="finished")) == 4
    assert set(failed) == {("flaky", 1), ("diverging", 0), ("nan", 0)} and len(failed) == 3
    assert "seed 1 is cursed" in failed["flaky", 1].error
    assert "PhysicsError" in failed["diverging", 0].error
    assert "not JSON" in failed["nan", 0].error
    assert failed["flaky", 1].result is None
    # Failed runs count as done, unless asked to retry them.
    assert run_sweep(experiments, db, workers=2, progress=False).executed == 0
    retried = run_sweep(experiments[0], db, workers=2, retry_failed=True, progress=False)
    assert (retried.executed, retried.failed) == (2, 2)
    assert _count(db) == 8


def test_dead_worker_stops_the_sweep_and_keeps_finished_rows(tmp_path):
    db = tmp_path / "sweep.sqlite"
    experiment = Experiment("crash", crashing_run, [{"x": 1}], seeds=[0, 1, 2])
    with pytest.raises(RuntimeError, match="worker process died.*resumes"):
        run_sweep(experiment, db, workers=1, progress=False)
    with ResultStore(db) as store:
        assert [(r.seed, r.status) for r in store.records("crash")] == [(0, "finished")]
    # Fresh workers serve the next sweep.
    after = Experiment("after", product_run, [{"x": 2}], seeds=[0, 1])
    assert run_sweep(after, db, workers=1, progress=False).executed == 2


_KILLABLE_SWEEP = """
import sys
sys.path.insert(0, {tests!r})
import test_sweep
from aipol_mj.experiments.sweep import Experiment, run_sweep
experiment = Experiment("killed", test_sweep.product_run,
                        [{{"x": x, "sleep": 0.3}} for x in range(8)], seeds=[0, 1, 2])
run_sweep(experiment, {db!r}, workers=2, progress=False)
"""


def test_killed_sweep_resumes_without_loss_or_duplicates(tmp_path):
    db = tmp_path / "sweep.sqlite"
    code = textwrap.dedent(_KILLABLE_SWEEP.format(tests=str(TESTS_DIR), db=str(db)))
    process = subprocess.Popen([sys.executable, "-c", code], start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and process.poll() is None:
            if db.exists() and _count_or_zero(db) >= 4:
                break
            time.sleep(0.05)
        assert process.poll() is None, "the sweep ended before it could be killed"
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the sweep and its workers, mid-run
        process.wait()
    survived = _count(db)
    assert 4 <= survived < 24
    with ResultStore(db) as store:
        before = {(r.config_hash, r.seed): r.finished for r in store.records("killed")}
    experiment = Experiment(
        "killed", product_run, [{"x": x, "sleep": 0.3} for x in range(8)], seeds=[0, 1, 2]
    )
    report = run_sweep(experiment, db, workers=2, progress=False)
    assert (report.executed, report.skipped) == (24 - survived, survived)
    assert _count(db) == 24
    with ResultStore(db) as store:
        after = {(r.config_hash, r.seed): r for r in store.records("killed")}
    assert all(after[key].finished == finished for key, finished in before.items())
    assert all(r.result["product"] == r.config["x"] * r.seed for r in after.values())


def _count_or_zero(db: Path) -> int:
    try:
        return _count(db)
    except sqlite3.Error:  # not created yet
        return 0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"grid": []}, "grid is empty"),
        ({"grid": [{}]}, "non-empty dict"),
        ({"grid": [{"x": object()}]}, "not JSON"),
        ({"grid": [{"x": float("nan")}]}, "not JSON"),
        ({"grid": [{"x": 1}, {"x": 1}]}, "repeats a config"),
        ({"seeds": []}, "no seeds"),
        ({"seeds": [0, -1]}, "ints >= 0"),
        ({"seeds": [1, 1]}, "seeds repeat"),
        ({"name": ""}, "non-empty string"),
        ({"run": lambda config, seed: {}}, "module-level"),
    ],
)
def test_bad_experiments_are_refused(kwargs, message):
    arguments = {"name": "e", "run": product_run, "grid": [{"x": 1}], "seeds": [0]} | kwargs
    with pytest.raises(ValueError, match=message):
        Experiment(**arguments)


def test_bad_backend_or_database_leaves_stored_rows(tmp_path):
    db = tmp_path / "sweep.sqlite"
    experiment = Experiment("product", product_run, [{"x": 2}], seeds=[0, 1])
    run_sweep(experiment, db, workers=1, progress=False)
    with pytest.raises(ValueError, match="valid: 'local', 'ray'"):
        run_sweep(experiment, db, backend="slurm", progress=False)
    with pytest.raises(ValueError, match="workers"):
        run_sweep(experiment, db, workers=0, progress=False)
    assert _count(db, "finished") == 2
    foreign = tmp_path / "foreign.sqlite"
    with sqlite3.connect(foreign) as connection:
        connection.execute("CREATE TABLE users (name TEXT)")
    with pytest.raises(ValueError, match="something else"):
        run_sweep(experiment, foreign, progress=False)
    with sqlite3.connect(foreign) as connection:
        tables = [row[0] for row in connection.execute("SELECT name FROM sqlite_master")]
    assert tables == ["users"]
    garbage = tmp_path / "garbage.sqlite"
    garbage.write_bytes(b"not a database, " * 512)
    with pytest.raises(ValueError, match="not a readable SQLite database"):
        ResultStore(garbage)
    assert garbage.read_bytes() == b"not a database, " * 512


def test_unwritable_folder_is_a_clear_error(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("in the way")
    with pytest.raises(ValueError, match="Cannot create the folder"):
        ResultStore(blocker / "runs" / "sweep.sqlite")
    assert blocker.read_text() == "in the way"


@pytest.fixture(scope="session")
def ray_cluster():
    """A local 2-CPU Ray cluster, started once for the test session."""
    ray = pytest.importorskip("ray", reason="Ray is not installed: pip install 'aipol_mj[ray]'")
    # Workers import this module's run functions by name.
    pythonpath = os.pathsep.join([str(TESTS_DIR), os.environ.get("PYTHONPATH", "")])
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={"env_vars": {"PYTHONPATH": pythonpath}},
    )
    yield ray
    ray.shutdown()


def test_ray_backend_spreads_runs_and_resumes(ray_cluster, tmp_path):
    db = tmp_path / "sweep.sqlite"
    grid = [{"x": x, "sleep": 0.5} for x in range(3)]
    experiment = Experiment("ray", product_run, grid, seeds=[0, 1])
    report = run_sweep(experiment, db, backend="ray", progress=False)
    assert (report.executed, report.failed) == (6, 0)
    with ResultStore(db) as store:
        records = experiment_records(store, experiment)
    assert [r.result["product"] for r in records] == [x * s for x in range(3) for s in (0, 1)]
    assert len({r.result["pid"] for r in records}) == 2  # both CPUs of the cluster worked
    assert run_sweep(experiment, db, backend="ray", progress=False).skipped == 6
    failing = Experiment("ray-flaky", flaky_run, [{"x": 1}], seeds=[0, 1])
    assert run_sweep(failing, db, backend="ray", progress=False).failed == 1


def test_the_report_counts_one_run_in_the_singular():
    from aipol_mj.experiments.sweep import SweepReport

    assert str(SweepReport(executed=1)).startswith("1 run executed")
    assert str(SweepReport(executed=2, skipped=1)).startswith("2 runs executed")


def test_finished_runs_flatten_a_store_and_write_jsonl_keeps_them(tmp_path):
    import json

    from aipol_mj.experiments.store import finished_runs, write_jsonl

    db = tmp_path / "sweep.sqlite"
    assert finished_runs(db, "flaky") == []  # no store yet: no run, and none made
    assert not db.exists()
    run_sweep(Experiment("flaky", flaky_run, [{"x": 5}], seeds=[0, 1, 2]), db, workers=1,
              progress=False)
    runs = finished_runs(db, "flaky")
    assert sorted((r["seed"], r["x"]) for r in runs) == [(0, 5), (2, 5)]  # seed 1 failed
    path = tmp_path / "deep" / "runs.jsonl"
    write_jsonl(runs, path)
    assert [json.loads(line) for line in path.read_text().splitlines()] == runs
