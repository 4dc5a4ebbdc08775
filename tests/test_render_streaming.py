"""Videos stream their frames to ffmpeg (bounded memory), and rendering before torch works."""

import importlib.util
import os
import subprocess
import sys

import imageio_ffmpeg
import mediapy
import numpy as np
import pytest

from aipol_mj import render, suite


class _Writer:
    """A stand-in for mediapy's VideoWriter that records when frames arrive."""

    log: list = []

    def __init__(self, path, shape, **kwargs):
        self.shape = shape

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def add_image(self, image):
        _Writer.log.append(("frame", image.shape))


def test_frames_reach_the_writer_as_they_are_rendered(tmp_path, monkeypatch):
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    _Writer.log = []
    monkeypatch.setattr(mediapy, "VideoWriter", _Writer)
    inner = render.render_frame

    def rendering(*args, **kwargs):
        _Writer.log.append(("render",))
        return inner(*args, **kwargs)

    monkeypatch.setattr(render, "render_frame", rendering)
    monkeypatch.setattr(os, "replace", lambda *a: None)  # the fake writer writes no file
    render.record_video(env, render.named_policy(env, "neutral"), tmp_path / "v.mp4",
                        seconds=0.2, width=32, height=32)
    kinds = [entry[0] for entry in _Writer.log]
    assert kinds.count("frame") == 11  # the reset frame and 10 steps
    # each frame is handed over before the next one is rendered: none is kept
    assert kinds == ["render", "frame"] * 11


def test_a_streamed_episode_is_the_video(tmp_path):
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    frames = render.episode_frames(env, render.named_policy(env, "random"), seconds=1.0,
                                   width=64, height=48)
    assert not isinstance(frames, np.ndarray)  # an iterator: nothing rendered yet
    path = render.write_video(tmp_path / "car.mp4", frames, fps=50)
    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    assert mediapy.read_video(path).shape == (51, 48, 64, 3)
    assert [p.name for p in tmp_path.iterdir()] == ["car.mp4"]  # no temporary file left


def test_a_failure_midway_leaves_no_partial_video(tmp_path):
    def frames():
        yield np.zeros((16, 16, 3), np.uint8)
        raise RuntimeError("the episode failed")

    with pytest.raises(RuntimeError, match="failed"):
        render.write_video(tmp_path / "x.mp4", frames(), fps=10)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="first one's size"):
        render.write_video(tmp_path / "y.mp4",
                           [np.zeros((16, 16, 3), np.uint8), np.zeros((8, 8, 3), np.uint8)], 10)
    assert list(tmp_path.iterdir()) == []


_RENDER_THEN_TORCH = """
import sys
from aipol_mj import render, suite
env = suite.load("pendulum", "swingup", task_kwargs={"random": 0})
env.reset()
if sys.argv[1] == "render_frame":
    render.render_frame(env, 0, 64, 48)
else:
    env.physics.render(48, 64)  # as the gymnasium env renders
import torch
torch.optim.Adam(torch.nn.Linear(2, 2).parameters())  # as SB3's PPO builds its optimiser
import torch._dynamo
print("trained")
"""


@pytest.mark.skipif(importlib.util.find_spec("torch") is None,
                    reason="torch is not installed: the render-then-train order needs it")
@pytest.mark.parametrize("how", ["render_frame", "physics"])
def test_render_then_torch_does_not_crash(how):
    # Mesa's LLVM (loaded by EGL at the first render) then triton's (torch._dynamo's) was a
    # SIGSEGV; the suite loads triton, where installed, before the first render.
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY")}
    env.update(PYTHONWARNINGS="ignore")
    result = subprocess.run([sys.executable, "-c", _RENDER_THEN_TORCH, how],
                            capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 0, (result.returncode, result.stderr[-2000:])
    assert result.stdout.strip().endswith("trained")
