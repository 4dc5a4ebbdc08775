"""Off-screen rendering, video files and the video command."""

import os
import subprocess
import sys

import imageio_ffmpeg
import mediapy
import numpy as np
import pytest

from aipol_mj import cli, render, suite
from aipol_mj.suite.environment import camera_names


def _read(path):
    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    return mediapy.read_video(path)


def test_frame_is_uint8_of_the_requested_size():
    env = suite.load("pendulum", "swingup")
    env.reset()
    frame = render.render_frame(env, "fixed", width=128, height=96)
    assert frame.shape == (96, 128, 3) and frame.dtype == np.uint8
    assert frame.std() > 0


@pytest.mark.parametrize("domain_task", suite.ALL_TASKS, ids="/".join)
def test_cameras_see_different_views(domain_task):
    env = suite.load(*domain_task, task_kwargs={"random": 0})
    env.reset()
    frames = [render.render_frame(env, c, 64, 48) for c in camera_names(env.physics)]
    assert len(frames) >= 2
    assert not np.array_equal(frames[0], frames[1])


def test_video_is_written_and_read_back(tmp_path):
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    path = render.record_video(
        env, render.named_policy(env, "random"), tmp_path / "car.mp4", seconds=1.0,
        width=160, height=120,
    )
    video = _read(path)
    assert video.shape == (51, 120, 160, 3)  # the reset frame and 50 control steps
    assert video.metadata.fps == pytest.approx(50)
    assert np.abs(video[0].astype(int) - video[-1].astype(int)).mean() > 0.1


def test_fast_tasks_keep_every_kth_frame(tmp_path):
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    frames = render.render_episode(
        env, render.named_policy(env, "neutral"), seconds=0.2, every=5, width=32, height=32
    )
    assert len(frames) == 3  # the reset frame and steps 5 and 10


def test_cli_video(tmp_path):
    out = tmp_path / "pendulum.mp4"
    code = cli.main(
        ["video", "pendulum", "swingup", "--policy", "neutral", "--out", str(out),
         "--seconds", "0.5", "--camera", "follow", "--width", "64", "--height", "48"]
    )
    assert code == 0
    assert _read(out).shape == (11, 48, 64, 3)


def test_bad_camera_policy_and_size_raise(tmp_path, capsys):
    env = suite.load("pendulum", "swingup")
    with pytest.raises(ValueError, match="'fixed', 'follow'"):
        render.render_frame(env, "overhead")
    with pytest.raises(ValueError, match="even"):
        render.render_frame(env, 0, width=63, height=48)
    with pytest.raises(ValueError, match="'random', 'neutral'"):
        render.named_policy(env, "clever")
    assert cli.main(["video", "pendulum", "swingup", "--camera", "overhead", "--out",
                     str(tmp_path / "x.mp4")]) == 2
    assert "valid: 'fixed', 'follow'" in capsys.readouterr().err


def test_missing_gl_context_says_what_to_set(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    env.update(DISPLAY=":999", PYTHONWARNINGS="ignore")  # a display that doesn't exist: GLFW fails
    result = subprocess.run(
        [sys.executable, "-m", "aipol_mj.cli", "video", "pendulum", "swingup",
         "--out", str(tmp_path / "x.mp4"), "--seconds", "0.1"],
        capture_output=True, text=True, env=env, timeout=120,
    )
    assert result.returncode != 0
    assert "MUJOCO_GL=egl" in result.stderr and "libegl1" in result.stderr


_LAZY_GL = """
import os, sys
def loaded():
    maps = open("/proc/self/maps").read()
    return sorted(n for n in ("libEGL", "libLLVM", "swrast_dri") if n in maps)
if sys.argv[1] == "dm_control first":
    import dm_control.suite
import aipol_mj
import gymnasium
from aipol_mj import render, suite
from aipol_mj.aipol import AIPoL
env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
agent = AIPoL.for_domain("mountain_car", n_cds=2, cd_length=20).fit(env, seed=0)
env.reset()
agent.act_now()
gym_env = gymnasium.make("aipol_mj/Pendulum-v0", render_mode="rgb_array")
gym_env.reset(seed=0)
print("before", os.environ.get("MUJOCO_GL"), loaded())
frame = render.render_frame(env, 0, 64, 48)
print("after", os.environ.get("MUJOCO_GL"), loaded(), frame.std() > 0, gym_env.render().std() > 0)
"""


@pytest.mark.parametrize("order", ["aipol_mj first", "dm_control first"])
def test_nothing_loads_egl_or_llvm_before_the_first_render(order):
    # Mesa's LLVM, loaded by EGL at dm_control's import, crashed a later torch/triton import.
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY")}
    env.update(PYTHONWARNINGS="ignore")
    result = subprocess.run([sys.executable, "-c", _LAZY_GL, order], capture_output=True,
                            text=True, env=env, timeout=120)
    assert result.returncode == 0, result.stderr
    before, after = result.stdout.strip().splitlines()[-2:]
    assert before == "before None []"
    # EGL (here Mesa's, with its LLVM; a GPU's own on a GPU machine) once something renders.
    assert after.startswith("after None ['libEGL'") and after.endswith("True True")
