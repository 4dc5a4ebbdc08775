"""Your own MJCF task, AIPoL-ready: a pole on a motorised hinge, swung up and held upright.

The README's recipe as a complete script: an MJCF model, a dm_control ``base.Task`` with its
observation and reward, the function that puts the physics in the good state (where the
counter-demonstrations start), `AIPoLTask` around them, then an agent trained and played for
one episode beside the same planner on a constant U (the control that shows what the learned
U contributes)::

    python examples/my_mjcf_task.py                   # train, play, print the returns
    python examples/my_mjcf_task.py --video pole.mp4  # and film the episode

The motor's torque (1 N m) is below gravity's pull on the pole at the horizontal (1.2 N m), so
the pole must be swung up; the hinge is damped, so a counter-demonstration from upright loses
energy as it goes and its time order ranks the states by value.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

# isort: off
import aipol_mj  # noqa: F401  (first: it selects off-screen rendering before dm_control loads)
# isort: on
import numpy as np
from dm_control import mujoco
from dm_control.rl import control
from dm_control.suite import base

from aipol_mj import render
from aipol_mj.aipol import AIPoL, AIPoLConfig
from aipol_mj.experiments.evaluation import constant_pseudo_value, run_episode
from aipol_mj.suite.dm_control_tasks import AIPoLTask

MY_MJCF = """
<mujoco model="hinged pole">
  <option timestep="0.01"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <headlight ambient=".4 .4 .4" diffuse=".6 .6 .6"/>
  </visual>
  <worldbody>
    <light pos="0 -1 2" dir="0 1 -1"/>
    <camera name="front" pos="0 -1.6 0.1" xyaxes="1 0 0 0 0 1"/>
    <geom type="plane" pos="0 0 -0.7" size="1 1 0.1" rgba=".3 .35 .4 1"/>
    <body name="pole">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.05"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.03" mass="0.5" rgba=".9 .5 .1 1"/>
    </body>
  </worldbody>
  <actuator><motor joint="hinge" gear="1" ctrlrange="-1 1" ctrllimited="true"/></actuator>
</mujoco>
"""


class SwingUp(base.Task):
    """Swing the pole up and hold it: reward 1 when the pole is within 0.2 rad of upright.

    Observations: ``orientation`` (cos, sin of the angle from upright), ``velocity`` (rad/s).
    Starts hanging down, at rest.
    """

    def initialize_episode(self, physics) -> None:
        physics.data.qpos[0] = np.pi + 0.05 * self.random.randn()
        physics.data.qvel[0] = 0.0
        super().initialize_episode(physics)

    def get_observation(self, physics) -> dict[str, np.ndarray]:
        angle = physics.data.qpos[0]
        return {
            "orientation": np.array([np.cos(angle), np.sin(angle)]),
            "velocity": physics.data.qvel.copy(),
        }

    def get_reward(self, physics) -> float:
        return float(np.cos(physics.data.qpos[0]) > np.cos(0.2))


def upright(physics, random: np.random.RandomState) -> None:
    """The good state, where counter-demonstrations start: upright, at rest, nudged."""
    physics.data.qpos[0] = 0.01 * random.uniform(-1, 1)
    physics.data.qvel[0] = 0.0


def make_env(seed: int = 0, seconds: float = 10.0) -> control.Environment:
    """The task as an AIPoL-ready dm_control environment (control step 0.05 s)."""
    physics = mujoco.Physics.from_xml_string(MY_MJCF)
    task = AIPoLTask(
        SwingUp(random=seed), physics, target=upright, name=("my_pole", "swingup"),
        # Typical range of (cos, sin, angular velocity), for scaling the agent's features.
        bounds=((-1.0, -1.0, -10.0), (1.0, 1.0, 10.0)),
        symmetry=(1.0, -1.0, -1.0),  # mirrored about the vertical
    )
    return control.Environment(physics, task, time_limit=seconds, n_sub_steps=5)


#: 10 CDs of 200 states from upright under the neutral action, each also added mirrored (the
#: task's symmetry); a Gaussian RankSVM. Without the mirror, 5 of 6 seeds swing up (0-5).
CONFIG = AIPoLConfig.from_flat(n_cds=10, cd_length=200, u_C=1.0, u_gamma=5.0, cd_mirror=True)


def main(argv: Sequence[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seconds", type=float, default=10.0, help="episode length")
    parser.add_argument("--video", default=None, help="MP4 of the trained agent's episode")
    args = parser.parse_args(argv)

    env = make_env(args.seed, args.seconds)
    agent = AIPoL(CONFIG).fit(env, seed=args.seed)
    learned = run_episode(agent, env, seed=args.seed)
    print(f"AIPoL: return {learned['return']:.0f} of {learned['steps']} steps "
          f"(training {agent.fit_seconds_['total']:.1f} s)")
    if args.video:
        label = render.episode_label("my_pole/swingup, AIPoL")
        print(f"wrote {render.record_video(env, agent.policy, args.video, label=label)}")

    control_agent = AIPoL(CONFIG).fit(env, seed=args.seed)
    control_agent.set_pseudo_value(constant_pseudo_value)
    constant = run_episode(control_agent, env, seed=args.seed)
    print(f"control, the same planner on a constant U: return {constant['return']:.0f}")
    return {"aipol": learned["return"], "control": constant["return"]}


if __name__ == "__main__":
    main()
