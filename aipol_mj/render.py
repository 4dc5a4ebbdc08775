"""Off-screen rendering of suite episodes, and MP4 export through mediapy.

Rendering needs an OpenGL context without a window: ``MUJOCO_GL=egl`` (the package sets it on a
machine with no display; Mesa's software EGL works without a GPU) or ``MUJOCO_GL=osmesa``.

Videos stream: `record_video` hands each frame to ffmpeg as it is rendered, so an episode of
any length takes the memory of a few frames (`render_episode` still returns them all).
"""

from __future__ import annotations

import numbers
import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import imageio_ffmpeg
import mediapy
import numpy as np
from dm_control.rl import control
from PIL import Image, ImageDraw, ImageFont
from tqdm import tqdm

from aipol_mj.suite import protocol
from aipol_mj.suite.common import load_before_gl
from aipol_mj.suite.environment import (
    camera_names,
    flat_observation,
    neutral_action,
    task_actions,
)
from aipol_mj.validation import validate_choice, validate_number, validate_output_file

Policy = Callable[..., np.ndarray]
#: ``label(env, episode_return) -> lines`` of text drawn on each frame (see `episode_label`).
Label = Callable[[control.Environment, float], list[str]]
NAMED_POLICIES = ("random", "neutral")
MAX_FPS = 50  # videos of faster-stepping tasks keep every k-th frame
#: Video file extensions, and the codec mediapy's ffmpeg writes each with.
VIDEO_CODECS = {
    ".mp4": "h264", ".m4v": "h264", ".mov": "h264", ".mkv": "h264", ".avi": "h264",
    ".webm": "vp9", ".gif": "gif",
}

_GL_HELP = (
    "No OpenGL context could be created for off-screen rendering (MUJOCO_GL={backend!r}). "
    "Set MUJOCO_GL=egl (Debian/Ubuntu packages libegl1 and libgl1-mesa-dri provide EGL, in "
    "software on a machine without a GPU) or MUJOCO_GL=osmesa (package libosmesa6) before "
    "importing aipol_mj."
)


def named_policy(env: control.Environment, name: str, seed: int | None = 0) -> Policy:
    """A dm_control policy (``time_step -> action``) among ``NAMED_POLICIES``.

    ``'neutral'`` always takes the all-zero row of ``task.actions`` (`neutral_action`: no
    torque, no push, no lean); ``'random'`` draws a row uniformly from a generator seeded by
    ``seed``.
    """
    validate_choice("policy", name, NAMED_POLICIES)
    actions = task_actions(env)
    if name == "neutral":
        neutral = actions[neutral_action(actions)]
        return lambda time_step: neutral
    rng = np.random.default_rng(seed)
    return lambda time_step: actions[rng.integers(len(actions))]


def render_frame(
    env: control.Environment, camera: str | int = 0, width: int = 320, height: int = 240
) -> np.ndarray:
    """One uint8 frame (height, width, 3) of ``env`` now, from ``camera``.

    Raises:
      ValueError: for an unknown camera or odd frame size (video codecs need even sizes).
      RuntimeError: when no OpenGL context can be created, with what to install.
    """
    _check_view(env, camera, width, height)
    load_before_gl()  # dm_control's own tasks render here without the suite's physics
    try:
        return env.physics.render(height=height, width=width, camera_id=camera)
    except Exception as error:
        if _is_gl_error(error):
            backend = os.environ.get("MUJOCO_GL", "unset")
            raise RuntimeError(_GL_HELP.format(backend=backend)) from error
        raise


def _check_view(env: control.Environment, camera: str | int, width: int, height: int) -> None:
    cameras = camera_names(env.physics)
    if isinstance(camera, str) and camera not in cameras:
        raise ValueError(f"Unknown camera {camera!r}; valid: {', '.join(map(repr, cameras))}.")
    sizes = (width, height)
    if not all(isinstance(n, numbers.Integral) and not isinstance(n, bool) for n in sizes):
        raise ValueError(f"Frame size must be integers, got {width!r} x {height!r}.")
    if width <= 0 or height <= 0 or width % 2 or height % 2:
        raise ValueError(f"Frame size must be positive and even, got {width} x {height}.")


def _is_gl_error(error: Exception) -> bool:
    text = f"{type(error).__name__} {error}".lower()
    return any(word in text for word in ("opengl", "egl", "glfw", "osmesa"))


