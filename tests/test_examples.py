"""The runnable examples of the README."""

import importlib.util
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_users_own_mjcf_task_swings_up_beyond_its_control(capsys):
    example = _load("my_mjcf_task")
    for seed in (0, 1):
        returns = example.main(["--seconds", "5", "--seed", str(seed)])
        out = capsys.readouterr().out
        assert "AIPoL: return" in out and "control, the same planner on a constant U" in out
        # Reward 1 per step of 0.05 s within 0.2 rad of upright: 100 steps in all. The learned
        # U swings the pole up within 2 s and holds it; the constant U does not get it up.
        assert returns["aipol"] >= 60
        assert returns["control"] <= 20


def test_the_readme_links_the_example():
    readme = (EXAMPLES.parent / "README.md").read_text()
    assert "examples/my_mjcf_task.py" in readme


def test_a_stock_dm_control_task_is_trained_without_a_subclass(capsys):
    example = _load("stock_task")
    lines = Path(EXAMPLES / "stock_task.py").read_text().splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("import "))
    last = next(i for i, line in enumerate(lines) if "return returns" in line)
    assert last - first + 1 <= 25 and "class " not in "\n".join(lines[first:last])
    returns = example.main(["--steps", "100", "--seed", "0"])
    out = capsys.readouterr().out
    assert "bounds estimated" in out and "control (constant U)" in out and "chosen:" in out
    assert set(returns) == {"aipol", "control"}
