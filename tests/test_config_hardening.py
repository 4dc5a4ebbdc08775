"""One validation path for every config dict, read-only configs, and
one memory estimate that covers every field that scales it, checked before any work."""

import copy
import dataclasses
import json
import math
import pickle

import numpy as np
import pytest
from _helpers import run_cli

from aipol_mj import suite
from aipol_mj.aipol import AIPoL, AIPoLConfig
from aipol_mj.aipol import agent as agent_module
from aipol_mj.aipol import memory as memory_module
from aipol_mj.aipol.recipes.dm_control_defaults import DM_CONTROL_DEFAULTS
from aipol_mj.baselines.sarsa import SarsaConfig
from aipol_mj.baselines.tile_coding import TileCoder

_SAMPLING = dict(planner="sampling")


def _no_work(*args, **kwargs):
    raise AssertionError("the agent started its work before refusing its config")


@pytest.fixture
def small_machine(monkeypatch):
    """A machine of 8 GiB, and training that fails if it starts."""
    monkeypatch.setattr(memory_module, "memory_limit", lambda: 8 << 30)
    monkeypatch.setattr(agent_module.cd_stage, "generate", _no_work)


# Item 3, and the stage-packages issue: nothing outside a config changes it -------------------


def test_the_callers_dict_cannot_change_a_frozen_config():
    options = {"sequences": 4}
    config = AIPoLConfig.from_flat(planner="sampling", planner_options=options)
    options["to_region"] = True
    assert not config.planner.to_region
    assert config.planner.sequences == 4
    # What it saves reads back: to_region=True with near_goal=None would be refused.
    assert AIPoLConfig.from_saved(json.loads(json.dumps(config.to_dict()))) == config


def test_a_config_cannot_be_changed_after_construction():
    config = AIPoLConfig.from_flat(planner="sampling", planner_options={"sequences": 4},
                         near_goal={"n_cds": 2})
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.planner.sequences = 1
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.near_goal.config.cd.n_cds = 3
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.planner = None
    # to_dict gives plain dicts, which the caller may change without effect.
    values = config.to_dict()
    assert type(values["planner"]) is dict and type(values["near_goal"]) is dict
    values["planner"]["sequences"] = 9
    assert config.planner.sequences == 4


def test_a_config_stays_hashable_picklable_and_copyable():
    config = AIPoLConfig.for_domain("dm_control/cartpole", task="swingup")
    again = AIPoLConfig.from_dict(config.to_dict())
    assert again == config and hash(again) == hash(config)
    assert pickle.loads(pickle.dumps(config)) == config  # the runs' worker processes
    assert copy.deepcopy(config) == config
    fewer = dataclasses.replace(config, cd=dataclasses.replace(config.cd, n_cds=3))
    assert fewer.near_goal == config.near_goal and fewer.cd.n_cds == 3
    assert config.to_flat()["planner_options"] == {"segments": 12}  # the dict it was given


# Item 4: numpy scalars ------------------------------------------------------------------------


def test_numpy_scalars_become_python_ones_and_to_dict_is_json():
    config = AIPoLConfig.for_domain(
        "mountain_car", cd_length=np.int64(50), u_C=np.float32(2.0), cd_mirror=np.bool_(True),
        planner="sampling", planner_options={"sequences": np.int64(4)},
    )
    assert type(config.cd.length) is int and config.cd.length == 50
    assert type(config.u.ranker.C) is float and type(config.cd.mirror) is bool
    assert type(config.planner.sequences) is int
    text = json.dumps(config.to_dict())
    assert AIPoLConfig.from_dict(json.loads(text)) == config
    assert AIPoLConfig.from_dict(json.loads(text)).to_dict() == config.to_dict()


def test_numpy_scalars_inside_near_goal_are_plain_too():
    config = AIPoLConfig.from_flat(near_goal={"n_cds": np.int64(2), "u_C": np.float64(0.5)})
    near = config.near_goal.config
    assert [type(v) for v in (near.cd.n_cds, near.u.ranker.C)] == [int, float]
    json.dumps(config.to_dict())


