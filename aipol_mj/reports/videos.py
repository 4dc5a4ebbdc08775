"""One video per domain of a model-based AIPoL agent's episode, for a reproduction's report."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from aipol_mj import render, suite
from aipol_mj.aipol import AIPoL

#: The task filmed per domain: its first (each domain has one).
VIDEO_DOMAINS = {domain: tasks[0] for domain, tasks in suite.TASKS_BY_DOMAIN.items()}
VIDEO_SECONDS = {"mountain_car": 20.0, "bicycle": 10.0, "pendulum": 20.0}


def record_videos(
    out: Path,
    domains: Sequence[str] = tuple(VIDEO_DOMAINS),
    seed: int = 0,
    seconds: float | None = None,
    progress: bool = False,
) -> list[Path]:
    """One MP4 per domain of a model-based AIPoL episode (the domain's defaults), off-screen.

    Each video lasts until the episode ends or ``seconds`` of simulated time (by default
    `VIDEO_SECONDS` of the domain); it is written to ``out/videos/<domain>.mp4``, its frames
    labelled with the task, the time, the return and the task's own measure.
    """
    paths = []
    bar = tqdm(domains, desc="videos", unit="video", disable=not progress)
    for domain in bar:
        bar.set_postfix_str(domain)
        task = VIDEO_DOMAINS[domain]
        env = suite.load(domain, task, task_kwargs={"random": seed})
        agent = AIPoL.for_domain(domain).fit(env, seed=seed)
        path = out / "videos" / f"{domain}.mp4"
        limit = seconds if seconds is not None else VIDEO_SECONDS[domain]
        label = render.episode_label(f"{domain}/{task}, AIPoL (pi_U)")
        paths.append(render.record_video(env, agent.policy, path, seconds=limit, label=label))
    return paths


def existing_videos(out: Path) -> list[Path]:
    """The videos of `record_videos` already in ``out`` (a rerun without videos keeps them)."""
    return [
        path for domain in VIDEO_DOMAINS
        if (path := out / "videos" / f"{domain}.mp4").is_file() and path.stat().st_size > 0
    ]
