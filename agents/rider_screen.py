"""Screens and confirms model-free pi_Q on the MuJoCo bicycle with the rider observed.

    python agents/rider_screen.py run --variants rider_free_defaults random_rider --seeds 0-9
    python agents/rider_screen.py run --variants rider_hold_2_commit --seeds 5100-5119 \
        --steps 30000
    python agents/rider_screen.py table
    python agents/rider_screen.py export       # the store's runs appended to the JSONL

A run is one training with its own seed and one episode of at most ``--steps`` steps (3,000
for the screen) of the MuJoCo bicycle at 2.78 m/s (``suite.load('bicycle', 'balance')``),
with the task option ``observe_rider`` where the variant names it: the rider's slide position
and velocity in the observation and in the features U and Q read. Each variant is a field
dict over ``AIPoLConfig.for_domain('bicycle', model_free=True)``; ``random_rider`` is the
control, the random rider of ``agents/claims_screen.py`` (no training) on the same seeds.

The runs are a sweep (``aipol_mj.experiments.sweep``) in a SQLite store (default
``runs/rider.sqlite``), keyed by the run's whole config, so a stopped screen resumes where it
stopped. ``export`` appends to ``docs/model_free_runs.jsonl`` the stored runs not yet in it,
in its records' form (``domain``, ``variant``, ``where``, ``budget``, ``seed``,
``overrides``); ``docs/model_free.md`` keeps the tables.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from aipol_mj.experiments.screens import dispatch, refuse_unknown, screen_parser
from aipol_mj.experiments.scripts import run_script
from aipol_mj.scripts import parse_seeds

#: The best screened Q with the rider unobserved: one random action held 2 steps, then 10
#: neutral; pi_Q keeps its action as long (docs/model_free.md).
_HOLD_2_COMMIT = dict(q_hold=2, q_tail=10, q_commit=True)
_PAIRS = dict(q_horizon=2, q_tail=10, q_sequence=True)

#: name -> (fields over the bicycle's model-free recipe, or None for the random rider;
#: whether the rider is observed)
VARIANTS: dict[str, tuple[dict | None, bool]] = {
    "random_rider": (None, True),
    "rider_free_defaults": ({}, True),
    "rider_hold_2_commit": (_HOLD_2_COMMIT, True),
    # One change each from rider_free_defaults.
    "rider_pairs": (_PAIRS, True),
    "rider_hold_2": (dict(q_hold=2, q_tail=10), True),
    "rider_t300000": (dict(q_transitions=300_000), True),
    "rider_q_tail_20": (dict(q_tail=20), True),
    # Fewer constraints pass Eq. 13 with the rider's two features in eta's distance.
    "rider_eta_3": (dict(eta=0.03), True),
    # One change each from rider_t300000 (7/10).
    "rider_t600000": (dict(q_transitions=600_000), True),
    "rider_t300000_cds_40": (dict(q_transitions=300_000, n_cds=40), True),
    "rider_t300000_pairs": (dict(_PAIRS, q_transitions=300_000), True),
    # One change each from rider_t300000_cds_40 (8/10; 10/20 at 30,000 steps).
    "rider_c40_ensemble_3": (dict(q_transitions=300_000, n_cds=40, u_ensemble=3), True),
    "rider_c40_cds_80": (dict(q_transitions=300_000, n_cds=80), True),
    # The same recipe fitted up to 3 times, the fit kept by the reward-free goal criterion.
    "rider_c40_best_of_3": (dict(q_transitions=300_000, n_cds=40), True),
    # One change each from rider_hold_2_commit.
    "rider_hold_2_commit_t300000": (dict(_HOLD_2_COMMIT, q_transitions=300_000), True),
    "rider_hold_2_commit_tail_20": (dict(_HOLD_2_COMMIT, q_tail=20), True),
    "rider_hold_2_commit_pairs": (dict(_HOLD_2_COMMIT, q_horizon=2, q_sequence=True), True),
    # The same recipes with the rider unobserved, on this store's seeds.
    "free_defaults": ({}, False),
    "free_hold_2_commit": (_HOLD_2_COMMIT, False),
}
#: Variants fitted several times (`selection.select` over their one config, ``tries`` fits,
#: scored by `goal_score` in the bicycle itself: no model, no reward); the rest fit once.
TRIES = {"rider_c40_best_of_3": 3}
EXPERIMENT = "rider"


def _random_rider(env, steps: int, seed: int) -> dict:
    """The random rider from the episode's start: steps balanced and success."""
    rng = np.random.default_rng(seed)
    actions = env.task.actions
    time_step, balanced = env.reset(), 0
    while not time_step.last() and balanced < steps:
        time_step = env.step(actions[int(rng.integers(len(actions)))])
        balanced += 1
    fell = bool(env.task.failed(env.task.flat_observation(env.physics)))
    return {"steps_balanced": balanced, "steps": balanced,
            "success": balanced >= steps and not fell}


