"""``aipol-mj``: bad input exits 2 with a one-line message and no traceback, before any work."""

import json
import math
import signal
import subprocess
import sys
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from _helpers import run_cli
from hypothesis import given
from hypothesis import strategies as st

from aipol_mj import cli
from aipol_mj.aipol import AIPoL


class Reached(Exception):
    """Raised by a stand-in for the command's work: parsing and checks let the value through."""


def _fail(*args, **kwargs):
    raise AssertionError("the command started its work before refusing its input")


def _refused(argv, *words):
    code, err = run_cli(argv)
    assert code == 2, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert ": error: " in last
    for word in words:
        assert word in last
    return last


@pytest.fixture(scope="module")
def agent_file(tmp_path_factory):
    from aipol_mj import suite

    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    agent = AIPoL.for_domain("mountain_car", n_cds=2, cd_length=30).fit(env, seed=0)
    return agent.save(tmp_path_factory.mktemp("agent") / "car.npz")


# Each user error, one by one ---------------------------------------------------------------


@pytest.mark.parametrize("seconds", ["-1", "0", "nan", "inf", "x"])
def test_video_seconds_must_be_positive(tmp_path, seconds):
    out = tmp_path / "v.mp4"
    with mock.patch("aipol_mj.render.episode_frames", _fail):
        _refused(["video", "pendulum", "swingup", "--out", str(out), f"--seconds={seconds}"],
                 "--seconds")
    assert not out.exists()


def test_evaluate_max_steps_must_be_positive():
    with mock.patch.object(cli.evaluate, "iter_trials", _fail):
        _refused(["evaluate", "mountain_car", "--runs", "1", "--max-steps", "0"], "--max-steps")


def test_unwritable_json_is_refused_before_the_runs():
    with mock.patch.object(cli.evaluate, "iter_trials", _fail):
        _refused(["evaluate", "mountain_car", "--runs", "1", "--json", "/proc/x.json"],
                 "/proc/x.json")


def test_unwritable_video_is_refused_before_rendering():
    with mock.patch("aipol_mj.render.episode_frames", _fail):
        _refused(["video", "pendulum", "swingup", "--out", "/proc/v.mp4"], "/proc/v.mp4")


def test_train_out_folder_is_refused_before_training(tmp_path):
    with mock.patch.object(AIPoL, "fit", _fail):
        _refused(["train", "mountain_car", "--out", str(tmp_path)], "is a folder")
    assert not tmp_path.with_name(tmp_path.name + ".npz").exists()


def test_train_out_unwritable_is_refused_before_training():
    with mock.patch.object(AIPoL, "fit", _fail):
        _refused(["train", "mountain_car", "--out", "/proc/agent"], "/proc/agent.npz")


def test_bad_task_kwarg_is_a_message():
    with mock.patch.object(AIPoL, "fit", _fail):
        _refused(["evaluate", "mountain_car", "--runs", "1", "--task-kwarg", "friction=abc"],
                 "friction must lie in [0.0, 0.05]")


def test_set_model_free_is_a_message():
    with mock.patch.object(AIPoL, "fit", _fail):
        _refused(["evaluate", "mountain_car", "--runs", "1", "--set", "model_free=yes"],
                 "--model-free")


def test_agent_that_is_a_renamed_npy(tmp_path):
    path = tmp_path / "agent.npz"
    with path.open("wb") as stream:
        np.save(stream, np.zeros(3))
    last = _refused(["evaluate", "mountain_car", "--runs", "1", "--agent", str(path)],
                    "single .npy array", "never unpickled")
    assert "allow_pickle" not in last


def _edited_agent(source: Path, target: Path, edit) -> Path:
    from aipol_mj.aipol import persistence

    with np.load(source) as data:
        contents = {name: data[name] for name in data.files}
    document = json.loads(contents.pop("metadata").tobytes().decode())
    contents.pop("sha256")
    edit(document)
    encoded = json.dumps(document, sort_keys=True).encode()
    np.savez(target, metadata=np.frombuffer(encoded, np.uint8),
             sha256=np.array(persistence._digest(encoded, contents)), **contents)
    return target


def test_agent_without_config(agent_file, tmp_path):
    path = _edited_agent(agent_file, tmp_path / "a.npz", lambda d: d.pop("config"))
    _refused(["evaluate", "mountain_car", "--runs", "1", "--agent", str(path)], "'config'")


def test_agent_with_an_unknown_ranker_parameter(agent_file, tmp_path):
    def edit(document):
        document["rankers"]["u"]["params"]["bandwidth"] = 1

    path = _edited_agent(agent_file, tmp_path / "a.npz", edit)
    _refused(["evaluate", "mountain_car", "--runs", "1", "--agent", str(path)], "'bandwidth'")