def task_status(env: control.Environment) -> str | None:
    """The task's own measure now, in words: 'up' or 'down' (a task with an up-state), 'goal
    reached', 'fallen'; None for a task that declares none (dm_control's)."""
    task = env.task
    if protocol.has_up_state(task):
        return "up" if protocol.steps_up(task) else "down"
    observation = flat_observation(env)[None]
    if protocol.goal_reached(task, observation)[0]:
        return "goal reached"
    if protocol.failed(task, observation)[0]:
        return "fallen"
    return None


def episode_label(title: str) -> Label:
    """A `Label` of three lines: ``title``, the simulated time, the return so far and the
    task's own measure (`task_status`)."""

    def label(env: control.Environment, episode_return: float) -> list[str]:
        status = task_status(env)
        measure = f"return {episode_return:.1f}" + (f"  |  {status}" if status else "")
        return [title, f"t = {env.physics.data.time:.2f} s", measure]

    return label


def draw_label(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    """``frame`` with ``lines`` of white text on a translucent dark box, top left."""
    image = Image.fromarray(frame).convert("RGBA")
    layer = Image.new("RGBA", image.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(layer)
    font = ImageFont.load_default()
    line_height = max(draw.textbbox((0, 0), "Ag", font=font)[3], 10) + 2
    width = max(draw.textlength(line, font=font) for line in lines) if lines else 0
    draw.rectangle((2, 2, 8 + width, 6 + line_height * len(lines)), fill=(0, 0, 0, 140))
    for k, line in enumerate(lines):
        draw.text((5, 4 + k * line_height), line, font=font, fill=(255, 255, 255, 255))
    return np.asarray(Image.alpha_composite(image, layer).convert("RGB"))


def episode_frames(
    env: control.Environment,
    policy: Policy,
    *,
    seconds: float | None = None,
    camera: str | int = 0,
    width: int = 320,
    height: int = 240,
    every: int = 1,
    progress: bool = False,
    label: Label | None = None,
) -> Iterator[np.ndarray]:
    """The frames of one episode of ``env`` under ``policy``, each rendered as it is asked for.

    The episode starts with ``env.reset()`` and runs until it ends or ``seconds`` of simulated
    time have passed; a frame (H, W, 3) uint8 every ``every`` control steps, the first of the
    reset state. With ``label``, each frame carries its lines of text (`episode_label`). The
    arguments are checked here, before the episode starts; the iterator holds no frame but the
    one it yields.
    """
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"every must be a positive number of control steps, got {every!r}.")
    max_steps = None
    if seconds is not None:
        # A video of at least one control step; None runs the episode to its end.
        dt = env.control_timestep()
        seconds = validate_number("seconds", seconds, dt, unit=f"s (one control step, {dt:g} s)")
        max_steps = int(round(seconds / dt))
    _check_view(env, camera, width, height)

    def frames() -> Iterator[np.ndarray]:
        episode_return = 0.0

        def frame() -> np.ndarray:
            image = render_frame(env, camera, width, height)
            return image if label is None else draw_label(image, label(env, episode_return))

        time_step = env.reset()
        yield frame()
        steps = 0
        with tqdm(total=max_steps, desc="render", unit="step", disable=not progress) as bar:
            while not time_step.last() and (max_steps is None or steps < max_steps):
                time_step = env.step(policy(time_step))
                episode_return += float(time_step.reward or 0.0)
                steps += 1
                if steps % every == 0 or time_step.last():
                    yield frame()
                bar.update()

    return frames()


def render_episode(
    env: control.Environment,
    policy: Policy,
    *,
    seconds: float | None = None,
    camera: str | int = 0,
    width: int = 320,
    height: int = 240,
    every: int = 1,
    progress: bool = False,
    label: Label | None = None,
) -> np.ndarray:
    """Runs one episode of ``env`` under ``policy`` and returns its frames (T, H, W, 3) uint8,
    all of them in memory (`episode_frames` yields them one at a time; `record_video`
    streams them to a file).

    The episode starts with ``env.reset()`` and runs until it ends or ``seconds`` of simulated
    time have passed; a frame every ``every`` control steps, the first of the reset state.
    With ``label``, each frame carries its lines of text (`episode_label`).
    """
    return np.stack(list(episode_frames(
        env, policy, seconds=seconds, camera=camera, width=width, height=height, every=every,
        progress=progress, label=label,
    )))


def video_path(path: str | os.PathLike) -> Path:
    """``path`` if its extension names a video format ffmpeg writes here (`VIDEO_CODECS`),
    else a ValueError naming them: ffmpeg chooses the format by the extension alone."""
    path = Path(path)
    if path.suffix.lower() not in VIDEO_CODECS:
        got = f"the extension {path.suffix!r}" if path.suffix else "no extension"
        raise ValueError(
            f"The video file {path} has {got}; valid: {', '.join(VIDEO_CODECS)}."
        )
    return path


def write_video(
    path: str | os.PathLike, frames: np.ndarray | Iterable[np.ndarray], fps: float
) -> Path:
    """Writes uint8 frames (T, H, W, 3), an array or any iterable of (H, W, 3) frames, to the
    video ``path`` (MP4, WebM, GIF, ... by its extension, see `VIDEO_CODECS`) with
    imageio-ffmpeg's ffmpeg; returns the path.

    Each frame goes to ffmpeg as it comes, so an iterable (`episode_frames`) is never held in
    memory. The video is written to ``.<name>.<pid>.tmp<ext>`` beside ``path`` and renamed
    over it once complete: a failure midway leaves no partial video (and the old one, if any).
    """
    path = video_path(path)
    if isinstance(frames, np.ndarray) and (frames.ndim != 4 or frames.shape[-1] != 3):
        raise ValueError(
            f"frames must be uint8 of shape (T, H, W, 3), got {frames.dtype} {frames.shape}."
        )
    iterator = iter(frames)
    first = next(iterator, None)
    if first is None:
        raise ValueError("frames holds no frame; a video needs at least one.")
    first = _check_frame(first, None)
    path.parent.mkdir(parents=True, exist_ok=True)
    # ffmpeg chooses the format by the extension, and mediapy wants '.gif' in lower case.
    temporary = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix.lower()}")
    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    try:
        with mediapy.VideoWriter(
            temporary, first.shape[:2], fps=fps, codec=VIDEO_CODECS[path.suffix.lower()]
        ) as writer:
            writer.add_image(first)
            del first
            for frame in iterator:
                writer.add_image(_check_frame(frame, writer.shape))
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)
    return path