# Item 6: the module's defaults ----------------------------------------------------------------


def test_a_config_cannot_change_the_module_defaults():
    config = AIPoLConfig.for_domain("dm_control/cartpole", task="swingup")
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.planner.segments = 2
    with pytest.raises(TypeError):
        DM_CONTROL_DEFAULTS[("cartpole", "swingup")]["planner_options"]["segments"] = 2
    later = AIPoLConfig.for_domain("dm_control/cartpole", task="swingup")
    assert later.planner.segments == 12


# Items 7, 8, 27 and the stage-packages issue: near_goal is checked as any config --------------


@pytest.mark.parametrize(
    "near_goal, message",
    [
        ({"q_C": -1.0}, "near_goal: q_C must be a finite number > 0"),
        ({"q_C": 3.0}, r"near_goal: .*q_C=3.0 with model_free=False"),
        ({"near_goal_steps": -5}, "near_goal: near_goal_steps must be an integer >= 0"),
        ({"u_gamma": "abc", "u_features": "quadratic"}, "near_goal: u_gamma must be a finite"),
        ({"u_gamma": 2.0, "u_features": "quadratic"}, r"u_gamma=2.0 with u_features"),
        ({"lookahead": 2, "tail_top": 3}, r"near_goal: .*tail_top=3 with tail=0"),
        ({"tail_top": 5}, r"near_goal: .*tail_top=5 with tail=0"),
    ],
)
def test_near_goal_is_validated_as_a_top_level_config(near_goal, message):
    with pytest.raises(ValueError, match=message):
        AIPoLConfig.from_flat(near_goal=near_goal)
    top = {k: v for k, v in near_goal.items()}
    with pytest.raises(ValueError):  # the top-level config refuses each of them too
        AIPoLConfig.from_flat(**top)


def test_a_near_goal_that_is_valid_keeps_every_value():
    config = AIPoLConfig.from_flat(near_goal={"lookahead": 2, "tail": 5, "tail_top": 3})
    assert config.near_goal_config().planner.tail_top == 3


def test_a_field_two_rules_ignore_is_dropped_once_from_a_record():
    # tail_top is ignored both for tail=0 and for lookahead=1: named twice, deleted once.
    config = AIPoLConfig.from_record({"tail_top": 5, "tail": 3, "lookahead": 2},
                                     tail=0, lookahead=1)
    assert config.planner.tail_top == 0


def test_the_cli_refuses_a_bad_near_goal_in_one_line(tmp_path, small_machine):
    out = tmp_path / "a.npz"
    code, err = run_cli(["train", "mountain_car", "--set", 'near_goal={"tail_top": 5}',
                      "--out", str(out)])
    assert code == 2 and "tail_top=5 with tail=0" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


# from_dict is strict; only agent files are migrated ------------------------------------------


def test_from_dict_is_as_strict_as_the_constructor():
    with pytest.raises(ValueError, match="q_C=3.0 with model_free=False"):
        AIPoLConfig.from_dict({"q_C": 3.0})
    with pytest.raises(ValueError, match="tail=10 with model_free=True"):
        AIPoLConfig.from_dict({"model_free": True, "tail": 10})


def test_an_agent_files_config_is_read_as_it_acted():
    # Written before q_tail: one tail for both kinds, the ignored fields left at defaults.
    free = AIPoLConfig.from_saved({"model_free": True, "tail": 10, "q_gamma": 0.03})
    assert (free.q.tail, free.planner, free.q.ranker.gamma) == (10, None, 0.03)
    # A near_goal written by 7bfa6f4 held fields its agent ignored: read as it acted.
    near = AIPoLConfig.from_saved({**AIPoLConfig.from_flat().to_flat(),
                                   "near_goal": {"lookahead": 2, "tail_top": 3, "n_cds": 2}})
    assert near.near_goal.config == AIPoLConfig.from_flat(lookahead=2, n_cds=2)
    # A current file is read exactly.
    config = AIPoLConfig.for_domain("dm_control/cartpole", task="swingup")
    assert AIPoLConfig.from_saved(config.to_dict()) == config
    with pytest.raises(ValueError, match="q_C must be a finite number > 0"):
        AIPoLConfig.from_saved({**AIPoLConfig.from_flat().to_flat(), "q_C": -1.0})


