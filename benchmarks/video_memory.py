"""Peak memory and wall time of a streamed video of a whole bicycle episode.

    python benchmarks/video_memory.py [--steps 30000] [--out /tmp/bicycle.mp4]

Renders ``--steps`` control steps of bicycle/balance (default: the whole episode, 30,000
steps of 0.01 s) under the neutral policy at 5 m/s (self-stable), with the label that
`aipol-mj video` draws, through `render.record_video`, and prints the peak resident memory
of this process (ru_maxrss) and of ffmpeg (its child), and the wall time. Frames stream to
ffmpeg: the peak should not grow with the episode (a video that held its frames needed
about 6.9 GB for the whole episode).
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

from aipol_mj import render, suite


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30_000, help="control steps (0.01 s each)")
    parser.add_argument("--out", type=Path, default=None, help="video file (default: a temp)")
    args = parser.parse_args()
    # At 5 m/s the bicycle is self-stable (4.32-6.02 m/s): the neutral policy rides the
    # whole episode, as a trained agent would.
    env = suite.load("bicycle", "balance",
                     task_kwargs={"random": 0, "start": "target", "speed": 5.0})
    seconds = args.steps * env.control_timestep()
    with tempfile.TemporaryDirectory() as folder:
        out = args.out or Path(folder) / "bicycle.mp4"
        start = time.perf_counter()
        render.record_video(env, render.named_policy(env, "neutral"), out, seconds=seconds,
                            label=render.episode_label("bicycle/balance, neutral"))
        wall = time.perf_counter() - start
        size = out.stat().st_size
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
    child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    simulated = env.physics.data.time
    print(f"steps {args.steps} ({simulated:.1f} s simulated), video {size / 1e6:.2f} MB")
    print(f"peak RSS: python {own:.0f} MiB, ffmpeg {child:.0f} MiB; wall {wall:.1f} s")


if __name__ == "__main__":
    main()
