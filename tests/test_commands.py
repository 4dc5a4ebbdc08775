"""The ``aipol-mj train`` and ``aipol-mj evaluate`` commands."""

import json

from aipol_mj.cli import main


def test_train_then_evaluate_the_saved_agent(tmp_path, capsys):
    agent = tmp_path / "car.npz"
    assert main(["train", "mountain_car", "--seed", "1", "--out", str(agent)]) == 0
    assert agent.is_file() and "wrote" in capsys.readouterr().out
    records = tmp_path / "eval.json"
    code = main(["evaluate", "mountain_car", "--agent", str(agent), "--runs", "2",
                 "--json", str(records)])
    assert code == 0
    out = capsys.readouterr().out
    assert "successes                    2 / 2" in out and "steps to the goal" in out
    result = json.loads(records.read_text())
    assert [run["seed"] for run in result["runs"]] == [0, 1]
    assert all(run["success"] and run["steps"] < 250 for run in result["runs"])
    assert result["summary"]["successes"] == 2


def test_evaluate_runs_trainings_with_overrides(tmp_path, capsys):
    records = tmp_path / "runs.json"
    code = main(["evaluate", "pendulum", "--runs", "1", "--set", "cd_length=400",
                 "--task-kwarg", "time_limit=2.0", "--json", str(records)])
    assert code == 0
    run = json.loads(records.read_text())["runs"][0]
    assert run["steps"] == 40 and run["train_seconds"] > 0


def test_bad_arguments_are_reported(tmp_path, capsys):
    assert main(["train", "mountain_car", "--set", "u_gamma=-1", "--out", str(tmp_path / "a")]) == 2
    assert "u_gamma must be a finite number > 0" in capsys.readouterr().err
    assert main(["evaluate", "cartpole", "--runs", "1"]) == 2
    assert "Unknown domain 'cartpole'" in capsys.readouterr().err
    agent = tmp_path / "car.npz"
    main(["train", "mountain_car", "--out", str(agent)])
    assert main(["evaluate", "pendulum", "--agent", str(agent), "--runs", "1"]) == 2
    assert "fitted for another task" in capsys.readouterr().err