# Item 9, and the stage-packages issue: options the planner would ignore -----------------------


@pytest.mark.parametrize("options", [{"method": "sampling", "iterations": 5}, {"iterations": 5}])
def test_iterations_beside_the_sampling_method_is_refused(options):
    with pytest.raises(ValueError, match="iterations=5 with method='sampling'"):
        AIPoLConfig.from_flat(planner="sampling", planner_options=options)
    cem = AIPoLConfig.from_flat(planner="sampling", planner_options={**options, "method": "cem"})
    assert cem.planner.iterations == 5


# tail_top beyond |A|^(lookahead - 1), refused before any work ----------------------------------


def test_tail_top_beyond_the_continuations_is_refused_before_work(monkeypatch):
    monkeypatch.setattr(agent_module.cd_stage, "generate", _no_work)
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    config = AIPoLConfig.from_flat(lookahead=2, tail=3, tail_top=100)  # 3 actions: 3 continuations
    with pytest.raises(ValueError, match=r"tail_top must lie in \[0, 3\] on this task"):
        AIPoL(config).fit(env)
    near = AIPoLConfig.from_flat(near_goal={"lookahead": 2, "tail": 3, "tail_top": 4})
    with pytest.raises(ValueError, match=r"near_goal tail_top must lie in \[0, 3\]"):
        AIPoL(near).fit(env)


# Items 21, 22, 23: one memory estimate over every field that scales it ------------------------


@pytest.mark.parametrize(
    "overrides, field",
    [
        (["--set", "hold=1000000000"], "hold=1000000000"),
        (["--set", "tail=1000000000"], "tail=1000000000"),
        (["--set", "planner=sampling", "--set", 'planner_options={"sequences": 1000000000}'],
         "sequences=1000000000"),
        (["--model-free", "--set", "q_transitions=1000000000"], "q.transitions=1000000000"),
    ],
)
def test_train_refuses_what_memory_cannot_hold_before_work(tmp_path, small_machine, overrides,
                                                           field):
    out = tmp_path / "agent.npz"
    code, err = run_cli(["train", "mountain_car", *overrides, "--out", str(out)])
    assert code == 2, err
    assert "needs about" in err and "more than this machine's 8 GiB" in err and field in err
    assert "Traceback" not in err and not out.exists()


def _part(config, what, *sizes):
    """Bytes of the part of ``config``'s estimate whose name holds ``what``."""
    return sum(size for name, _, size in config.memory_parts(*sizes) if what in name)


def test_the_estimate_scales_with_every_field():
    sizes = (2, 3, 0, 4)  # the mountain car's: obs_dim, actions, noise_dim, sub_steps
    branches = _part(AIPoLConfig.from_flat(), "branches", *sizes)
    assert _part(AIPoLConfig.from_flat(hold=1000), "branches", *sizes) == 1000 * branches
    assert _part(AIPoLConfig.from_flat(tail=999), "branches", *sizes) == 1000 * branches
    assert _part(AIPoLConfig.from_flat(lookahead=2), "branches", *sizes) == 6 * branches
    sampling = AIPoLConfig.from_flat(planner="sampling", planner_options={"sequences": 10**6})
    assert _part(sampling, "branches", *sizes) > 10**6 * 48 * 8
    traces = _part(AIPoLConfig.from_flat(model_free=True), "traces", *sizes)
    many = _part(AIPoLConfig.from_flat(model_free=True, q_transitions=3 * 10**6), "traces", *sizes)
    assert many > 900 * traces
    # An episode is cut to the transitions asked for: 10^8 steps cost what 3,000 do.
    long = _part(AIPoLConfig.from_flat(model_free=True, q_episode_length=10**8), "traces", *sizes)
    assert traces / 2 < long < 2 * traces
    assert (_part(AIPoLConfig.from_flat(noise_samples=100), "noise", 2, 3, 1)
            == 10 * _part(AIPoLConfig.from_flat(noise_samples=10), "noise", 2, 3, 1))
    near = AIPoLConfig.from_flat(near_goal={"hold": 1000})
    assert _part(near, "near-goal agent's greedy planner's branches", *sizes) == 1000 * branches
    assert near.memory_estimate(*sizes) == sum(s for _, _, s in near.memory_parts(*sizes))


