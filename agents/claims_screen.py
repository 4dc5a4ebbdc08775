"""Screens and confirms the recipes of issue 17 (pendulum from every start, model-free bicycle).

    python agents/claims_screen.py pendulum --variants defaults tail_20 --seeds 0-19
    python agents/claims_screen.py bicycle --variants free free_q_gamma_10 --seeds 0-9 \
        --models reference --steps 3000
    python agents/claims_screen.py table [--record PATH]

Each (variant, bicycle or start, steps, control, seed) is one run: a training with that seed
and one episode; the record, one JSON object a line, is appended to ``--record`` (default
``runs/research/claims.jsonl``) as soon as the run ends, and a run already in it is skipped,
so a stopped screen resumes where it was. Every model-based variant also runs its control, the
same planner on a constant U (``--no-control`` skips it). ``docs/claims.md`` keeps the tables.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from collections import defaultdict
from pathlib import Path

import numpy as np

from aipol_mj import suite
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.experiments import bicycle_cds
from aipol_mj.experiments.evaluation import fit_and_evaluate
from aipol_mj.experiments.scripts import run_script
from aipol_mj.scripts import parse_seeds
from aipol_mj.suite.environment import flat_observation, task_actions

#: Pendulum variants: overrides of AIPoLConfig.for_domain('pendulum').
PENDULUM: dict[str, dict] = {
    "defaults": {},
    "tail_20": dict(tail=20),
    "tail_30": dict(tail=30),
    "lookahead_3": dict(lookahead=3),
    "cds_uniform": dict(cd_start="uniform"),
    "cds_20_uniform": dict(n_cds=20, cd_start="uniform"),
    "u_gamma_6": dict(u_gamma=6.0),
    "u_gamma_10": dict(u_gamma=10.0),
    "u_gamma_2_7": dict(u_gamma=2.7),
}
#: Model-free Q as on main (ae71ec4), the base of the bicycle's screen: Sec. 4.3's two random
#: actions then the tail's 10 neutral, Gaussian kernel, 5,000 constraints, no mirror.
_MAIN_Q = dict(model_free=True, q_horizon=2, q_tail=10, q_features="rbf", q_mirror=False,
               q_constraints=5000)
_ONE_RANDOM = dict(q_horizon=1, q_tail=11)  # one random action, then 11 neutral
_ORQM = dict(_MAIN_Q, **_ONE_RANDOM, q_features="quadratic", q_mirror=True)
#: Over the default Q: a Q of action pairs, Sec. 4.3's traces with both actions in its rows.
_PAIRS = dict(model_free=True, q_horizon=2, q_tail=10, q_sequence=True)
#: Over the default Q: one random action held 2 steps, then 10 neutral; pi_Q holds it as long.
_HOLD_2_COMMIT = dict(model_free=True, q_hold=2, q_tail=10, q_commit=True)

#: The bicycle's model-based recipes below 2.75 m/s, pinned so that the variants made from them
#: keep their meaning as the task rule changes: before the rule (Table 1's 20 CDs, the
#: package's 10-step tail), and the rule's first form (40 CDs), each with one ranker's U.
_TWENTY_CDS = dict(n_cds=20, tail=10, u_ensemble=1)
_FORTY_CDS = dict(n_cds=40, tail=10, u_ensemble=1)

#: Bicycle variants: overrides of AIPoLConfig.for_domain('bicycle', task_kwargs={'speed': ...}).
BICYCLE: dict[str, dict] = {
    "defaults": {},
    # Low speeds, where the weave grows faster: the tail 20 steps, or a 3-step look-ahead.
    "tail_20": dict(_TWENTY_CDS, tail=20),
    "lookahead_3": dict(_TWENTY_CDS, lookahead=3),
    # The falls at low speed (tail_20 too): each look-ahead action held longer, more CDs.
    "hold_2": dict(_TWENTY_CDS, hold=2),
    "hold_3": dict(_TWENTY_CDS, hold=3),
    "cds_40": dict(_FORTY_CDS),
    # From cds_40 (the rule's first form), one change each, on its falls; cds_40_tail_20 is
    # the rule now.
    "cds_80": dict(_FORTY_CDS, n_cds=80),
    "cds_40_tail_20": dict(_FORTY_CDS, tail=20),
    "cds_40_lookahead_3": dict(_FORTY_CDS, lookahead=3),
    "cds_40_steps_to_end": dict(_FORTY_CDS, cd_ranking="steps_to_end"),
    "cds_40_u_C_10": dict(_FORTY_CDS, u_C=10.0),
    "cds_40_u_C_1e5": dict(_FORTY_CDS, u_C=1e5),
    # From the rule (cds_40_tail_20), one change each, on its falls at 2.0 m/s.
    "cds_40_tail_30": dict(_FORTY_CDS, tail=30),
    # U the mean of 3 rankers, each on its own CDs (the first is the single ranker's U).
    "ensemble_3": dict(u_ensemble=3),
    "cds_40_ensemble_3": dict(_FORTY_CDS, u_ensemble=3),
    "cds_40_tail_20_ensemble_3": dict(_FORTY_CDS, tail=20, u_ensemble=3),
    "free_defaults": dict(model_free=True),  # the default Q (free_orqm_constraints_40000)
    "free": dict(_MAIN_Q),
    "free_q_gamma_10": dict(_MAIN_Q, q_gamma=10.0),
    # One change each from free_q_gamma_10.
    "free_g10_mirror": dict(_MAIN_Q, q_gamma=10.0, q_mirror=True),
    "free_g10_one_random": dict(_MAIN_Q, q_gamma=10.0, **_ONE_RANDOM),
    "free_g10_from_upright": dict(_MAIN_Q, q_gamma=10.0, q_start="target"),
    # From free_g10_one_random: a quadratic Q (few parameters against the traces' noise).
    "free_one_random_quadratic": dict(_MAIN_Q, **_ONE_RANDOM, q_features="quadratic"),
    "free_one_random_quadratic_mirror": dict(_ORQM),
    # One change each from free_one_random_quadratic_mirror.
    "free_orqm_constraints_20000": dict(_ORQM, q_constraints=20_000),
    "free_orqm_eta_5": dict(_ORQM, eta=0.05),
    "free_orqm_eta_0_5": dict(_ORQM, eta=0.005),
    "free_orqm_transitions_300000": dict(_ORQM, q_transitions=300_000),
    # For the MuJoCo bicycle: one random action then 10 neutral, the trace of the one-step
    # look-ahead with a 10-step tail that balanced it best model-based (7/10, DEVIATIONS).
    "free_orqm_c20000_q_tail_10": dict(_ORQM, q_constraints=20_000, q_tail=10),
    # From today's default (free_orqm_constraints_20000): every constraint that passes.
    "free_orqm_constraints_40000": dict(_ORQM, q_constraints=40_000),
    # Two changes: 20,000 constraints from 300,000 transitions.
    "free_orqm_c20000_t300000": dict(_ORQM, q_constraints=20_000, q_transitions=300_000),
    # Ablations of free_one_random_quadratic_mirror: Sec. 4.3's two random actions; one
    # random action then the defaults' 10 neutral.
    "free_quadratic_mirror": dict(_MAIN_Q, q_features="quadratic", q_mirror=True),
    "free_qh1_quadratic_mirror": dict(_MAIN_Q, q_features="quadratic", q_horizon=1,
                                      q_mirror=True),
    # Looking further than one step, for the MuJoCo bicycle (docs/model_free.md), each from
    # the default Q (free_defaults): a Q of action pairs (two random actions, then the
    # planner's 10 neutral; pi_Q the first of the best pair) ...
    "free_pairs": _PAIRS,
    "free_pairs_transitions_400000": dict(_PAIRS, q_transitions=400_000),
    "free_pairs_eta_3": dict(_PAIRS, eta=0.03),
    "free_pairs_from_upright": dict(_PAIRS, q_start="target"),
    # ... the pairs after the last 2 or 4 actions taken (the rider's servo state, which the
    # observation leaves out) ...
    "free_pairs_memory_2": dict(_PAIRS, q_memory=2, q_transitions=200_000),
    "free_pairs_memory_4": dict(_PAIRS, q_memory=4, q_transitions=300_000),
    # ... or one random action held 2 or 3 steps (an option), then 10 neutral; pi_Q decides
    # at every step, or keeps its action as long (commit).
    "free_hold_2": dict(model_free=True, q_hold=2, q_tail=10),
    "free_hold_2_commit": _HOLD_2_COMMIT,
    "free_hold_3": dict(model_free=True, q_hold=3, q_tail=10),
    "free_hold_3_commit": dict(model_free=True, q_hold=3, q_tail=10, q_commit=True),
    "free_memory_4": dict(model_free=True, q_memory=4, q_transitions=300_000),
    # One change each from free_hold_2_commit (2/10; which seeds balance follows U's seed).
    "free_hold_2_commit_ensemble_3": dict(_HOLD_2_COMMIT, u_ensemble=3),
    "free_hold_2_commit_cds_40": dict(_HOLD_2_COMMIT, n_cds=40),
    "free_hold_2_commit_t300000": dict(_HOLD_2_COMMIT, q_transitions=300_000),
    "free_hold_2_commit_memory_2": dict(_HOLD_2_COMMIT, q_memory=2),
    "free_hold_2_commit_pairs": dict(_HOLD_2_COMMIT, q_horizon=2, q_sequence=True),
    "free_hold_2_commit_tail_20": dict(_HOLD_2_COMMIT, q_tail=20),
    "free_hold_2_commit_from_upright": dict(_HOLD_2_COMMIT, q_start="target"),
}
#: The control of the model-free variants: the random rider (no training).
RANDOM_RIDER = "random_rider"


def _key(record: dict) -> tuple:
    return tuple(record[k] for k in ("domain", "variant", "where", "budget", "control", "seed"))


def _read(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _pendulum_run(overrides: dict, start: str, seed: int, control: bool) -> dict:
    env = suite.load("pendulum", "swingup", task_kwargs={"random": seed, "start": start})
    config = AIPoLConfig.for_domain("pendulum", **overrides)
    return fit_and_evaluate(env, config, seed, control_u=control)


def _random_rider(model: str, steps: int, seed: int) -> dict:
    """The random rider from the episode's start, on the bicycle ``model`` (as a run's
    record: steps balanced and success)."""
    env = bicycle_cds.bicycle_env(model, steps, seed)
    rng = np.random.default_rng(seed)
    n_actions = len(task_actions(env))
    time_step, balanced = env.reset(), 0
    while not time_step.last() and balanced < steps:
        time_step = env.step(task_actions(env)[int(rng.integers(n_actions))])
        balanced += 1
    fell = bool(env.task.failed(flat_observation(env)))
    return {"steps_balanced": balanced, "success": balanced >= steps and not fell}


def _bicycle_run(overrides: dict, model: str, steps: int, seed: int, control: bool) -> dict:
    if overrides is None:
        return _random_rider(model, steps, seed)
    if "@" in model:  # 'mujoco@SPEED': the MuJoCo bicycle at SPEED m/s
        speed = float(model.split("@")[1])
        dt = suite.load("bicycle", "balance").control_timestep()
        env = suite.load("bicycle", "balance", task_kwargs={
            "time_limit": (steps + 1) * dt, "random": seed, "speed": speed})
        config = AIPoLConfig.for_domain("bicycle", task_kwargs={"speed": speed}, **overrides)
        return fit_and_evaluate(env, config, seed, steps, control)
    agent = AIPoLConfig.for_domain("bicycle", **overrides).to_flat()
    job = {"steps": steps, "model": model, "control": control, "agent": agent}
    return bicycle_cds.run(job, seed)


def screen(args: argparse.Namespace) -> None:
    variants = PENDULUM if args.domain == "pendulum" else {**BICYCLE, RANDOM_RIDER: None}
    done = {_key(r) for r in _read(args.record)}
    args.record.parent.mkdir(parents=True, exist_ok=True)
    wheres = args.starts if args.domain == "pendulum" else args.models
    steps = 0 if args.domain == "pendulum" else args.steps  # 0: the whole episode
    for name in args.variants:
        overrides = variants[name]
        free = overrides is None or overrides.get("model_free")
        controls = [False] if free or args.no_control else [False, True]
        if args.control_only:
            controls = [True]
        for where in wheres:
            for control in controls:
                for seed in parse_seeds(args.seeds):
                    head = dict(domain=args.domain, variant=name, where=where, budget=steps,
                                control=control, seed=seed)
                    if _key(head) in done:
                        continue
                    started = time.perf_counter()
                    if args.domain == "pendulum":
                        result = _pendulum_run(overrides, where, seed, control)
                    else:
                        result = _bicycle_run(overrides, where, steps, seed, control)
                    record = {**result, **head, "overrides": overrides,
                              "wall_seconds": time.perf_counter() - started}
                    with args.record.open("a") as stream:
                        stream.write(json.dumps(record) + "\n")
                    print(f"{name} {where} control={control} seed {seed}: "
                          f"success={record['success']} ({record['wall_seconds']:.1f} s)",
                          flush=True)


def table(args: argparse.Namespace) -> None:
    groups: dict[tuple, list] = defaultdict(list)
    for record in _read(args.record):
        groups[_key(record)[:5]].append(record)
    print(f"{'domain':<9} {'variant':<22} {'where':<10} {'budget':>6} {'U':<9} {'seeds':<11} "
          f"{'success':>8} {'median':>8}")
    for (domain, variant, where, budget, control), records in sorted(groups.items()):
        seeds = sorted(r["seed"] for r in records)
        wins = sum(bool(r["success"]) for r in records)
        if domain == "pendulum":
            values = [r["time_to_up"] for r in records if r["success"]]
        else:
            values = [r["steps_balanced"] for r in records]
        median = f"{np.median(values):.2f}" if values else "-"
        print(f"{domain:<9} {variant:<22} {where:<10} {budget:>6} "
              f"{'constant' if control else 'learned':<9} {seeds[0]}-{seeds[-1]:<8} "
              f"{wins:>3}/{len(records):<4} {median:>8}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("domain", choices=("pendulum", "bicycle", "table"))
    parser.add_argument("--variants", nargs="+", default=["defaults"])
    parser.add_argument("--seeds", default="0-9", help="e.g. 0-19 or 1000-1099,5")
    parser.add_argument("--starts", nargs="+", default=["uniform"],
                        help="pendulum starts (default, uniform, target)")
    parser.add_argument("--models", nargs="+", default=["reference"],
                        help=f"bicycles: {', '.join(bicycle_cds.MODELS)}, or mujoco@SPEED (m/s)")
    parser.add_argument("--steps", type=int, default=3000, help="bicycle steps to balance")
    parser.add_argument("--no-control", action="store_true")
    parser.add_argument("--control-only", action="store_true",
                        help="only the constant-U runs (cheap: the control falls at once)")
    parser.add_argument("--record", type=Path, default=Path("runs/research/claims.jsonl"))
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore", module="aipol_mj")
    if args.domain == "table":
        table(args)
        return 0
    known = PENDULUM if args.domain == "pendulum" else [*BICYCLE, RANDOM_RIDER]
    unknown = [v for v in args.variants if v not in known]
    if unknown:
        parser.error(f"unknown variants {unknown}; known: {', '.join(known)}")
    if args.control_only and args.no_control:
        parser.error("--control-only and --no-control exclude each other")
    screen(args)
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
