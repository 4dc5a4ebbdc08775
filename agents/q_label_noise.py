"""How often Q's ranking constraints on the paper's bicycle agree with the noise-free model.

    python agents/q_label_noise.py [--seeds 0 1 2]

For each seed: U is fitted with the bicycle's defaults, then Q's 5,000 constraints are drawn
as the model-free agent draws them (Eq. 12-13, eta 1 %) from two kinds of traces: Sec. 4.3's
(two random actions, then 10 neutral) and one random action then 11 neutral. Each constraint
(s_i, a_i) > (s_j, a_j) is checked against the noise-free reference model: does a_i in s_i,
then 11 neutral steps, reach a higher U than a_j in s_j the same way? (A one-step look-ahead
with a 10-step neutral tail balances this bicycle, so this is a Q good enough to balance.)
Prints the share of constraints that agree, overall and among those that compare different
actions, which are the only ones that tell Q about the actions.
"""

from __future__ import annotations

import argparse
import sys
import warnings

import numpy as np

from aipol_mj import suite
from aipol_mj.aipol import AIPoL
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.aipol.value.feature_maps import MappedScorer, feature_map
from aipol_mj.aipol.value.pseudo_q import q_constraints, triplets
from aipol_mj.aipol.value.traces import random_trajectories
from aipol_mj.experiments.scripts import run_script
from aipol_mj.ranking import KernelScorer

_NEUTRAL = 4  # the reference bicycle's neutral action


def agreement(seed: int, decide: int, coast: int) -> dict:
    env = suite.load("reference/bicycle", "balance", task_kwargs={"random": seed})
    agent = AIPoL(AIPoLConfig.for_domain("reference/bicycle")).fit(env, seed=seed)
    model = env.transition_model()
    episodes = random_trajectories(env, 100_000, 100, "random", seed, model, decide, coast)
    period = decide + coast
    traces = triplets(episodes, period, env.task, stride=period)

    mapping = feature_map(agent.config.u.features, agent.features_.dim)
    value = MappedScorer(mapping, KernelScorer(agent.u_))
    constraints = q_constraints(traces, value, agent.features_, 0.01, 5000,
                                np.random.default_rng(seed))
    hi, lo = constraints.pairs[:, 0], constraints.pairs[:, 1]
    sequences = np.full((len(constraints.actions), 12), _NEUTRAL)
    sequences[:, 0] = constraints.actions
    final = model.predict(constraints.observations, sequences).observations[:, -1]
    truth = agent.pseudo_value(final)
    agree = truth[hi] > truth[lo]
    across = constraints.actions[hi] != constraints.actions[lo]
    return {"agree": agree.mean(), "across": across.mean(), "agree_across": agree[across].mean()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore", module="aipol_mj")
    print(f"{'traces':<34} {'seed':>4} {'agree':>6} {'across actions':>15} {'agree there':>12}")
    for label, decide, coast in (("two random, 10 neutral (Sec. 4.3)", 2, 10),
                                 ("one random, 11 neutral", 1, 11)):
        for seed in args.seeds:
            r = agreement(seed, decide, coast)
            print(f"{label:<34} {seed:>4} {r['agree']:>6.3f} {r['across']:>15.3f} "
                  f"{r['agree_across']:>12.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
