"""The agents/ scripts end on Ctrl-C and SIGTERM as aipol-mj does: one line, status 130 or 143."""

import ast
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from aipol_mj.experiments.scripts import run_script

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / "agents").glob("*.py"))


def test_run_script_turns_ctrl_c_into_130_and_one_line(capsys):
    def main():
        raise KeyboardInterrupt

    assert run_script(main, name="demo.py") == 130
    assert capsys.readouterr().err == "demo.py: interrupted\n"


def test_run_script_turns_sigterm_into_143_and_restores_the_handler(capsys):
    before = signal.getsignal(signal.SIGTERM)
    reached = []

    def main():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises before this ends
        reached.append(True)

    assert run_script(main, name="demo.py") == 143
    assert capsys.readouterr().err == "demo.py: terminated\n"
    assert not reached and signal.getsignal(signal.SIGTERM) is before


def test_run_script_passes_the_status_through():
    assert run_script(lambda: 2) == 2 and run_script(lambda: None) == 0


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_every_script_runs_its_main_through_run_script(script):
    tree = ast.parse(script.read_text())
    guards = [node for node in tree.body if isinstance(node, ast.If)
              and "__main__" in ast.unparse(node.test)]
    assert len(guards) == 1
    assert ast.unparse(guards[0].body[0]) == "sys.exit(run_script(main))"


def _interrupt(args, marker: str, signum: int) -> tuple[int, str]:
    """Runs an agents/ script, sends ``signum`` once ``marker`` shows on its stdout or stderr
    (its work has begun), and returns its exit status and stderr."""
    process = subprocess.Popen(
        [sys.executable, *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        env={**os.environ, "MUJOCO_GL": "egl"},
    )
    seen = {"stdout": b"", "stderr": b""}
    started = threading.Event()

    def read(name):
        stream = getattr(process, name)
        while chunk := os.read(stream.fileno(), 4096):  # tqdm ends its lines with \r
            seen[name] += chunk
            if marker.encode() in seen[name]:
                started.set()

    readers = [threading.Thread(target=read, args=(n,), daemon=True) for n in seen]
    for reader in readers:
        reader.start()
    try:
        assert started.wait(120), seen
        process.send_signal(signum)
        status = process.wait(60)
    finally:
        process.kill()
    for reader in readers:
        reader.join(10)
    return status, seen["stderr"].decode()


@pytest.mark.parametrize("signum, status, word", [
    (signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated"),
])
def test_a_script_stopped_in_its_work_exits_with_one_line(signum, status, word):
    code, stderr = _interrupt(
        ["agents/dm_control_tasks.py", "--runs", "1", "--tasks", "dm_control/pendulum:swingup"],
        "task", signum,
    )
    assert code == status
    assert stderr == f"dm_control_tasks.py: {word}\n"


def test_a_sweep_script_interrupted_exits_130_without_a_traceback(tmp_path):
    code, stderr = _interrupt(
        ["agents/mountain_car_maps.py", "--quick", "--out", str(tmp_path / "maps")], "runs",
        signal.SIGINT,
    )
    assert code == 130
    assert "Traceback" not in stderr
    assert stderr.splitlines()[-1].endswith("mountain_car_maps.py: interrupted")


def test_the_screens_read_seeds_and_ranges():
    from aipol_mj.scripts import parse_seeds

    assert parse_seeds("0-3,1000-1001,7") == [0, 1, 2, 3, 1000, 1001, 7]
    assert parse_seeds("5") == [5] and parse_seeds("2000-2009") == list(range(2000, 2010))


def test_the_rider_screen_stores_its_runs_and_appends_them_to_the_jsonl_once(tmp_path):
    import json

    store, jsonl = tmp_path / "rider.sqlite", tmp_path / "runs.jsonl"
    jsonl.write_text('{"variant": "an_older_run", "seed": 0}\n')
    common = [sys.executable, "agents/rider_screen.py"]
    for _ in range(2):  # the second sweep finds both runs done, the second export adds none
        subprocess.run([*common, "run", "--variants", "random_rider", "--seeds", "0-1",
                        "--steps", "20", "--store", str(store)], cwd=ROOT, check=True,
                       capture_output=True, env={**os.environ, "MUJOCO_GL": "egl"})
        subprocess.run([*common, "export", "--store", str(store), "--jsonl", str(jsonl)],
                       cwd=ROOT, check=True, capture_output=True)
    lines = [json.loads(line) for line in jsonl.read_text().splitlines()]
    assert lines[0] == {"variant": "an_older_run", "seed": 0} and len(lines) == 3
    for seed, record in enumerate(lines[1:]):
        assert record["seed"] == seed and record["where"] == "mujoco+rider"
        assert record["budget"] == 20 and record["variant"] == "random_rider"
        assert 0 < record["steps_balanced"] <= 20
        assert record["success"] == (record["steps_balanced"] == 20)
