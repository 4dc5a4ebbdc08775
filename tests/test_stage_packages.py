"""The stage packages from the outside: a light config, dotted names on the command line,
and an agent file written before them (by main's code) that loads and acts as it did."""

import subprocess
import sys
from pathlib import Path

import pytest

from aipol_mj import cli, suite
from aipol_mj.aipol import AIPoL, AIPoLConfig

DATA = Path(__file__).resolve().parent / "data"


def test_importing_the_config_loads_neither_mujoco_nor_dm_control():
    code = ("import sys, aipol_mj.aipol.config; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'mujoco', 'dm_control'}))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == "[]"


def test_set_takes_dotted_names_end_to_end(tmp_path):
    path = tmp_path / "agent.npz"
    argv = ["train", "mountain_car", "--set", "n_cds=2", "--set", "cd_length=40",
            "--set", "planner=sampling", "--set", "planner.segments=12",
            "--set", "u.ranker.C=10", "--out", str(path)]
    assert cli.main(argv) == 0
    config = AIPoL.load(path).config
    assert (config.planner_name, config.planner.segments) == ("sampling", 12)
    assert config.u.ranker.C == 10.0 and config.cd.n_cds == 2 and config.cd.length == 40
    # The same config as the flat names give.
    assert config == AIPoLConfig.for_domain("mountain_car", n_cds=2, cd_length=40,
                                            planner="sampling", u_C=10.0,
                                            planner_options={"segments": 12})


def test_an_unknown_dotted_name_lists_the_valid_ones(tmp_path, capsys):
    argv = ["train", "mountain_car", "--set", "planner.segment=12",
            "--out", str(tmp_path / "agent.npz")]
    assert cli.main(argv) == 2
    error = capsys.readouterr().err
    assert "'planner.segment'" in error and "planner.lookahead" in error
    assert "u.ranker.C" in error and "cd.n_cds" in error
    assert not (tmp_path / "agent.npz").exists()
    with pytest.raises(ValueError, match=r"valid: .*planner\.segments"):
        AIPoLConfig.for_domain("mountain_car", planner="sampling", **{"planner.segment": 12})


# Written by main's code before the stage packages (flat config); the first 20 actions each
# took from the bicycle's reset with random=0, recorded with main's code.
MAIN_FILES = {
    "bicycle_main_pi_u.npz": [4, 4, 2, 4, 4, 4, 4, 4, 2, 2, 3, 2, 4, 4, 2, 0, 4, 4, 2, 4],
    "bicycle_main_pi_q.npz": [2, 1, 3, 0, 0, 2, 2, 1, 3, 0, 0, 0, 0, 0, 0, 2, 2, 1, 3, 3],
}


@pytest.mark.parametrize("name", sorted(MAIN_FILES))
def test_an_agent_file_written_before_the_stage_packages_acts_as_recorded(name):
    env = suite.load("bicycle", "balance", task_kwargs={"random": 0})
    agent = AIPoL.load(DATA / name, env=env)
    assert agent.config.model_free == name.endswith("pi_q.npz")
    time_step, actions = env.reset(), []
    while not time_step.last() and len(actions) < 20:
        actions.append(agent.act(time_step.observation))
        time_step = env.step(agent.actions_[actions[-1]])
    assert actions == MAIN_FILES[name]