def _check_frame(frame: np.ndarray, shape: tuple[int, int] | None) -> np.ndarray:
    """``frame`` if it is uint8 (H, W, 3), of (H, W) ``shape`` once the first frame set it."""
    frame = np.asarray(frame)
    if frame.ndim != 3 or frame.shape[-1] != 3 or frame.dtype != np.uint8:
        raise ValueError(
            f"frames must be uint8 of shape (T, H, W, 3), got frames of {frame.dtype} "
            f"{frame.shape}."
        )
    if shape is not None and tuple(frame.shape[:2]) != tuple(shape):
        raise ValueError(
            f"Every frame must have the first one's size {tuple(shape)}, got {frame.shape[:2]}."
        )
    return frame


def record_video(
    env: control.Environment,
    policy: Policy,
    path: str | os.PathLike,
    *,
    seconds: float | None = None,
    camera: str | int = 0,
    width: int = 320,
    height: int = 240,
    progress: bool = False,
    label: Label | None = None,
) -> Path:
    """Renders an episode of ``env`` under ``policy`` to the video ``path`` (its extension
    one of `VIDEO_CODECS`); returns the path.

    The video plays in real time, at most `MAX_FPS` frames per second; ``label`` draws text on
    its frames (`episode_frames`). ``path`` is checked before the episode is rendered, so an
    unwritable path or an unknown format costs no rendering. Frames stream to ffmpeg as they
    are rendered (`write_video`): memory stays that of a few frames, whatever the episode's
    length.
    """
    path = validate_output_file(video_path(path), "video file")
    control_fps = 1.0 / env.control_timestep()
    every = max(1, int(np.ceil(control_fps / MAX_FPS - 1e-9)))
    frames = episode_frames(
        env,
        policy,
        seconds=seconds,
        camera=camera,
        width=width,
        height=height,
        every=every,
        progress=progress,
        label=label,
    )
    return write_video(path, frames, fps=control_fps / every)
