"""Measures the AIPoL targets on the suite's three tasks and prints every figure.

    python agents/aipol_targets.py                      # all of it (the bicycle takes longest)
    python agents/aipol_targets.py --quick              # fewer runs, shorter bicycle episodes
    python agents/aipol_targets.py --only mountain_car pendulum --jobs 2
    python agents/aipol_targets.py --only bicycle --jobs 16   # 100 runs x 30,000 steps a cell
    python agents/aipol_targets.py --only bicycle --bicycle-runs 20   # what the README reports

As in the paper, a run is one training with its own seed followed by one evaluation episode
from the task's standard start; N runs are N trainings. Figures:

- Mountain car (friction 0.01): model-based, 1 CD x 1,000 steps, 20 runs: goals reached and mean
  steps against the best achievable on this MJCF car from each run's start, found with the
  exact model (`CarOptimum`: a search over bang-bang controls; value iteration on a 241 x 241
  (position, velocity) grid was tried first, and its interpolated values, about 133 steps, are
  too optimistic while its greedy policy, about 195 steps, is slower than AIPoL's); model-free
  with 500 constraints, 20 runs.
- Pendulum: model-based with the package's defaults, 10 runs: up (|theta| < pi/4 for 3
  steps) and staying up for the rest of the 20 s; the time to the up-state against the best
  achievable from the same start (`PendulumOptimum`, an exact search over the three
  torques); the control (the same planner on a constant U); and the task's other starts
  (upright, 10 runs; uniform, 20 runs, counted also over the starts from which some action
  sequence can end the episode up: a start up but too fast to hold falls, swings round and
  comes up again, so within 20 s every start measured can).
- Bicycle, on the suite's MuJoCo bicycle and on the paper's own (``aipol_mj.reference``): the
  defaults (100 runs of 30,000 steps; target >= 95) beside the same planner with a constant U
  (the control; target <= 5), Table 1 as printed (20 CDs x 5 from random starts, and 1 CD x 5
  from equilibrium), and model-free with 5,000 constraints (20 runs). At about 2 ms a decision
  a balancing run costs about a minute of one core: the full bicycle part is some 4 hours of
  one core (``--jobs``, or the sweep's Ray backend through ``agents/bicycle_cds.py``), and
  ``--only bicycle --bicycle-runs 20`` is the figure this package reports.
- Training time (CDs and fits) per domain, and the decision cost against the raw physics of its
  look-ahead branches (``benchmarks/decision_cost.py``).
"""

from __future__ import annotations

import argparse
import itertools
import json
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from aipol_mj import suite
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.experiments.evaluation import run_trials
from aipol_mj.experiments.scripts import run_script
from aipol_mj.model import TransitionModel
from aipol_mj.suite.environment import seed_task

_ROOT = Path(__file__).resolve().parents[1]
_UP_STEPS = 3  # consecutive up steps that make the pendulum's success


# The best achievable on the mountain car ---------------------------------------------------


