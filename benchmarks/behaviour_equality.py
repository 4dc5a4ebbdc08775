"""Every recipe's returns, steps and first actions, per seed, as JSON: the record that two
versions of the package behave alike.

A recipe is what ``AIPoLConfig.for_domain`` returns for a suite domain (with each of its
`TaskRule` s met, and the model-free variant where the domain has its own values for it)
or for a dm_control task (``suite.DM_CONTROL_TASKS``). A run trains on ``--seeds`` with the
recipe, then runs one episode from the seeded start, cut at ``--steps`` control steps.
Only the names ``for_domain``, ``suite.load``, ``AIPoL.fit`` and ``policy`` are used, so
that the script runs on an older package too (``PYTHONPATH=<old checkout>``)::

    python benchmarks/behaviour_equality.py --json new.json
    PYTHONPATH=/path/to/old python benchmarks/behaviour_equality.py --json old.json
    python benchmarks/behaviour_equality.py --compare old.json new.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

#: (name, domain, task, task_kwargs, for_domain overrides) of every recipe.
SUITE_RECIPES = (
    ("mountain_car", "mountain_car", "climb", {}, {}),
    ("mountain_car model-free", "mountain_car", "climb", {}, {"model_free": True}),
    ("pendulum", "pendulum", "swingup", {}, {}),
    ("bicycle", "bicycle", "balance", {}, {}),
    ("bicycle speed<2.75", "bicycle", "balance", {"speed": 2.5}, {}),
    ("bicycle speed<2.25", "bicycle", "balance", {"speed": 2.0}, {}),
    ("bicycle model-free", "bicycle", "balance", {}, {"model_free": True}),
    ("reference/bicycle", "reference/bicycle", "balance", {}, {}),
)


def recipes() -> list[tuple[str, str, str, dict, dict]]:
    from aipol_mj import suite

    dm_control = [(f"{d}:{t}", d, t, {}, {}) for d, t in suite.DM_CONTROL_TASKS]
    return [*SUITE_RECIPES, *dm_control]


def run(domain: str, task: str, task_kwargs: dict, overrides: dict, seed: int,
        steps: int, first: int) -> dict:
    """One training and one episode (at most ``steps`` decisions): return, steps, actions."""
    from aipol_mj import suite
    from aipol_mj.aipol import AIPoL, AIPoLConfig
    from aipol_mj.suite.environment import seed_task

    env = suite.load(domain, task, task_kwargs={**task_kwargs, "random": seed})
    config = AIPoLConfig.for_domain(domain, task=task, task_kwargs=task_kwargs, **overrides)
    started = time.perf_counter()
    agent = AIPoL(config).fit(env, seed=seed)
    seed_task(env, seed)
    time_step, total, actions = env.reset(), 0.0, []
    while not time_step.last() and len(actions) < steps:
        action = np.asarray(agent.policy(time_step), dtype=float)
        actions.append(action)
        time_step = env.step(action)
        total += float(time_step.reward or 0.0)
    digest = hashlib.sha256(np.asarray(actions, dtype=float).tobytes()).hexdigest()
    return {
        "seed": seed,
        "return": total,
        "steps": len(actions),
        "first_actions": [a.tolist() for a in actions[:first]],
        "actions_sha256": digest,
        "seconds": time.perf_counter() - started,
    }


def compare(old_path: Path, new_path: Path) -> int:
    """Prints recipe, seeds, identical; 1 if any differs or is missing."""
    old, new = json.loads(old_path.read_text()), json.loads(new_path.read_text())
    keys = ("return", "steps", "first_actions", "actions_sha256")
    status = 0
    print("| recipe | seeds | identical |\n|---|---|---|")
    for name in old["recipes"]:
        a, b = old["recipes"][name], new["recipes"].get(name)
        same = b is not None and len(a) == len(b) and all(
            x["seed"] == y["seed"] and all(x[k] == y[k] for k in keys)
            for x, y in zip(a, b, strict=True)
        )
        status |= not same
        seeds = ",".join(str(r["seed"]) for r in a)
        print(f"| {name} | {seeds} | {'yes' if same else 'NO'} |")
    for name in sorted(set(new["recipes"]) - set(old["recipes"])):
        seeds = ",".join(str(r["seed"]) for r in new["recipes"][name])
        print(f"| {name} | {seeds} | - (not in {old_path.name}) |")
    return status


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=1000, help="episode cut (decisions)")
    parser.add_argument("--first", type=int, default=10, help="first actions recorded")
    parser.add_argument("--only", nargs="+", default=None, help="recipe names to run")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--compare", type=Path, nargs=2, metavar=("OLD", "NEW"))
    args = parser.parse_args(argv)
    if args.compare:
        return compare(*args.compare)
    import aipol_mj

    chosen = [r for r in recipes() if args.only is None or r[0] in args.only]
    out = {"package": aipol_mj.__file__, "steps": args.steps, "recipes": {}}
    for name, domain, task, task_kwargs, overrides in chosen:
        records = [run(domain, task, task_kwargs, overrides, seed, args.steps, args.first)
                   for seed in args.seeds]
        out["recipes"][name] = records
        print(name, [(r["return"], r["steps"], round(r["seconds"], 1)) for r in records],
              flush=True)
        if args.json:
            args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
