"""Why an acrobot swing-up training fails: U against the acrobot's energy, and the same U
played by stronger planners and from another training's start.

    python agents/acrobot_diagnosis.py u 0-11                # U's ranking, per training
    python agents/acrobot_diagnosis.py play 4 --planner segments=20 sequences=96
    python agents/acrobot_diagnosis.py play 4 --start 1      # training 4's U from seed 1's start
    python agents/acrobot_diagnosis.py u 0-3 --variant len1000   # agents/acrobot_screen.py's
    python agents/acrobot_diagnosis.py start 0-11            # each start's energy

``u``: per training seed (the acrobot's recipe, ``AIPoLConfig.for_domain``, or ``--variant``),
Spearman's rho of U against the mechanical energy (MuJoCo's) over 4,000 states (both angles
uniform, angular velocities of 3 rad/s spread), the same over the states with the energy
below upright's (where the swing-up passes) and below 0.3 of it (the bottom), against its
potential and kinetic parts, the share of the states above U at upright at rest (0: U's
maximum at the goal), and the energy of U's best state. ``start``: each seed's start (its
joint angles) and its energy. The energy is a diagnostic here only; the agent never reads it.

``play``: one episode of training ``seed``'s U from ``--start``'s start (default: its own),
with the planner's options overridden by ``--planner`` (``--oracle``: U = -|E - E_up|, the
energy's distance to upright's, to see what the planner does with an energy-shaped U); the
return, the highest energy reached (in units of upright's) and the steps with the tip within
0.2 m of the target.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import mujoco
import numpy as np
from scipy.stats import spearmanr

from aipol_mj.experiments.scripts import run_script
from aipol_mj.scripts import parse_seeds

TASK = ("dm_control/acrobot", "swingup")


def _env(seed: int):
    from aipol_mj import suite

    env = suite.load(*TASK, task_kwargs={"random": seed})
    env.physics.model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    return env


def energy(physics, parts: bool = False):
    """Potential plus kinetic energy of the physics' current state (MuJoCo's); with
    ``parts`` the two apart."""
    mujoco.mj_energyPos(physics.model.ptr, physics.data.ptr)
    mujoco.mj_energyVel(physics.model.ptr, physics.data.ptr)
    return physics.data.energy.copy() if parts else float(physics.data.energy.sum())


def _reference(env) -> tuple[float, float, np.ndarray]:
    """The energy hanging and upright at rest, and upright's flat observation."""
    from aipol_mj.suite.environment import flat_observation

    physics = env.physics
    levels = []
    for angle in (np.pi, 0.0):
        with physics.reset_context():
            physics.data.qpos[:] = [angle, 0.0]
            physics.data.qvel[:] = 0.0
        levels.append(energy(physics))
    return levels[0], levels[1], flat_observation(env)


def random_states(env, seed: int, count: int = 4000):
    """Flat observations and (potential, kinetic) energies of ``count`` states: both angles
    uniform, both angular velocities normal with a 3 rad/s spread."""
    from aipol_mj.suite.environment import flat_observation

    rng = np.random.default_rng(seed)
    rows, energies = [], []
    for _ in range(count):
        with env.physics.reset_context():
            env.physics.data.qpos[:] = rng.uniform(-np.pi, np.pi, 2)
            env.physics.data.qvel[:] = rng.normal(0.0, 3.0, 2)
        rows.append(flat_observation(env))
        energies.append(energy(env.physics, parts=True))
    return np.array(rows), np.array(energies)


def config(variant: str | None, planner: dict | None = None):
    """The AIPoLConfig of an ``agents/acrobot_screen.py`` variant (None: the recipe), its
    planner's options updated by ``planner``."""
    import acrobot_screen

    from aipol_mj.aipol import AIPoLConfig

    fields = None if variant is None else acrobot_screen.variant_fields(variant)
    if fields is None:
        options = dict(AIPoLConfig.for_domain(*TASK[:1], task=TASK[1]).to_dict()["planner"])
        options.pop("name")
        return AIPoLConfig.for_domain(TASK[0], task=TASK[1],
                                      planner_options={**options, **(planner or {})})
    if planner:
        fields["planner_options"] = {**fields["planner_options"], **planner}
    return AIPoLConfig.from_record(fields)