def run(job: dict, seed: int) -> dict:
    """One run of the sweep: ``job`` holds variant, fields (None: the random rider),
    observe_rider and budget (the steps to balance)."""
    from aipol_mj import suite
    from aipol_mj.aipol import AIPoL, AIPoLConfig
    from aipol_mj.experiments.evaluation import run_episode

    steps = int(job["budget"])
    dt = suite.load("bicycle", "balance").control_timestep()
    env = suite.load("bicycle", "balance", task_kwargs={
        "random": seed, "time_limit": (steps + 1) * dt, "observe_rider": job["observe_rider"]})
    started = time.perf_counter()
    if job["fields"] is None:
        record = _random_rider(env, steps, seed)
        record["wall_seconds"] = time.perf_counter() - started
        return record
    config = AIPoLConfig.for_domain("bicycle", model_free=True, **job["fields"])
    chosen = None
    if job.get("tries", 1) > 1:
        from aipol_mj.aipol.selection import select

        chosen = select([config], env, seed=seed, tries=job["tries"])
        agent = chosen.agent
    else:
        agent = AIPoL(config).fit(env, seed=seed)
    selected = time.perf_counter() - started
    cpu = time.process_time()
    record = run_episode(agent, env, seed, max_steps=steps)
    # CPU time per control step (episode stepping included): the cost on one core, whatever
    # else the machine runs (decision_us is wall time, inflated on a shared core).
    record["episode_cpu_us"] = (time.process_time() - cpu) / max(record["steps"], 1) * 1e6
    if chosen is not None:  # every fit's training, and the criterion's episodes
        record.update(fits=len(chosen.scores), select_seconds=selected,
                      settled=[r.settled for _, _, r in chosen.scores])
    record.update(train_seconds=(agent.fit_seconds_["total"] if chosen is None
                                 else chosen.fit_seconds),
                  q_constraints_available=agent.q_constraints_available_,
                  wall_seconds=time.perf_counter() - started, config=config.to_dict())
    return record


def screen(args: argparse.Namespace) -> None:
    from aipol_mj.experiments.sweep import Experiment, run_sweep

    grid = []
    for name in args.variants:
        fields, observe_rider = VARIANTS[name]
        grid.append(dict(variant=name, fields=fields, observe_rider=observe_rider,
                         budget=args.steps)
                    | ({"tries": TRIES[name]} if name in TRIES else {}))
    experiment = Experiment(EXPERIMENT, run, grid=grid, seeds=parse_seeds(args.seeds))
    report = run_sweep(experiment, args.store, workers=1, progress=False)
    print(report, flush=True)
    for line in report.errors:
        print(line, flush=True)
    table(args)


def stored(path: Path) -> list[dict]:
    from aipol_mj.experiments.store import finished_runs

    return finished_runs(path, EXPERIMENT)


def table(args: argparse.Namespace) -> None:
    groups: dict[tuple, list] = defaultdict(list)
    for r in stored(args.store):
        groups[(r["variant"], r["seed"] // 100, r["budget"])].append(r)
    print(f"{'variant':<30} {'seeds':<14} {'budget':>6} {'ok':>6} {'median':>7} "
          f"{'constraints':>16} {'train s':>11} {'dec us':>6}  steps per seed")
    for (variant, _, budget), rs in sorted(groups.items()):
        rs.sort(key=lambda r: r["seed"])
        balanced = [r["steps_balanced"] for r in rs]
        wins = sum(bool(r["success"]) for r in rs)
        trained = [r["train_seconds"] for r in rs if "train_seconds" in r]
        passing = [r["q_constraints_available"] for r in rs if "q_constraints_available" in r]
        decision = [r["decision_us"] for r in rs if "decision_us" in r]
        print(f"{variant:<30} {rs[0]['seed']}-{rs[-1]['seed']}({len(rs)})".ljust(45)
              + f" {budget:>6} {wins:>2}/{len(rs):<3} {np.median(balanced):7.0f} "
              + (f"{min(passing):>7}-{max(passing):<8}" if passing else f"{'-':>16}")
              + (f" {min(trained):5.1f}-{max(trained):<5.1f}" if trained else f" {'-':>11}")
              + (f" {np.median(decision):6.0f}" if decision else f" {'-':>6}")
              + "  " + ", ".join(str(b) for b in balanced))


def _jsonl_record(r: dict) -> dict:
    """A stored run in ``docs/model_free_runs.jsonl``'s form."""
    fields = VARIANTS[r["variant"]][0]
    out = {k: v for k, v in r.items() if k not in ("fields", "config")}
    out.update(domain="bicycle", where="mujoco" + ("+rider" if r["observe_rider"] else ""),
               control=False, overrides=fields)
    return out


def export(args: argparse.Namespace) -> None:
    lines = args.jsonl.read_text().splitlines() if args.jsonl.exists() else []

    def key(record: dict) -> tuple:
        return (record.get("variant"), record.get("where"), record.get("budget"),
                record.get("seed"))

    present = {key(json.loads(line)) for line in lines if line.strip()}
    new = [_jsonl_record(r) for r in stored(args.store)]
    new = [r for r in new if key(r) not in present]
    new.sort(key=lambda r: (r["variant"], r["budget"], r["seed"]))
    with args.jsonl.open("a") as out:
        for record in new:
            out.write(json.dumps(record, sort_keys=True) + "\n")
    print(f"appended {len(new)} runs to {args.jsonl}")


def main(argv=None) -> int:
    parser = screen_parser(__doc__, "runs/rider.sqlite", "docs/model_free_runs.jsonl")
    parser.add_argument("--variants", nargs="+", default=["rider_free_defaults"])
    parser.add_argument("--steps", type=int, default=3000, help="steps to balance")
    args = parser.parse_args(argv)
    if args.command == "run":
        refuse_unknown(parser, "variants", args.variants, VARIANTS)
    return dispatch(args, run=screen, table=table, export=export)


if __name__ == "__main__":
    sys.exit(run_script(main))
