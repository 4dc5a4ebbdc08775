"""One sweep at a time per SQLite file, and no worker outlives a killed sweep."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from aipol_mj.experiments.store import SweepLock
from aipol_mj.experiments.sweep import (
    DatabaseBusyError,
    Experiment,
    ResultStore,
    run_sweep,
)

_TESTS = str(Path(__file__).parent)


def slow_run(config: dict, seed: int) -> dict:
    """Writes this worker's pid into ``config['pids']``, then works for ``config['sleep']``."""
    with open(config["pids"], "a") as stream:
        stream.write(f"{os.getpid()}\n")
    time.sleep(config["sleep"])
    return {"seed": seed}


def quick_run(config: dict, seed: int) -> dict:
    return {"y": config["x"] * seed}


_SWEEP = """
import sys
sys.path.insert(0, {tests!r})
import test_sweep_errors as t
from aipol_mj.experiments.sweep import Experiment, run_sweep
experiment = Experiment("slow", t.slow_run, [{{"pids": {pids!r}, "sleep": 60}}], seeds=[0, 1])
run_sweep(experiment, {db!r}, workers=2, progress=False)
"""


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(") ")[-1][0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"  # a zombie has ended; only its exit status is left


def _start_sweep(tmp_path: Path) -> tuple[subprocess.Popen, Path, Path]:
    db, pids = tmp_path / "sweep.sqlite", tmp_path / "pids"
    code = textwrap.dedent(_SWEEP.format(tests=_TESTS, pids=str(pids), db=str(db)))
    process = subprocess.Popen([sys.executable, "-c", code], start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if pids.exists() and len(pids.read_text().split()) == 2:
            return process, db, pids
        assert process.poll() is None, "the sweep ended before its workers started"
        time.sleep(0.1)
    os.killpg(process.pid, signal.SIGKILL)
    pytest.fail("the workers did not start in 120 s")


def test_a_second_sweep_on_a_held_file_stops_naming_the_holder(tmp_path):
    process, db, _ = _start_sweep(tmp_path)
    try:
        other = Experiment("quick", quick_run, [{"x": 2}], seeds=[0, 1])
        with pytest.raises(DatabaseBusyError, match=f"in use by another sweep .*pid {process.pid}"):
            run_sweep(other, db, workers=1, progress=False)
        with ResultStore(db) as store:  # reading needs no lock
            assert store.records() == []
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    # The kernel dropped the killed holder's lock: a rerun goes ahead.
    other = Experiment("quick", quick_run, [{"x": 2}], seeds=[0, 1])
    assert run_sweep(other, db, workers=1, progress=False).executed == 2


def test_workers_of_a_killed_sweep_stop_within_seconds(tmp_path):
    process, _, pids = _start_sweep(tmp_path)
    workers = [int(pid) for pid in pids.read_text().split()]
    assert all(_alive(pid) for pid in workers)
    os.kill(process.pid, signal.SIGKILL)  # the parent only, as an OOM killer would
    process.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_alive(pid) for pid in workers):
        time.sleep(0.1)
    alive = [pid for pid in workers if _alive(pid)]
    for pid in alive:
        os.kill(pid, signal.SIGKILL)
    assert not alive, f"workers {alive} outlived their sweep by 10 s"


def test_a_held_lock_refuses_the_sweep_and_runs_nothing(tmp_path):
    db = tmp_path / "sweep.sqlite"
    experiment = Experiment("quick", quick_run, [{"x": 3}], seeds=[0])
    with SweepLock(db):
        with pytest.raises(DatabaseBusyError, match=f"pid {os.getpid()}"):
            run_sweep(experiment, db, workers=1, progress=False)
    with ResultStore(db) as store:
        assert store.records() == []
    assert run_sweep(experiment, db, workers=1, progress=False).executed == 1
    # The lock is released after a sweep, so sweeps one after another share the file.
    assert run_sweep(experiment, db, workers=1, progress=False).skipped == 1


def test_a_planted_symlink_lock_is_refused_and_its_target_kept(tmp_path):
    victim, db = tmp_path / "victim", tmp_path / "sweep.sqlite"
    victim.write_text("precious\n")
    Path(f"{db}.lock").symlink_to(victim)
    experiment = Experiment("quick", quick_run, [{"x": 3}], seeds=[0])
    with pytest.raises(ValueError, match="is a symbolic link"):
        run_sweep(experiment, db, workers=1, progress=False)
    assert victim.read_text() == "precious\n"
    Path(f"{db}.lock").unlink()
    os.link(victim, f"{db}.lock")  # a hard link would be truncated as well
    with pytest.raises(ValueError, match="is a hard link"):
        run_sweep(experiment, db, workers=1, progress=False)
    assert victim.read_text() == "precious\n"


def test_the_lock_file_is_removed_when_the_sweep_ends(tmp_path):
    db = tmp_path / "sweep.sqlite"
    experiment = Experiment("quick", quick_run, [{"x": 3}], seeds=[0])
    assert run_sweep(experiment, db, workers=1, progress=False).executed == 1
    assert not Path(f"{db}.lock").exists()
    with SweepLock(db):
        assert Path(f"{db}.lock").read_text().startswith(f"pid {os.getpid()} on ")
    assert not Path(f"{db}.lock").exists()


def test_fifty_first_openers_at_once_share_one_schema(tmp_path):
    import threading

    for attempt in range(3):
        db = tmp_path / f"fresh-{attempt}.sqlite"
        barrier, errors = threading.Barrier(50), []

        def open_store(db=db, barrier=barrier, errors=errors) -> None:
            barrier.wait()
            try:
                ResultStore(db).close()
            except Exception as error:  # noqa: BLE001 - every failure is reported below
                errors.append(error)

        threads = [threading.Thread(target=open_store) for _ in range(50)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        assert not errors, errors[:3]
        with ResultStore(db) as store:
            assert store.records() == []


def _database_with_one_row(tmp_path: Path) -> Path:
    db = tmp_path / "sweep.sqlite"
    run_sweep(Experiment("quick", quick_run, [{"x": 3}], seeds=[5]), db, workers=1,
              progress=False)
    return db


@pytest.mark.parametrize(
    "edit, words",
    [
        ("UPDATE runs SET result_json = '{\"y\": 1' ", "is corrupt"),
        ("UPDATE runs SET seed = 'not-a-seed'", "seed 'not-a-seed'"),
        ("UPDATE runs SET config_json = '[1, 2'", "is corrupt"),
        ("UPDATE runs SET result_json = '[1]'", "without a JSON object"),
    ],
)
def test_bad_rows_name_the_database_and_the_row(tmp_path, edit, words):
    import sqlite3

    db = _database_with_one_row(tmp_path)
    with sqlite3.connect(db) as connection:
        connection.execute(edit)
    with ResultStore(db) as store, pytest.raises(ValueError) as caught:
        store.records()
        store.done_keys("quick")
    message = str(caught.value)
    assert str(db) in message and "'quick'" in message and words in message


def test_a_result_lacking_a_field_names_the_database_and_the_row(tmp_path):
    import sqlite3

    db = _database_with_one_row(tmp_path)
    with sqlite3.connect(db) as connection:
        connection.execute("UPDATE runs SET result_json = '{}'")
    with ResultStore(db) as store:
        (record,) = store.records()
    with pytest.raises(ValueError, match=f"{db}: the row .*seed 5.* has no 'y'"):
        record.result["y"]


def test_a_runs_table_of_another_schema_is_refused(tmp_path):
    import sqlite3

    db = _database_with_one_row(tmp_path)
    with sqlite3.connect(db) as connection:
        connection.execute("DROP TABLE runs")
        connection.execute("CREATE TABLE runs (experiment TEXT, seed INTEGER)")
    with pytest.raises(ValueError, match=f"{db}: its runs table has the columns"):
        ResultStore(db)


def test_workers_are_bounded_by_the_runs_and_the_cpus(tmp_path, monkeypatch):
    from aipol_mj.experiments import sweep

    experiment = Experiment("quick", quick_run, [{"x": 3}], seeds=[0])
    report = run_sweep(experiment, tmp_path / "a.sqlite", workers=16, progress=False)
    assert report.executed == 1 and report.workers == 1  # one run: one process
    monkeypatch.setattr(sweep, "available_cpus", lambda: 1)
    experiment = Experiment("quick", quick_run, [{"x": 3}], seeds=[0, 1, 2])
    report = run_sweep(experiment, tmp_path / "b.sqlite", workers=16, progress=False)
    assert report.executed == 3 and report.workers == 1