def u_line(seed: int, states, variant: str | None) -> str:
    from aipol_mj.aipol import AIPoL

    env = _env(seed)
    agent = AIPoL(config(variant)).fit(env, seed=seed)
    low, up, upright = _reference(env)
    rows, parts = states
    energies = parts.sum(axis=1)
    u = agent.pseudo_value(rows)
    rho_parts = [spearmanr(u, part).statistic for part in parts.T]
    below = energies < up
    rho = spearmanr(u, energies).statistic
    rho_below = spearmanr(u[below], energies[below]).statistic
    bottom = energies < low + 0.3 * (up - low)
    rho_bottom = spearmanr(u[bottom], energies[bottom]).statistic
    u_up = float(agent.pseudo_value(upright[None])[0])
    share = float(np.mean(u > u_up))
    best = int(np.argmax(u))
    return (f"seed {seed}: rho(U, E) {rho:.2f}, below upright {rho_below:.2f}, below 0.3 x "
            f"upright's {rho_bottom:.2f} ({bottom.sum()} states), potential "
            f"{rho_parts[0]:.2f}, kinetic {rho_parts[1]:.2f}; states above "
            f"U(upright) {share:.3f}; U's best state at E {(energies[best] - low) / (up - low):.2f}"
            f" x upright's")


def energy_value(agent, env):
    """A U of the energy's distance to upright's, -|E - E_up|, on the agent's feature rows
    (the oracle a planner would need, for the diagnosis only)."""
    features = agent.features_
    span = features.high - features.low
    data = mujoco.MjData(env.physics.model.ptr)
    model = env.physics.model.ptr
    low, up, _ = _reference(env)

    def value(rows: np.ndarray) -> np.ndarray:
        observations = features.low + rows * span  # the flat observations back
        out = np.empty(len(rows))
        for k, (h1, h2, v1, v2, w1, w2) in enumerate(observations):
            first = np.arctan2(h1, v1)
            data.qpos[:] = [first, np.arctan2(h2, v2) - first]
            data.qvel[:] = [w1, w2]
            mujoco.mj_fwdPosition(model, data)  # the mass matrix too, for the kinetic part
            mujoco.mj_energyPos(model, data)
            mujoco.mj_energyVel(model, data)
            out[k] = -abs(data.energy.sum() - up)
        return out

    return value


def play(seed: int, start: int, planner: dict, variant: str | None,
         oracle: bool = False) -> str:
    from aipol_mj.aipol import AIPoL
    from aipol_mj.suite.environment import seed_task

    env = _env(start)
    agent = AIPoL(config(variant, planner)).fit(env, seed=seed)
    if oracle:
        agent.set_pseudo_value(energy_value(agent, env))
    low, up, _ = _reference(env)
    seed_task(env, start)
    step, total, peak, near, started = env.reset(), 0.0, 0.0, 0, time.process_time()
    while not step.last():
        step = env.step(agent.actions_[agent.act_now()])
        total += step.reward
        peak = max(peak, (energy(env.physics) - low) / (up - low))
        near += env.physics.named.data.site_xpos["tip"][2] > 3.8
    cpu = (time.process_time() - started) / 1000 * 1e3
    return (f"{'oracle U' if oracle else 'U'} of seed {seed} from start {start}, planner "
            f"{planner or 'recipe'}: return "
            f"{total:.1f}, peak energy {peak:.2f} x upright's, tip high {near} steps, "
            f"{cpu:.1f} ms cpu/step")


def start_line(seed: int) -> str:
    from aipol_mj.suite.environment import seed_task

    env = _env(seed)
    low, up, _ = _reference(env)
    seed_task(env, seed)
    env.reset()
    angles = ", ".join(f"{q:.2f}" for q in env.physics.data.qpos)
    return (f"start {seed}: angles ({angles}) rad, energy "
            f"{(energy(env.physics) - low) / (up - low):.2f} x upright's")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=("u", "play", "start"))
    parser.add_argument("seeds")
    parser.add_argument("--start", type=int, default=None)
    parser.add_argument("--planner", nargs="*", default=[], help="name=value, ints")
    parser.add_argument("--variant", default=None, help="agents/acrobot_screen.py's")
    parser.add_argument("--oracle", action="store_true",
                        help="play: U = -|E - E_up| instead of the fitted U")
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore", module="aipol_mj")
    sys.path.insert(0, str(Path(__file__).parent))
    if args.command == "u":
        states = random_states(_env(0), 0)
        for seed in parse_seeds(args.seeds):
            print(u_line(seed, states, args.variant), flush=True)
        return 0
    if args.command == "start":
        for seed in parse_seeds(args.seeds):
            print(start_line(seed), flush=True)
        return 0
    planner = {k: int(v) for k, v in (item.split("=") for item in args.planner)}
    for seed in parse_seeds(args.seeds):
        start = seed if args.start is None else args.start
        print(play(seed, start, planner, args.variant, args.oracle), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
