"""The tutorial notebook (examples/tutorial.ipynb) runs top to bottom and shows what it says.

The notebook is executed once per test session by nbclient, in examples/ as a reader would,
with off-screen rendering; each test then reads the results the notebook printed or displayed.
"""

from __future__ import annotations

import re
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NOTEBOOK = EXAMPLES / "tutorial.ipynb"


def _code_cells(notebook) -> list:
    return [cell for cell in notebook.cells if cell.cell_type == "code"]


@pytest.fixture(scope="module")
def printed() -> dict[str, object]:
    """The executed notebook's stdout (one string) and its display outputs' MIME bundles."""
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("MUJOCO_GL", "egl")  # the kernel inherits it
        # A cell that raises fails the test here (nbclient's CellExecutionError).
        NotebookClient(
            notebook, timeout=240, kernel_name="python3",
            resources={"metadata": {"path": str(EXAMPLES)}},
        ).execute()
    outputs = [output for cell in _code_cells(notebook) for output in cell.outputs]
    errors = [output for output in outputs if output.output_type == "error"]
    assert not errors, errors
    text = "".join(
        output.text for output in outputs
        if output.output_type == "stream" and output.name == "stdout"
    )
    displays = [output.data for output in outputs if output.output_type == "display_data"]
    return {"text": text, "displays": displays}


def _number(pattern: str, text: str) -> float:
    match = re.search(pattern, text)
    assert match, f"{pattern!r} not in the notebook's output:\n{text}"
    return float(match.group(1))


def test_the_committed_notebook_has_no_outputs_and_the_python3_kernel():
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(notebook)
    assert notebook.metadata.kernelspec.name == "python3"
    for cell in _code_cells(notebook):
        assert cell.outputs == [] and cell.execution_count is None, cell.source[:80]


def test_the_tutorial_loads_the_car_and_trains_on_one_cd(printed):
    text = printed["text"]
    assert "position: shape (1,)" in text and "velocity: shape (1,)" in text
    assert "[-1.0, 0.0, 1.0]" in text
    assert _number(r"(\d+) CD of 1000 states", text) == 1


def test_the_tutorials_agent_reaches_the_goal_and_the_constant_u_does_not(printed):
    text = printed["text"]
    # The README measures 181 steps on average at friction 0.01; the bang-bang optimum ~170.
    steps = _number(r"AIPoL: goal reached after (\d+) steps", text)
    assert 150 <= steps <= 300
    assert "constant U: goal not reached after 1000 steps" in text


def test_the_tutorials_u_ranks_the_cd_in_time_order_and_is_plotted(printed):
    assert _number(r"Kendall tau = ([0-9.]+)", printed["text"]) >= 0.9
    assert any("image/png" in data for data in printed["displays"])


def test_the_tutorial_shows_a_video_of_the_goal_reached(printed):
    text = printed["text"]
    assert re.search(r"\d+ frames of 240 x 180; at the end: goal reached", text), text
    videos = [data["text/html"] for data in printed["displays"] if "text/html" in data]
    assert any("<video" in html and "data:video/mp4;base64," in html for html in videos)


def test_the_tutorials_own_task_swings_up_beyond_its_control(printed):
    text = printed["text"]
    # 100 steps of 0.05 s, reward 1 within 0.2 rad of upright (as tests/test_examples.py).
    assert _number(r"AIPoL on my_pole/swingup: return (\d+) of 100 steps", text) >= 60
    assert _number(r"constant U on my_pole/swingup: return (\d+)", text) <= 20
    # The README measures 996.0 +- 0.6 over seeds 0-9.
    cartpole = _number(r"dm_control/cartpole balance: return ([0-9.]+) of 1000 steps", text)
    assert cartpole >= 990


def test_the_readme_links_the_tutorial():
    readme = (EXAMPLES.parent / "README.md").read_text()
    assert "examples/tutorial.ipynb" in readme
