"""One video per domain of a model-based AIPoL agent's episode, for a reproduction's report.

Each video is kept with a key, ``<domain>.json`` beside ``<domain>.mp4``: everything that
determines its frames (the domain and task, the seed, the agent's config, the simulated
seconds, the frame size, the frame rate, the versions of this package, MuJoCo and dm_control).
A rerun whose key matches an existing file reuses it instead of rendering it again; a changed
default or version renders anew. A WebM (VP9) copy, ``<domain>.webm``, is made beside the MP4
when the bundled ffmpeg has the encoder, for browsers without H.264.
"""

from __future__ import annotations

import importlib.metadata
import json
import math
import os
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from aipol_mj import __version__, render, suite
from aipol_mj.aipol import AIPoL
from aipol_mj.aipol.config import AIPoLConfig

#: The task filmed per domain: its first (each domain has one).
VIDEO_DOMAINS = {domain: tasks[0] for domain, tasks in suite.TASKS_BY_DOMAIN.items()}
VIDEO_SECONDS = {"mountain_car": 20.0, "bicycle": 10.0, "pendulum": 20.0}
#: The frame size of the report's videos (render.record_video's default).
FRAME_SIZE = (320, 240)
_WEBM_ENCODER = "libvpx-vp9"


def video_key(domain: str, seed: int, seconds: float) -> dict[str, Any]:
    """What determines the video of ``domain``: equal keys give the same frames."""
    import mujoco

    env = suite.load(domain, VIDEO_DOMAINS[domain], task_kwargs={"random": seed})
    control_fps = 1.0 / env.control_timestep()
    every = max(1, int(math.ceil(control_fps / render.MAX_FPS - 1e-9)))  # as record_video
    return {
        "domain": domain,
        "task": VIDEO_DOMAINS[domain],
        "seed": seed,
        "seconds": float(seconds),
        "agent": AIPoLConfig.for_domain(domain).to_flat(),
        "frame_size": list(FRAME_SIZE),
        "fps": control_fps / every,
        "aipol_mj": __version__,
        "mujoco": mujoco.__version__,
        "dm_control": importlib.metadata.version("dm_control"),
    }


def _key_path(video: Path) -> Path:
    return video.with_suffix(".json")


def _cached(video: Path, key: dict[str, Any]) -> bool:
    """Whether ``video`` exists, is not empty, and was made with ``key``."""
    try:
        stored = json.loads(_key_path(video).read_text())
    except (OSError, ValueError):
        return False
    return stored == key and video.is_file() and video.stat().st_size > 0


def record_videos(
    out: Path,
    domains: Sequence[str] = tuple(VIDEO_DOMAINS),
    seed: int = 0,
    seconds: float | None = None,
    progress: bool = False,
    reuse: bool = True,
) -> list[Path]:
    """One MP4 per domain of a model-based AIPoL episode (the domain's defaults), off-screen.

    Each video lasts until the episode ends or ``seconds`` of simulated time (by default
    `VIDEO_SECONDS` of the domain); it is written to ``out/videos/<domain>.mp4``, its frames
    labelled with the task, the time, the return and the task's own measure. With ``reuse``,
    a video whose stored key (`video_key`) matches is kept as it is, not rendered again.
    """
    paths = []
    bar = tqdm(domains, desc="videos", unit="video", disable=not progress)
    for domain in bar:
        bar.set_postfix_str(domain)
        task = VIDEO_DOMAINS[domain]
        limit = seconds if seconds is not None else VIDEO_SECONDS[domain]
        path = out / "videos" / f"{domain}.mp4"
        key = video_key(domain, seed, limit)
        if not (reuse and _cached(path, key)):
            _key_path(path).unlink(missing_ok=True)  # no key names a half-written video
            env = suite.load(domain, task, task_kwargs={"random": seed})
            agent = AIPoL.for_domain(domain).fit(env, seed=seed)
            label = render.episode_label(f"{domain}/{task}, AIPoL (pi_U)")
            render.record_video(
                env, agent.policy, path, seconds=limit, label=label,
                width=FRAME_SIZE[0], height=FRAME_SIZE[1],
            )
            path.with_suffix(".webm").unlink(missing_ok=True)
            _key_path(path).write_text(json.dumps(key, indent=2))
        if not webm_copy(path).is_file():
            make_webm(path)
        paths.append(path)
    return paths


def webm_copy(video: Path) -> Path:
    """The WebM copy of an MP4 video (it may not exist)."""
    return video.with_suffix(".webm")


def webm_available() -> bool:
    """Whether the bundled ffmpeg encodes VP9 (`_WEBM_ENCODER`)."""
    import imageio_ffmpeg

    try:
        listing = subprocess.run(
            [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-encoders"],
            capture_output=True, text=True, check=True, timeout=60,
        ).stdout
    except (OSError, RuntimeError, subprocess.SubprocessError):
        return False
    return any(line.split()[1:2] == [_WEBM_ENCODER] for line in listing.splitlines())


def make_webm(video: Path) -> Path | None:
    """A VP9 WebM copy of ``video`` beside it; None where ffmpeg has no VP9 encoder."""
    import imageio_ffmpeg

    if not webm_available():
        return None
    target = webm_copy(video)
    partial = target.with_name(target.stem + ".partial.webm")
    subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-y",
         "-i", os.fspath(video), "-c:v", _WEBM_ENCODER, "-b:v", "0", "-crf", "36",
         "-deadline", "realtime", "-cpu-used", "8", "-an", os.fspath(partial)],
        check=True, capture_output=True, timeout=600,
    )
    os.replace(partial, target)
    return target


def existing_videos(out: Path) -> list[Path]:
    """The videos of `record_videos` already in ``out`` (a rerun without videos keeps them)."""
    return [
        path for domain in VIDEO_DOMAINS
        if (path := out / "videos" / f"{domain}.mp4").is_file() and path.stat().st_size > 0
    ]