def test_second_sweep_on_a_held_database_names_the_holder(tmp_path):
    import os

    from aipol_mj.experiments.store import SweepLock

    out = tmp_path / "out"
    out.mkdir()
    with SweepLock(out / "results.sqlite"):
        argv = ["reproduce", "--quick", "--experiments", "pendulum_sensitivity",
                "--out", str(out), "--no-videos", "--no-progress"]
        _refused(argv, "in use by another sweep", f"pid {os.getpid()}")


# Every numeric option: refused by argparse, or passed through as given ---------------------------

# (argv before the option, option, kind, where the value arrives: (patch target, reader)).
_NUMERIC = [
    (["video", "pendulum", "swingup", "--out", "{tmp}/v.mp4"], "--seconds", "seconds",
     "aipol_mj.render.record_video", lambda a, k: k["seconds"]),
    (["video", "pendulum", "swingup", "--out", "{tmp}/v.mp4"], "--width", "positive",
     "aipol_mj.render.record_video", lambda a, k: k["width"]),
    (["video", "pendulum", "swingup", "--out", "{tmp}/v.mp4"], "--height", "positive",
     "aipol_mj.render.record_video", lambda a, k: k["height"]),
    (["video", "pendulum", "swingup", "--out", "{tmp}/v.mp4"], "--seed", "seed",
     "aipol_mj.render.named_policy", lambda a, k: k["seed"]),
    (["tour", "--out", "{tmp}"], "--seconds", "seconds",
     "aipol_mj.render.record_video", lambda a, k: k["seconds"]),
    (["tour", "--out", "{tmp}"], "--seed", "seed",
     "aipol_mj.render.named_policy", lambda a, k: a[2]),
    (["reproduce", "--quick", "--out", "{tmp}"], "--workers", "positive",
     "aipol_mj.scripts.reproduce", lambda a, k: k["workers"]),
    (["train", "mountain_car", "--out", "{tmp}/a.npz"], "--seed", "seed",
     "aipol_mj.aipol.AIPoL.fit", lambda a, k: k["seed"]),
    (["evaluate", "mountain_car"], "--runs", "positive",
     "aipol_mj.cli.evaluate.iter_trials", lambda a, k: a[3]),
    (["evaluate", "mountain_car", "--runs", "1"], "--max-steps", "positive",
     "aipol_mj.cli.evaluate.iter_trials", lambda a, k: k["max_steps"]),
    (["evaluate", "mountain_car", "--runs", "1"], "--jobs", "positive",
     "aipol_mj.cli.evaluate.iter_trials", lambda a, k: k["n_jobs"]),
    (["evaluate", "mountain_car", "--runs", "1"], "--seed", "seed",
     "aipol_mj.cli.evaluate.iter_trials", lambda a, k: k["seed"]),
]

_VALUES = st.one_of(
    st.integers(-(2**40), 2**40).map(str),
    st.integers(0, 2**33).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["", "abc", "1e3", "0x10", "5.0", "nan", "-inf", "-0", "1_0", "١"]),
)


def _parse(kind: str, text: str):
    """The value the option should take, or None when it must be refused."""
    if kind == "seconds":
        try:
            value = float(text)
        except ValueError:
            return None
        return value if math.isfinite(value) and value > 0 else None
    try:
        value = int(text)
    except ValueError:
        return None
    low, high = (0, 2**32 - 1) if kind == "seed" else (1, math.inf)
    return value if low <= value <= high else None


@given(case=st.sampled_from(range(len(_NUMERIC))), text=_VALUES)
def test_numeric_options(tmp_path_factory, case, text):
    prefix, option, kind, target, read = _NUMERIC[case]
    tmp = tmp_path_factory.mktemp("cli")
    argv = [part.format(tmp=tmp) for part in prefix] + [f"{option}={text}"]
    expected = _parse(kind, text)
    seen = []

    def reached(*args, **kwargs):
        seen.append(read(args, kwargs))
        raise Reached

    with mock.patch(target, side_effect=reached, autospec=True):
        if expected is None:
            _refused(argv, option)
            assert not seen
        else:
            with pytest.raises(Reached):
                cli.main(argv)
            assert seen == [expected]


@pytest.mark.parametrize("field", ["u_C", "u_gamma", "q_C", "q_gamma", "eta"])
def test_set_true_is_not_a_number(field):
    with mock.patch.object(AIPoL, "fit", _fail):
        _refused(["evaluate", "mountain_car", "--runs", "1", "--set", f"{field}=true"], field)


