"""Screen of AIPoL variants on the energy-conserving tasks: one JSON line per run, resumable.

    python agents/energy_screen.py --variant damped_ps --seeds 0-4
    python agents/energy_screen.py --variant damped_ps --seeds 1000-1009 --control
    python agents/energy_screen.py --table                # summary of the record

A run is one training with its own seed and one episode from the task's own start: on
dm_control's tasks the episode return (dm_control's reward, 1,000 steps), on the mountain
car the steps to the goal beside `CarOptimum`'s bang-bang optimum from the same start. With
``--control`` the same planner acts on a constant U. Runs already in the record (variant,
seed, control) are skipped, so an interrupted screen resumes where it stopped. The variants
are ``AIPoLConfig`` overrides of the task's defaults (`VARIANTS`); the table of what was tried
is kept in docs/energy.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from aipol_mj import suite
from aipol_mj.aipol import AIPoLConfig
from aipol_mj.experiments.evaluation import fit_and_evaluate
from aipol_mj.experiments.scripts import run_script
from aipol_mj.scripts import parse_seeds
from aipol_mj.suite.environment import episode_steps

RECORD = Path("docs/energy_runs.jsonl")
# dm_control's recipes as they were when this screen began: every variant is an override of
# these, whatever the task's defaults are now.
_NEAR_EQUILIBRIUM = dict(cd_start="target", cd_mirror=True, u_features="quadratic", u_C=1.0,
                         lookahead=2, hold=2, tail=30, tail_top=1)
_SWINGUP_BEFORE = dict(_NEAR_EQUILIBRIUM, n_cds=20, cd_length=300, cd_controller="neutral",
                       u_features="rbf", u_gamma=30.0)
_RECORDS_BEFORE = {
    ("dm_control/cartpole", "swingup"): _SWINGUP_BEFORE,
    ("dm_control/cartpole", "swingup_sparse"): _SWINGUP_BEFORE,
    ("dm_control/acrobot", "swingup"): dict(_NEAR_EQUILIBRIUM, n_cds=20, cd_length=300,
                                            cd_controller="neutral"),
}
OPTIMUM = False  # --optimum: CarOptimum's bang-bang search for every car run
_DAMPED = dict(cd_damping=0.02, cd_slide_damping=0.2)
_PS = dict(planner="sampling")
_CARTPOLE = ("dm_control/cartpole", "swingup")

#: name -> (domain, task, task_kwargs, AIPoLConfig overrides)
VARIANTS: dict[str, tuple[str, str, dict, dict]] = {
    "default": (*_CARTPOLE, {}, {}),
    "damped_greedy": (*_CARTPOLE, {}, _DAMPED),
    "ps_undamped": (*_CARTPOLE, {}, _PS),
    "damped_ps": (*_CARTPOLE, {}, {**_DAMPED, **_PS}),
}


def add_variant(name: str, base: str, **overrides) -> None:
    domain, task, kwargs, values = VARIANTS[base]
    # The planner's options add to the base's, as the other fields replace its.
    options = {**values.get("planner_options", {}), **overrides.pop("planner_options", {})}
    merged = {**values, **overrides}
    if options:
        merged["planner_options"] = options
    VARIANTS[name] = (domain, task, kwargs, merged)


# Screens, one change at a time from damped_ps.
add_variant("damped_ps_d05", "damped_ps", cd_damping=0.05, cd_slide_damping=0.5)
add_variant("damped_ps_d01", "damped_ps", cd_damping=0.01, cd_slide_damping=0.1)
add_variant("damped_ps_hinge", "damped_ps", cd_slide_damping=0.0)
add_variant("damped_ps_cem", "damped_ps", planner_options=dict(method="cem", iterations=3))
add_variant("damped_ps_along", "damped_ps", planner_options=dict(along=1.0))
add_variant("damped_ps_unknown", "damped_ps", u_unknown=30.0)
add_variant("damped_ps_len600", "damped_ps", cd_length=600)
add_variant("damped_ps_g10", "damped_ps", u_gamma=10.0)
add_variant("damped_ps_g100", "damped_ps", u_gamma=100.0)
add_variant("damped_ps_seg12", "damped_ps", planner_options=dict(segments=12))
add_variant("damped_ps_random", "damped_ps", cd_controller="random")
add_variant("damped_ps_r3", "damped_ps", planner_options=dict(replan=3))
add_variant("damped_ps_seg3", "damped_ps",
            planner_options=dict(segments=16, segment_steps=3))
add_variant("damped_ps_seg16", "damped_ps", planner_options=dict(segments=16))
add_variant("damped_ps_9x8", "damped_ps", planner_options=dict(segment_steps=9))
add_variant("damped_ps_seg12_lean", "damped_ps_seg12",
            planner_options=dict(sequences=32, mutations=8))
add_variant("d05_seg12", "damped_ps_seg12", cd_damping=0.05, cd_slide_damping=0.5)
add_variant("d05_seg16", "damped_ps_seg16", cd_damping=0.05, cd_slide_damping=0.5)
add_variant("cut_ps", "ps_undamped", cd_cut=True)
add_variant("cut_ps_seg12", "cut_ps", planner_options=dict(segments=12))
add_variant("undamped_ps_unknown", "ps_undamped", u_unknown=30.0)


# Hand-over near the goal (lead 4's hold): dm_control's cartpole/balance recipe, fitted on
# the same task, plans where its U is at least its CDs' at near_goal_steps steps.
_BALANCE = dict(_NEAR_EQUILIBRIUM, n_cds=20, cd_length=120, cd_controller="random")
# The sampling planner aims at the near-goal agent's region (below the goal, above any U).
add_variant("seg12_near45_to_region", "damped_ps_seg12", near_goal=_BALANCE,
            near_goal_steps=45, planner_options=dict(to_region=True))
# One change each to the near-goal agent of seg12_near45.
for _name, _change in {"hold1": dict(hold=1), "cds50": dict(n_cds=50),
                       "tail50": dict(tail=50)}.items():
    add_variant(f"seg12_near45_{_name}", "damped_ps_seg12", near_goal={**_BALANCE, **_change},
                near_goal_steps=45)
# U floored away from every CD state (lead 4): confirmation seed 1002's U drove the cart off.
add_variant("seg12_near45_tail50_unknown", "seg12_near45_tail50", u_unknown=30.0)
add_variant("seg12_near45_tail50_unknown10", "seg12_near45_tail50", u_unknown=10.0)
add_variant("seg12_near45_tail50_unknown3", "seg12_near45_tail50", u_unknown=3.0)
VARIANTS["sparse_seg12_near45_tail50_unknown3"] = (
    "dm_control/cartpole", "swingup_sparse", {}, VARIANTS["seg12_near45_tail50_unknown3"][3])
# Fewer branches per replan (41 instead of 65) for the cost.
add_variant("seg12_near45_tail50_lean", "seg12_near45_tail50_unknown3",
            planner_options=dict(sequences=32, mutations=8))
# The cart-pole's recipe on the sparse task (AIPoL reads no reward: the same problem).
_NEAR45_TAIL50 = VARIANTS["seg12_near45_tail50"][3]
VARIANTS["sparse_seg12_near45_tail50"] = ("dm_control/cartpole", "swingup_sparse", {},
                                          _NEAR45_TAIL50)
for _steps in (30, 45, 60, 100):
    add_variant(f"seg12_near{_steps}", "damped_ps_seg12", near_goal=_BALANCE,
                near_goal_steps=_steps)
    # The near-goal agent's CDs 200 states long instead of 120.
    add_variant(f"seg12_near{_steps}_len200", "damped_ps_seg12",
                near_goal={**_BALANCE, "cd_length": 200}, near_goal_steps=_steps)


_FIVE = {"actions": [[-1.0], [-0.5], [0.0], [0.5], [1.0]]}
VARIANTS["damped_ps_a5"] = (*_CARTPOLE, _FIVE, VARIANTS["damped_ps"][3])


# dm_control's acrobot and the sparse cart-pole, with the cart-pole's best planner.
_SEG12 = dict(planner_options=dict(segments=12))
VARIANTS["acro_default"] = ("dm_control/acrobot", "swingup", {}, {})
VARIANTS["acro_damped_ps_seg12"] = ("dm_control/acrobot", "swingup", {},
                                    {**_DAMPED, **_PS, **_SEG12})
VARIANTS["acro_damped_ps_10x8"] = ("dm_control/acrobot", "swingup", {},
                                   {**_DAMPED, **_PS, "planner_options": {"segment_steps": 10}})
# The acrobot's near-goal agent: the cart-pole balance recipe's kind (random CDs from the goal,
# a quadratic U, a 2-step look-ahead with a tail), on the acrobot.
_ACRO_NEAR = dict(_NEAR_EQUILIBRIUM, n_cds=20, cd_length=120, cd_controller="random")
add_variant("acro_seg12_x10", "acro_damped_ps_seg12", planner_options=dict(segment_steps=10))
add_variant("acro_seg12_unknown3", "acro_damped_ps_seg12", u_unknown=3.0)
add_variant("acro_seg12_x15", "acro_damped_ps_seg12", planner_options=dict(segment_steps=15))
for _steps in (30, 45):
    add_variant(f"acro_seg12_near{_steps}", "acro_damped_ps_seg12", near_goal=_ACRO_NEAR,
                near_goal_steps=_steps)
VARIANTS["sparse_damped_ps_seg12"] = ("dm_control/cartpole", "swingup_sparse", {},
                                      {**_DAMPED, **_PS, **_SEG12})

# The mountain car at Fig. 1's frictions (tag: car<friction x 1e4>); slide damping 0.5 is the
# friction 0.01 that today's recipe climbs at (set_friction: -mass log(1 - 0.01) / 0.02 s).
# The variants pin the car's defaults from before this screen (Table 1's U, no damping).
_CAR_BEFORE = {"u_gamma": 1e-3, "cd_slide_damping": 0.0, "cd_damping_mode": "add"}
_G01 = {"u_gamma": 0.01}
_BELOW = {"cd_slide_damping": 0.5, "cd_damping_mode": "add_below", **_G01}
for _friction in np.round(np.linspace(0.0, 0.02, 9), 4).tolist():
    _tag = f"car{round(_friction * 1e4)}"
    _car = ("mountain_car", "climb", {"friction": _friction})
    for _name, _changes in {
        "greedy": {},
        "damped_greedy": {"cd_slide_damping": 0.5},
        "damped_ps": {"cd_slide_damping": 0.5, **_PS},
        "ps": _PS,
        "d025_greedy": {"cd_slide_damping": 0.25},
        "d1_greedy": {"cd_slide_damping": 1.0},
        "d035_greedy": {"cd_slide_damping": 0.35},
        "damped_g01_greedy": {"cd_slide_damping": 0.5, **_G01},
        "damped_g01_ps": {"cd_slide_damping": 0.5, **_G01, **_PS},
        "damped_len300_greedy": {"cd_slide_damping": 0.5, "cd_length": 300},
        "g01_greedy": _G01,
        # Slide damping raised to at least 0.5 (friction 0.01's) instead of increased by it,
        # or to friction 0.015's and 0.02's.
        "floor_g01_greedy": {"cd_slide_damping": 0.5, "cd_damping_mode": "floor", **_G01},
        "floor75_g01_greedy": {"cd_slide_damping": 0.75, "cd_damping_mode": "floor", **_G01},
        "floor100_g01_greedy": {"cd_slide_damping": 1.0, "cd_damping_mode": "floor", **_G01},
        # Slide damping 0.5 added only where the car's own is below it (friction < 0.01): the
        # car's defaults since this screen.
        "below_g01_greedy": _BELOW,
        "below_g01_free": {**_BELOW, "model_free": True},
        # The damping rule with Table 1's U width, model-free.
        "below_free": {"cd_slide_damping": 0.5, "cd_damping_mode": "add_below",
                       "model_free": True},
        "free": {"model_free": True},
    }.items():
        VARIANTS[f"{_tag}_{_name}"] = (*_car, {**_CAR_BEFORE, **_changes})


def run(variant: str, seed: int, control: bool) -> dict:
    domain, task, task_kwargs, overrides = VARIANTS[variant]
    env = suite.load(domain, task, task_kwargs={"random": seed, **task_kwargs})
    if (domain, task) in _RECORDS_BEFORE:
        config = AIPoLConfig.from_record(_RECORDS_BEFORE[(domain, task)], **overrides)
    elif domain.startswith("dm_control/"):
        config = AIPoLConfig.for_domain(domain, task=task, **overrides)
    else:
        config = AIPoLConfig.for_domain(domain, **overrides)
    run = fit_and_evaluate(env, config, seed, control_u=control)
    steps = run["steps"]
    record = {
        "variant": variant, "seed": seed, "control": control, "return": run["return"],
        "steps": steps, "train_s": run["train_seconds"],
        "plan_ms": run["decision_mean_us"] * 1e-3,
        "config": overrides, "task_kwargs": task_kwargs,
    }
    if domain == "mountain_car":
        from aipol_targets import CarOptimum  # agents/, beside this script

        record["goal"] = steps < episode_steps(env)
        known = [
            r["optimum"] for r in records(RECORD)
            if "optimum" in r and r["seed"] == seed and r["task_kwargs"] == task_kwargs
        ]
        if known or OPTIMUM:  # the search takes minutes on a busy core
            record["optimum"] = (
                known[0] if known else CarOptimum(task_kwargs["friction"]).steps_from(seed)
            )
    return record


def records(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def table(path: Path) -> None:
    groups: dict[tuple, list[dict]] = {}
    for r in records(path):  # screened seeds (< 1000) apart from the confirmation's
        groups.setdefault((r["variant"], r["control"], r["seed"] >= 1000), []).append(r)
    print(f"{'variant':<24} {'ctl':>3} {'seeds':>12} {'goal':>4} {'mean':>7} {'std':>6} {'min':>6} "
          f"{'train s':>7} {'plan ms':>7}")
    for (variant, control, _), rs in sorted(groups.items()):
        rs.sort(key=lambda r: r["seed"])
        returns = np.array([r["return"] for r in rs])
        if rs[0]["variant"].startswith("car"):  # the car: steps to the goal
            returns = np.array([r["steps"] for r in rs])
        seeds = [r["seed"] for r in rs]
        span = f"{seeds[0]}-{seeds[-1]}({len(rs)})"
        reached = sum(r.get("goal", True) for r in rs)
        print(f"{variant:<24} {'c' if control else '':>3} {span:>12} {reached:>4} "
              f"{returns.mean():7.1f} {returns.std():6.1f} {returns.min():6.1f} "
              f"{np.median([r['train_s'] for r in rs]):7.2f} "
              f"{np.median([r['plan_ms'] for r in rs]):7.2f}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variant", nargs="+", choices=sorted(VARIANTS))
    parser.add_argument("--seeds", default="0-4")
    parser.add_argument("--control", action="store_true", help="constant U, same planner")
    parser.add_argument("--both", action="store_true", help="learned U and the control")
    parser.add_argument("--record", type=Path, default=RECORD)
    parser.add_argument("--table", action="store_true")
    parser.add_argument("--optimum", action="store_true",
                        help="the car's bang-bang optimum for each run (minutes each)")
    args = parser.parse_args(argv)
    global OPTIMUM
    OPTIMUM = args.optimum
    if args.table:
        table(args.record)
        return 0
    if not args.variant:
        parser.error("--variant is required (or --table)")
    done = {(r["variant"], r["seed"], r["control"]) for r in records(args.record)}
    args.record.parent.mkdir(parents=True, exist_ok=True)
    controls = (False, True) if args.both else (args.control,)
    for variant in args.variant:
        for control in controls:
            for seed in parse_seeds(args.seeds):
                if (variant, seed, control) in done:
                    continue
                record = run(variant, seed, control)
                with args.record.open("a") as out:
                    out.write(json.dumps(record) + "\n")
                print(f"{variant} seed {seed} {'control ' if control else ''}"
                      f"return {record['return']:.1f} steps {record['steps']} "
                      f"train {record['train_s']:.1f}s plan {record['plan_ms']:.2f}ms",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