class CarOptimum:
    """Fewest steps to the goal from a start, by search over bang-bang controls with the model.

    Minimum-time control of the car under a bounded force is bang-bang, and from rest in the
    valley it takes a few swings: full force one way, then the other, switching a few times.
    The search tries every sequence of up to ``switches`` switches on a coarse grid of
    switching times, then every shift of the best one's switches by up to ``refine`` steps,
    twice; each candidate is played by ``TransitionModel.predict`` (batched, exact), so the
    result is a sequence the car really follows: an upper bound on the optimum, tight when the
    optimum switches at most ``switches`` times (``AIPoL`` switches 3 times here).
    """

    def __init__(self, friction: float, horizon: int = 220, switches: int = 3) -> None:
        self.env = suite.load("mountain_car", "climb", task_kwargs={"friction": friction})
        self.model = TransitionModel(self.env)
        self.horizon, self.switches = horizon, switches
        names = list(self.env.task.ACTION_NAMES)
        self.pushes = (names.index("backward"), names.index("forward"))

    def _sequences(self, first: int, times: np.ndarray) -> np.ndarray:
        """(len(times), horizon) action sequences starting with push ``first``, switching at
        each row's times (a time >= horizon never happens)."""
        steps = np.arange(self.horizon)
        flips = (steps[None, :, None] >= times[:, None, :]).sum(-1) % 2
        other = self.pushes[1] if first == self.pushes[0] else self.pushes[0]
        return np.where(flips == 0, first, other).astype(np.intp)

    def _steps(self, state: np.ndarray, sequences: np.ndarray) -> np.ndarray:
        """Steps to the goal of each sequence (horizon + 1 if it never gets there)."""
        out = []
        for chunk in np.array_split(sequences, max(1, len(sequences) // 300)):
            goal = self.model.predict(state, chunk).goal_reached
            out.append(np.where(goal.any(1), goal.argmax(1) + 1, self.horizon + 1))
        return np.concatenate(out)

    def steps_from(self, seed: int, coarse: int = 10, refine: int = 5) -> int:
        env = self.env
        seed_task(env, seed)
        env.reset()
        state = self.model.get_state()
        never = self.horizon  # a switch time that never comes
        grid = list(range(coarse, self.horizon, coarse))
        rows = [
            sorted(c) + [never] * (self.switches - len(c))
            for k in range(self.switches + 1)
            for c in itertools.combinations(grid, k)
        ]
        candidates = [(first, np.array(rows)) for first in self.pushes]
        best = (self.horizon + 1, None, None)
        for first, times in candidates:
            steps = self._steps(state, self._sequences(first, times))
            k = int(np.argmin(steps))
            best = min(best, (int(steps[k]), first, times[k]), key=lambda b: b[0])
        for width in (refine, 2):
            steps_now, first, times = best
            if first is None:
                break
            offsets = range(-width, width + 1)
            shifts = np.array(list(itertools.product(offsets, repeat=self.switches)))
            shifted = np.sort(np.clip(times[None, :] + shifts, 1, never), axis=1)
            steps = self._steps(state, self._sequences(first, shifted))
            k = int(np.argmin(steps))
            if steps[k] < steps_now:
                best = (int(steps[k]), first, shifted[k])
        return best[0]


# The best achievable on the pendulum --------------------------------------------------------


class PendulumOptimum:
    """Earliest time to up from a start from which the pole then stays up, by exact search.

    A breadth-first search over the three torques through the MJCF pendulum (batched
    ``mujoco.rollout``, the env's own integrator and control step): the states reached after
    each control step are binned on a (theta, theta_dot) grid of ``bins`` cells, one state
    kept per cell and streak of up steps (capped at 3), so the frontier stays a few thousand
    states while every kept state is one the pendulum really reaches. The criterion is the
    evaluation's: the run must end in a run of 3 or more up steps (|theta| < pi/4), however it
    began. So the answer is the first depth where a branch completes 3 up steps in a row and
    can then stay up for every step to the episode's end (the same search, kept inside the
    up set); a branch that is up 3 steps and cannot stay up is not dropped, since it may fall,
    swing round and come up again (a fast start that is up at once). Only the branches that
    just completed 3 up steps are checked: a longer up run stays up to the end only if its
    third step can. Pruning by cells may drop the optimal branch, so the result is achievable
    (an upper bound on the optimum), tight as the grid refines (on the standard start: 4.40 s
    with ``bins`` 120, 4.35 s with 240 and with 480).

    ``time_to_up`` counts from the first state of the up run that lasts, as
    ``aipol_mj.experiments.evaluation`` does for the agent.
    """

    def __init__(
        self, start: str = "default", bins: int = 360, max_speed: float = 12.0,
        time_limit: float = 20.0,
    ) -> None:
        import mujoco

        self.env = suite.load(
            "pendulum", "swingup", task_kwargs={"start": start, "time_limit": time_limit}
        )
        physics = self.env.physics
        self._mujoco = mujoco
        self._model = physics.model.ptr
        self._data = mujoco.MjData(self._model)
        self.n_sub_steps = int(round(self.env.control_timestep() / physics.timestep()))
        self.steps = int(round(time_limit / self.env.control_timestep()))
        self.bins, self.max_speed = bins, max_speed
        self._torques = np.asarray(self.env.task.actions, dtype=float)  # (3, 1) ctrl rows

    def _expand(self, states: np.ndarray) -> np.ndarray:
        """(3 B, 3) fullphysics states one control step after each state under each torque."""
        from mujoco import rollout

        n = len(states)
        starts = np.repeat(states, len(self._torques), axis=0)
        ctrl = np.tile(self._torques, (n, 1))[:, None, :].repeat(self.n_sub_steps, axis=1)
        out, _ = rollout.rollout(self._model, self._data, starts, np.ascontiguousarray(ctrl))
        return out[:, -1]

    def _cells(self, states: np.ndarray) -> np.ndarray:
        theta = np.angle(np.exp(1j * states[:, 1]))
        i = np.floor((theta + np.pi) / (2 * np.pi) * self.bins).astype(np.int64)
        speed = np.clip(states[:, 2], -self.max_speed, self.max_speed * (1 - 1e-9))
        j = np.floor((speed + self.max_speed) / (2 * self.max_speed) * self.bins).astype(np.int64)
        return i * self.bins + j

    @staticmethod
    def _up(states: np.ndarray) -> np.ndarray:
        return np.cos(states[:, 1]) > np.cos(np.pi / 4)

    def _stays_up(self, states: np.ndarray, steps: int) -> bool:
        """Whether some of the (up) ``states`` can stay up for ``steps`` more control steps."""
        for _ in range(steps):
            states = self._expand(states)
            states = states[self._up(states)]
            if not len(states):
                return False
            states = states[np.unique(self._cells(states), return_index=True)[1]]
        return True

    def time_to_up(self, seed: int = 0) -> float:
        """Seconds from the start (seeded by ``seed``) to the first state of the earliest up
        run of 3 control steps that can last to the episode's end; inf if no action sequence
        ends the episode up."""
        seed_task(self.env, seed)
        self.env.reset()
        data = self.env.physics.data
        frontier = np.array([[data.time, data.qpos[0], data.qvel[0]]])
        # Up states in a row, capped at 3; the start counts (dm_control's reset runs
        # task.after_step).
        streak = self._up(frontier).astype(np.int64)
        n_torques = len(self._torques)
        for depth in range(1, self.steps + 1):
            states = self._expand(frontier)
            before = np.repeat(streak, n_torques)
            streak = np.where(self._up(states), np.minimum(before + 1, _UP_STEPS), 0)
            # Runs that complete 3 up steps now: the task's success, if the run lasts.
            fresh = (streak == _UP_STEPS) & (before == _UP_STEPS - 1)
            if fresh.any() and self._stays_up(states[fresh], self.steps - depth):
                return (depth - _UP_STEPS + 1) * self.env.control_timestep()
            keep = np.unique(self._cells(states) * (_UP_STEPS + 1) + streak, return_index=True)[1]
            frontier, streak = states[keep], streak[keep]
        return float("inf")


# Reporting ----------------------------------------------------------------------------------


def _stats(records, key):
    values = [r[key] for r in records if r.get(key) is not None]
    return (np.mean(values), np.median(values)) if values else (float("nan"), float("nan"))


def _line(label: str, text: str) -> None:
    print(f"  {label:<52} {text}", flush=True)


def _trials(domain, config, runs, task_kwargs=None, max_steps=None, jobs=1):
    task = suite.TASKS_BY_DOMAIN[domain][0]
    started = time.perf_counter()
    result = run_trials(
        domain, task, config, runs, task_kwargs=task_kwargs, max_steps=max_steps, n_jobs=jobs,
        progress=True,
    )
    result["wall_seconds"] = time.perf_counter() - started
    return result


def _training(label: str, result) -> None:
    seconds = [r["train_seconds"] for r in result["runs"]]
    _line(f"{label}: training time (CDs and fits)",
          f"median {np.median(seconds):.2f} s, max {np.max(seconds):.2f} s")


def mountain_car(runs: int, jobs: int, report: dict) -> None:
    print("Mountain car, friction 0.01", flush=True)
    config = AIPoLConfig.for_domain("mountain_car")
    based = _trials("mountain_car", config, runs, {"friction": 0.01}, jobs=jobs)
    optimum = CarOptimum(0.01)
    best = [optimum.steps_from(r["seed"]) for r in based["runs"]]
    steps = [r["steps"] for r in based["runs"]]
    successes = sum(r["success"] for r in based["runs"])
    ratio = np.mean(steps) / np.mean(best)
    _line("model-based, 1 CD x 1,000: runs reaching the goal", f"{successes} / {runs}")
    _line("model-based: mean steps to the goal",
          f"{np.mean(steps):.1f} (median {np.median(steps):.0f})")
    _line("best achievable (bang-bang search, same starts): mean steps",
          f"{np.mean(best):.1f} (min {np.min(best)}, max {np.max(best)})")
    _line("ratio AIPoL / best (target <= 1.3)", f"{ratio:.3f}")
    _training("model-based", based)
    free_config = AIPoLConfig.for_domain("mountain_car", model_free=True)
    free = _trials("mountain_car", free_config, runs, {"friction": 0.01}, jobs=jobs)
    free_successes = sum(r["success"] for r in free["runs"])
    _line(f"model-free, {free_config.q.constraints} constraints: runs reaching the goal",
          f"{free_successes} / {runs} (target >= {int(np.ceil(0.9 * runs))})")
    _line("model-free: mean steps (successful runs)",
          f"{np.mean([r['steps'] for r in free['runs'] if r['success']] or [np.nan]):.1f}")
    _training("model-free", free)
    report["mountain_car"] = {
        "model_based": based, "best_steps": best,
        "ratio": ratio, "model_free": free,
    }


def _pendulum_control(config: AIPoLConfig, runs: int) -> list[dict]:
    """The control: the same planner on a constant U, from the standard start."""
    from aipol_mj.experiments import pendulum

    job = {"agent": config.to_flat(), "control": True}
    return [pendulum.run(job, seed) for seed in range(runs)]


def pendulum(runs: int, jobs: int, report: dict, quick: bool = False) -> None:
    print("Pendulum swing-up", flush=True)
    config = AIPoLConfig.for_domain("pendulum")
    result = _trials("pendulum", config, runs, jobs=jobs)
    successes = sum(r["success"] for r in result["runs"])
    up_mean, up_median = _stats(result["runs"], "time_to_up")
    best = PendulumOptimum(bins=120 if quick else 240).time_to_up()
    _line(f"{config.cd.n_cds} CDs x {config.cd.length} ({config.cd.generator}): up and staying up",
          f"{successes} / {runs} (target {runs} / {runs})")
    _line("time to the up-state (paper: about 3 s)",
          f"mean {up_mean:.2f} s, median {up_median:.2f} s")
    _line("best achievable (exact search, same start)", f"{best:.2f} s")
    _line("ratio AIPoL median / best (target <= 1.2)", f"{up_median / best:.3f}")
    _training("model-based", result)
    control = _pendulum_control(config, runs)
    _line("control (constant U, same planner): up and staying up",
          f"{sum(r['success'] for r in control)} / {runs}")
    report["pendulum"] = {"standard": result, "best_time_to_up": best, "control": control}
    for start, count in (("target", runs), ("uniform", 2 * runs)):
        other = _trials("pendulum", config, count, {"start": start}, jobs=jobs)
        optimum = PendulumOptimum(start=start, bins=120)
        feasible = [np.isfinite(optimum.time_to_up(r["seed"])) for r in other["runs"]]
        won = [r["success"] for r in other["runs"]]
        feasible_won = sum(w for w, f in zip(won, feasible, strict=True) if f)
        _line(f"start '{start}': up and staying up",
              f"{sum(won)} / {count}; {feasible_won} / "
              f"{sum(feasible)} of the starts where some action sequence can (target >= 90 %)")
        report["pendulum"][start] = {"runs": other, "feasible": feasible}


def _bicycle_trials(model: str, config: AIPoLConfig, runs: int, steps: int, control: bool,
                    jobs: int) -> list[dict]:
    """``runs`` runs (seeds 0..runs-1) of ``bicycle_cds.run`` on one bicycle."""
    from joblib import Parallel, delayed

    from aipol_mj.experiments import bicycle_cds

    job = {"steps": steps, "model": model, "control": control, "agent": config.to_flat()}
    if jobs == 1:
        return [bicycle_cds.run(job, seed) for seed in range(runs)]
    return list(Parallel(n_jobs=jobs)(
        delayed(bicycle_cds.run)(job, seed) for seed in range(runs)
    ))


def _bicycle_line(label: str, records: list[dict], steps: int, target: str = "") -> dict:
    balanced = [r["steps_balanced"] for r in records]
    successes = sum(r["success"] and r["steps"] >= steps for r in records)
    _line(f"{label}: runs balancing", f"{successes} / {len(records)}{target}")
    _line("  steps balanced", f"mean {np.mean(balanced):.0f}, median {np.median(balanced):.0f}, "
          f"min {np.min(balanced)}; decision median "
          f"{np.median([r['decision_us'] for r in records]):.0f} us; training max "
          f"{np.max([r['train_seconds'] for r in records]):.2f} s")
    return {"successes": successes, "runs": records}


def bicycle(runs: int, steps: int, free_runs: int, jobs: int, report: dict) -> None:
    """The bicycle targets on both bicycles (the suite's MuJoCo one, the paper's own), each
    recipe beside its control (the same planner with a constant U)."""
    print(f"Bicycle, {steps:,} steps", flush=True)
    default = AIPoLConfig.for_domain("bicycle")
    table_1 = AIPoLConfig.for_domain("bicycle", paper=True)
    target = f" (target >= {int(np.ceil(0.95 * runs))})"
    cells = [
        ("defaults", default, False, runs, target),
        ("defaults, constant U (control)", default, True, runs,
         f" (target <= {int(0.05 * runs)})"),
        ("Table 1: 20 CDs x 5 from random starts", table_1, False, runs, ""),
        ("Table 1, 1 CD x 5 from equilibrium",
         AIPoLConfig.for_domain("bicycle", paper=True, n_cds=1, cd_length=5, cd_start="target"),
         False, runs, ""),
        (f"model-free, {default.to_flat()['q_constraints']} constraints",
         AIPoLConfig.for_domain("bicycle", model_free=True), False, free_runs, ""),
    ]
    report["bicycle"] = {}
    for model in ("mujoco", "reference"):
        name = {"mujoco": "MuJoCo bicycle", "reference": "paper's bicycle"}[model]
        for label, config, control, count, goal in cells:
            started = time.perf_counter()
            records = _bicycle_trials(model, config, count, steps, control, jobs)
            report["bicycle"][f"{model}: {label}"] = _bicycle_line(
                f"{name}, {label}", records, steps, goal)
            _line("  wall time", f"{time.perf_counter() - started:.0f} s")


def decision_cost(domains) -> None:
    """Runs ``benchmarks/decision_cost.py`` (a script of its own) on ``domains``."""
    print("Decision cost (target: <= 3 x the raw physics of the branches)", flush=True)
    script = _ROOT / "benchmarks" / "decision_cost.py"
    subprocess.run([sys.executable, str(script), "--repeats", "5", "--domains", *domains],
                   check=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer runs, shorter episodes")
    parser.add_argument(
        "--only", nargs="+", default=["mountain_car", "pendulum", "bicycle", "decision_cost"],
        choices=["mountain_car", "pendulum", "bicycle", "decision_cost"],
    )
    parser.add_argument("--jobs", type=int, default=1, help="worker processes for the runs")
    parser.add_argument("--bicycle-runs", type=int, default=None,
                        help="runs per bicycle cell (default 100; --quick: 10)")
    parser.add_argument("--bicycle-steps", type=int, default=None,
                        help="steps a bicycle run must balance (default 30,000; --quick: 3,000)")
    parser.add_argument("--json", type=Path, default=None, help="write every record here")
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore", module="aipol_mj.ranking")
    report: dict = {}
    if "mountain_car" in args.only:
        mountain_car(5 if args.quick else 20, args.jobs, report)
    if "pendulum" in args.only:
        pendulum(3 if args.quick else 10, args.jobs, report, quick=args.quick)
    if "bicycle" in args.only:
        runs = args.bicycle_runs or (10 if args.quick else 100)
        steps = args.bicycle_steps or (3000 if args.quick else 30_000)
        bicycle(runs, steps, min(runs, 5 if args.quick else 20), args.jobs, report)
    if "decision_cost" in args.only:
        decision_cost(["mountain_car", "pendulum", "bicycle"])
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=1, default=float))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
