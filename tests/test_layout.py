"""The package's layering promises: a cheap ranker import, one meaning of "neutral"."""

import subprocess
import sys

import numpy as np
import pytest

from aipol_mj import render, suite
from aipol_mj.aipol.cd.counterdemo import make_controller
from aipol_mj.suite.environment import neutral_action


def _python(code: str) -> str:
    """The stdout of ``code`` run by a fresh interpreter."""
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    return result.stdout.strip()


def test_importing_the_ranker_loads_no_physics_or_gymnasium():
    code = (
        "import sys, aipol_mj.ranking\n"
        "heavy = sorted({m.split('.')[0] for m in sys.modules} & "
        "{'mujoco', 'dm_control', 'gymnasium', 'dm_env'})\n"
        "print(','.join(heavy))"
    )
    assert _python(code) == ""


def test_gymnasium_ids_registered_through_the_module_prefix():
    code = (
        "import gymnasium\n"
        "env = gymnasium.make('aipol_mj:aipol_mj/Pendulum-v0')\n"
        "print(env.unwrapped.spec.id)"
    )
    assert _python(code) == "aipol_mj/Pendulum-v0"


@pytest.mark.parametrize("domain, task", suite.ALL_TASKS)
def test_neutral_is_the_all_zero_action_everywhere(domain, task):
    env = suite.load(domain, task, task_kwargs={"random": 0})
    actions = env.task.actions
    index = neutral_action(actions)
    assert np.all(actions[index] == 0.0)
    # The renderer's 'neutral' policy and the CDs' neutral controller take that same row.
    time_step = env.reset()
    np.testing.assert_array_equal(render.named_policy(env, "neutral")(time_step), actions[index])
    assert make_controller("neutral", actions, np.random.default_rng(0))() == index


def test_the_bicycle_neutral_action_does_not_lean():
    env = suite.load("bicycle", "balance", task_kwargs={"random": 0})
    names = list(env.task.ACTION_NAMES)
    assert names[neutral_action(env.task.actions)] != "lean_left"
    assert names[len(names) // 2] == "lean_left"  # the middle row, which 'neutral' once took


def test_gymnasium_ids_registered_when_gymnasium_comes_after_the_package():
    code = (
        "import aipol_mj, sys\n"
        "assert 'gymnasium' not in sys.modules\n"
        "import gymnasium\n"
        "env = gymnasium.make('aipol_mj/MountainCar-v0')\n"
        "print(env.unwrapped.spec.id)"
    )
    assert _python(code) == "aipol_mj/MountainCar-v0"