def test_the_default_recipes_fit_in_a_small_machine():
    for domain in ("mountain_car", "bicycle", "pendulum"):
        for model_free in (False, True):
            config = AIPoLConfig.for_domain(domain, model_free=model_free)
            config.check_task_sizes(6, 9, 1, memory=1 << 30, sub_steps=5)
    for domain, task in DM_CONTROL_DEFAULTS:
        config = AIPoLConfig.for_domain(f"dm_control/{domain}", task=task)
        config.check_task_sizes(6, 5, 0, memory=1 << 30, sub_steps=5)


# Item 29: SarsaConfig -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("step_reward", math.nan, "step_reward must be a finite number"),
        ("step_reward", math.inf, "step_reward must be a finite number"),
        ("step_size", math.inf, "step_size must be a finite number > 0"),
        ("trace_decay", math.nan, r"trace_decay must lie in \[0, 1\]"),
        ("discount", "0.9", r"discount must lie in \[0, 1\]"),
        ("epsilon", True, r"epsilon must lie in \[0, 1\]"),
        ("tiles", 2.5, "tiles must be an integer >= 1"),
        ("n_tilings", True, "n_tilings must be an integer >= 1"),
        ("episodes", 1.0, "episodes must be an integer >= 0"),
        ("max_steps", 0, "max_steps must be an integer >= 1"),
    ],
)
def test_sarsa_config_takes_finite_numbers_and_integers(field, value, message):
    with pytest.raises(ValueError, match=message):
        SarsaConfig(**{field: value})


def test_sarsa_config_normalises_numpy_scalars():
    config = SarsaConfig(tiles=np.int64(5), step_reward=np.float32(-1.0))
    assert type(config.tiles) is int and type(config.step_reward) is float
    json.dumps(dataclasses.asdict(config))


def test_the_tile_coder_refuses_what_it_would_truncate():
    with pytest.raises(ValueError, match="tiles must be an integer >= 1"):
        TileCoder([0.0, 0.0], [1.0, 1.0], tiles=2.5)
    with pytest.raises(ValueError, match="n_tilings must be an integer >= 1"):
        TileCoder([0.0, 0.0], [1.0, 1.0], n_tilings=True)
    assert TileCoder([0.0, 0.0], [1.0, 1.0], tiles=[3, 4]).tiles.tolist() == [3, 4]


def test_a_huge_episode_length_collects_only_the_transitions_asked_for():
    from aipol_mj.aipol.value.traces import random_trajectories
    from aipol_mj.model import TransitionModel

    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    for model in (None, TransitionModel(env)):
        episodes = random_trajectories(env, 50, 10**8, "uniform", seed=0, model=model)
        assert sum(len(e) - 1 for e in episodes) == 50
    # Where the episodes are shorter than the transitions asked for, nothing changes.
    default = random_trajectories(env, 300, 100, "uniform", seed=0, model=TransitionModel(env))
    assert [len(e) for e in default] == [100] * 4


def test_an_agent_file_this_machine_cannot_run_is_refused_at_load(tmp_path, monkeypatch):
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    config = AIPoLConfig.from_flat(n_cds=1, cd_length=50, planner="sampling",
                         planner_options={"sequences": 2000})
    path = AIPoL(config).fit(env, seed=0).save(tmp_path / "agent.npz")
    # The machine that loads it is smaller than the one that wrote it.
    monkeypatch.setattr(memory_module, "memory_limit", lambda: 1 << 20)
    with pytest.raises(ValueError, match=r"agent\.npz holds an agent this machine cannot run: "
                                         r".*sequences=2000"):
        AIPoL.load(path, env=env)