def test_summary_table_counts_diverged_runs():
    summary = {"runs": 3, "successes": 1, "diverged": 1, "steps": None}
    assert "diverged (failed runs)       1 / 3" in cli.evaluate.format_summary(summary)
    assert "diverged" not in cli.evaluate.format_summary(
        {"runs": 1, "successes": 1, "diverged": 0})


def test_a_task_kwarg_beyond_float_range_is_a_message():
    with mock.patch.object(AIPoL, "fit", _fail):
        _refused(["evaluate", "mountain_car", "--runs", "1", "--task-kwarg",
                  f"friction={10**400}"], "friction must lie in [0.0, 0.05]")


# Lost work and resources: refused before the work, finished work kept ---------------------


def _fake_trial(domain, task, config, seed, task_kwargs, max_steps, *progress):
    """A run's record in no time (the runs' own tests train for real)."""
    return {"seed": seed, "success": True, "steps": 100 + seed}


def test_a_seed_overflow_of_the_last_run_is_refused_before_the_first(tmp_path):
    with mock.patch("aipol_mj.experiments.evaluation._trial", _fail):
        _refused(["evaluate", "mountain_car", "--runs", "2", "--seed", "4294967295"],
                 "4294967296", "at most 4294967294")
    with mock.patch("aipol_mj.experiments.evaluation._trial", _fake_trial):
        assert run_cli(["evaluate", "mountain_car", "--runs", "2", "--seed", "4294967294"])[0] == 0


def test_a_full_json_device_is_refused_before_the_runs():
    with mock.patch("aipol_mj.experiments.evaluation._trial", _fail):
        _refused(["evaluate", "mountain_car", "--runs", "1", "--json", "/dev/full"],
                 "/dev/full", "No space left")


@pytest.mark.parametrize("name", ["myvideo", "myvideo.xyz", "clip.npz"])
def test_a_video_name_without_a_known_format_is_refused_before_rendering(tmp_path, name):
    with mock.patch("aipol_mj.render.episode_frames", _fail):
        _refused(["video", "pendulum", "swingup", "--out", str(tmp_path / name)],
                 ".mp4", ".webm", ".gif")


def test_a_billion_runs_stream_and_an_interrupt_keeps_the_finished(tmp_path):
    calls = []

    def trial(*args):
        calls.append(args[3])
        if len(calls) == 3:
            raise KeyboardInterrupt
        return _fake_trial(*args)

    out = tmp_path / "runs.json"
    with mock.patch("aipol_mj.experiments.evaluation._trial", trial):
        code, err = run_cli(["evaluate", "mountain_car", "--runs", str(10**9), "--json", str(out)])
    assert code == 130 and "wrote the 2 finished runs" in err
    written = json.loads(out.read_text())
    assert [r["seed"] for r in written["runs"]] == [0, 1] and written["interrupted"]
    assert written["summary"]["runs"] == 2


def test_jobs_are_bounded_by_the_runs_and_the_cpus():
    import concurrent.futures

    pools = []

    def pool(workers):
        pools.append(workers)
        return concurrent.futures.ThreadPoolExecutor(workers)

    with mock.patch("aipol_mj.experiments.evaluation._trial", _fake_trial), \
            mock.patch("aipol_mj.experiments.evaluation.local_pool", pool), \
            mock.patch("aipol_mj.experiments.evaluation.available_cpus", lambda: 4):
        assert run_cli(["evaluate", "mountain_car", "--runs", "1", "--jobs", "16"])[0] == 0
        assert pools == []  # one run: no process started
        assert run_cli(["evaluate", "mountain_car", "--runs", "3", "--jobs", "16"])[0] == 0
        assert run_cli(["evaluate", "mountain_car", "--runs", "30", "--jobs", "16"])[0] == 0
    assert pools == [3, 4]


_TERMINATED = """
import sys, time
from aipol_mj import cli
from aipol_mj.experiments import evaluation
def trial(domain, task, config, seed, task_kwargs, max_steps, *progress):
    if seed == 2:
        print("two finished", flush=True)
        time.sleep(60)
    return {"seed": seed, "success": True, "steps": 100 + seed}
evaluation._trial = trial
sys.exit(cli.main(["evaluate", "mountain_car", "--runs", "5", "--json", sys.argv[1]]))
"""


def test_sigterm_during_evaluate_writes_the_finished_runs(tmp_path):
    # (Ctrl-C: test_a_billion_runs_stream_and_an_interrupt_keeps_the_finished.)
    out = tmp_path / "runs.json"
    process = subprocess.Popen([sys.executable, "-c", _TERMINATED, str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() == "two finished"
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=60) == 143
    written = json.loads(out.read_text())
    assert [r["seed"] for r in written["runs"]] == [0, 1] and written["interrupted"]
