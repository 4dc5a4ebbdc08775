"""What pi_Q cannot see on the MuJoCo bicycle: the rider's servo state.

    python agents/q_hidden_state.py [--seeds 0] [--steps 400] [--ride-blind 3000]
        [--observe-rider] [--ride-from OBSERVATION|ZEROED]

For each seed, the model-based agent (the bicycle's defaults: a two-step look-ahead with a
10-step neutral tail on the exact model) rides; at each step its choice is compared with the
first action of the best two-step sequence planned from (a) the true physics state and (b)
the same state with the rider's slide (position and velocity) zeroed, which is what the
observation (tilt, handlebar, their rates, speed, heading) leaves out. Agreement near chance
(1/5) in (b) says that the observation alone does not decide the action. (c) is the state
rebuilt from the observation alone: the rolling state of its tilt, handlebar, their rates,
speed and heading (`Physics.set_rolling_state`), with the rider's slide where the
observation puts it under ``--observe-rider`` (the task option ``observe_rider``), centred
and still without. With
``--ride-blind STEPS`` the agent then rides deciding from (b) (``--ride-from zeroed``) or (c)
(``--ride-from observation``) at every step, up to STEPS.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import warnings

import numpy as np

from aipol_mj import suite
from aipol_mj.aipol import AIPoL
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.experiments.scripts import run_script
from aipol_mj.suite.environment import neutral_action


def agreement(seed: int, steps: int, observe_rider: bool) -> tuple[float, float, float, int]:
    env = suite.load("bicycle", "balance",
                     task_kwargs={"random": seed, "observe_rider": observe_rider})
    agent = AIPoL(AIPoLConfig.for_domain("bicycle")).fit(env, seed=seed)
    model, physics = agent._model, env.physics
    n, neutral = len(agent.actions_), neutral_action(agent.actions_)
    pairs = np.array(list(itertools.product(range(n), repeat=2)))
    branches = np.concatenate([pairs, np.full((len(pairs), agent.config.planner.tail),
                                              neutral)], axis=1)

    def best(state):
        prediction = model.predict(state, branches)
        u = agent.pseudo_value(prediction.observations[:, -1])
        u = np.where(prediction.terminated.any(axis=1), u.min() - 1.0, u)
        return pairs[np.argmax(u), 0]

    time_step, same, blind, rebuilt = env.reset(), [], [], []
    while not time_step.last() and len(same) < steps:
        action = agent.act_now()
        same.append(best(model.get_state()) == action)
        blind.append(best(_rider_zeroed(physics, model)) == action)
        rebuilt.append(best(_from_observation(env, model, time_step.observation)) == action)
        time_step = env.step(agent.actions_[action])
    return float(np.mean(same)), float(np.mean(blind)), float(np.mean(rebuilt)), len(same)


def _rider_zeroed(physics, model) -> np.ndarray:
    """The physics state with the rider's slide at rest in the centre (physics unchanged)."""
    position = physics.named.data.qpos["rider"].copy()
    velocity = physics.named.data.qvel["rider"].copy()
    physics.named.data.qpos["rider"], physics.named.data.qvel["rider"] = 0.0, 0.0
    state = model.get_state()
    physics.named.data.qpos["rider"], physics.named.data.qvel["rider"] = position, velocity
    return state


def _from_observation(env, model, observation) -> np.ndarray:
    """The state rebuilt from ``observation`` alone (physics unchanged): rolling without slip
    in its lean, steer, speed and heading, the rider's slide as observed (else centred, still)."""
    physics, saved = env.physics, model.get_state()
    physics.set_rolling_state(**{key: float(observation[key][0]) for key in _ROLLING})
    if "rider" in observation:
        physics.named.data.qpos["rider"] = observation["rider"]
        physics.named.data.qvel["rider"] = observation["rider_rate"]
        physics.forward()
    state = model.get_state()
    model.set_state(saved)
    return state


_ROLLING = ("tilt", "tilt_rate", "handlebar", "handlebar_rate", "speed", "heading")


def ride_blind(seed: int, steps: int, observe_rider: bool, source: str) -> int:
    """Steps the model-based agent balances deciding from the rider-zeroed state (``source``
    'zeroed') or from the state rebuilt from the observation ('observation')."""
    dt = suite.load("bicycle", "balance").control_timestep()
    env = suite.load("bicycle", "balance", task_kwargs={
        "random": seed, "time_limit": (steps + 1) * dt, "observe_rider": observe_rider})
    agent = AIPoL(AIPoLConfig.for_domain("bicycle")).fit(env, seed=seed)
    time_step, balanced = env.reset(), 0
    while not time_step.last() and balanced < steps:
        observation = time_step.observation
        if source == "zeroed":
            state = _rider_zeroed(env.physics, agent._model)
        else:
            state = _from_observation(env, agent._model, observation)
        action = agent.act(observation, state=state)
        time_step = env.step(agent.actions_[action])
        balanced += 1
    return balanced


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--ride-blind", type=int, default=0, metavar="STEPS")
    parser.add_argument("--observe-rider", action="store_true",
                        help="the task option observe_rider: the rider's slide observed")
    parser.add_argument("--ride-from", choices=("zeroed", "observation"), default="zeroed")
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore", module="aipol_mj")
    print(f"{'seed':>4} {'steps':>6} {'true state':>11} {'rider zeroed':>13} "
          f"{'from observation':>17}")
    for seed in args.seeds if args.steps else ():
        same, blind, rebuilt, steps = agreement(seed, args.steps, args.observe_rider)
        print(f"{seed:>4} {steps:>6} {same:>11.3f} {blind:>13.3f} {rebuilt:>17.3f}", flush=True)
    where = {"zeroed": "the rider-zeroed state", "observation": "the observation"}
    for seed in args.seeds if args.ride_blind else ():
        balanced = ride_blind(seed, args.ride_blind, args.observe_rider, args.ride_from)
        print(f"seed {seed}: balanced {balanced} of {args.ride_blind} steps deciding from "
              f"{where[args.ride_from]}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
