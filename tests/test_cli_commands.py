"""The user-facing commands: --version, tasks, tour, video --agent, evaluate's table."""

import json

import imageio_ffmpeg
import mediapy
import numpy as np
import pytest

import aipol_mj
from aipol_mj import suite
from aipol_mj.catalog import all_tasks
from aipol_mj.cli import main
from aipol_mj.cli.evaluate import format_summary


def test_version_prints_the_package_version(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"aipol-mj {aipol_mj.__version__}"


def test_tasks_lists_every_task_with_actions_step_and_episode(tmp_path, capsys):
    listing = tmp_path / "tasks.json"
    assert main(["tasks", "--json", str(listing)]) == 0
    out = capsys.readouterr().out
    names = [f"{domain}/{task}" for domain, task, _ in all_tasks()]
    assert len(names) == len(suite.ALL_TASKS) + 1 + len(suite.DM_CONTROL_TASKS)
    for name in names:
        assert name in out
    data = json.loads(listing.read_text())
    assert list(data) == names
    car = data["mountain_car/climb"]
    assert car["action_names"] == ["backward", "neutral", "forward"]
    assert (car["control_timestep"], car["episode_steps"]) == (0.02, 1000)
    assert data["reference/bicycle/balance"]["episode_steps"] == 30_000
    assert data["dm_control/cartpole/swingup"]["actions"] == [[-1.0], [0.0], [1.0]]
    assert "1,000 steps (20 s)" in out


def test_tour_covers_every_task(tmp_path, capsys):
    out = tmp_path / "tour"
    assert main(["tour", "--out", str(out), "--seconds", "0.04"]) == 2  # under a pendulum step
    assert "--seconds must be >= 0.05" in capsys.readouterr().err
    assert not list(out.glob("*.mp4"))  # refused before any rendering
    assert main(["tour", "--out", str(out), "--seconds", "0.05"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary) == [f"{d}/{t}" for d, t, _ in all_tasks()]
    for name, entry in summary.items():
        if name == "reference/bicycle/balance":  # equations: nothing to render
            assert entry["video"] is None and entry["return"] >= 0
        else:
            assert (tmp_path / "tour" / entry["video"].rsplit("/", 1)[-1]).stat().st_size > 0


def test_video_of_a_trained_agent_has_labelled_frames(tmp_path, capsys):
    agent = tmp_path / "car.npz"
    assert main(["train", "mountain_car", "--out", str(agent)]) == 0
    video = tmp_path / "car.mp4"
    common = ["video", "mountain_car", "climb", "--out", str(video), "--seconds", "0.2"]
    assert main([*common, "--agent", str(agent)]) == 0
    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    labelled = mediapy.read_video(video)
    assert labelled.shape[0] == 11  # the reset state and 10 control steps
    plain = tmp_path / "plain.mp4"
    assert main([*common[:4], str(plain), "--seconds", "0.2", "--agent", str(agent),
                 "--no-label"]) == 0
    bare = mediapy.read_video(plain)
    # The label is a dark box with white text in the top-left corner; the rest is the scene.
    corner = (slice(2, 30), slice(2, 120))
    assert np.abs(labelled[0][corner].astype(int) - bare[0][corner]).mean() > 10
    assert np.abs(labelled[0][150:].astype(int) - bare[0][150:]).mean() < 3
    capsys.readouterr()
    assert main(["video", "pendulum", "swingup", "--agent", str(agent), "--out",
                 str(tmp_path / "p.mp4")]) == 2
    assert "fitted for another task" in capsys.readouterr().err


def test_evaluate_shows_the_measures_of_the_task_and_the_return(tmp_path, capsys):
    records = tmp_path / "car.json"
    assert main(["evaluate", "mountain_car", "--runs", "1", "--json", str(records)]) == 0
    out = capsys.readouterr().out
    assert "1 run (one training" in out and "1 runs" not in out
    assert "steps to the goal" in out and "return (sum of rewards)" in out
    assert "steps balanced" not in out and "time to the up-state" not in out
    run = json.loads(records.read_text())["runs"][0]
    assert run["return"] == 1.0 and run["success"]


def test_the_table_of_a_dm_control_task_leads_with_the_return():
    summary = {"runs": 2, "successes": None, "criterion": "return", "diverged": 0,
               "return": {"mean": 900.0, "median": 900.0, "min": 880.0, "max": 920.0},
               "steps": {"mean": 1000.0, "median": 1000.0, "min": 1000.0, "max": 1000.0},
               "steps_balanced": {"mean": 1000.0, "median": 1000.0, "min": 1000.0,
                                  "max": 1000.0}}
    lines = format_summary(summary).splitlines()
    assert not any("successes" in line for line in lines)
    assert lines[1].startswith("return") and "900" in lines[1]
    assert not any("steps balanced" in line for line in lines)


def test_train_help_names_what_the_seed_seeds(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "first run" not in text and "seed of the training" in text


def test_tasks_columns_line_up_and_a_closed_pipe_is_no_error(capsys):
    assert main(["tasks"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if " s " in line]
    starts = {line.index(" s ") for line in rows}  # the control step's unit, one column
    assert len(rows) == len(all_tasks()) and len(starts) == 1

    import subprocess
    import sys

    reader = subprocess.run(
        f"{sys.executable} -m aipol_mj.cli tasks | head -1", shell=True,
        capture_output=True, text=True, timeout=120,
    )
    assert reader.stdout.startswith("task") and "Broken pipe" not in reader.stderr
