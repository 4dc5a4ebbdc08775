"""Start-up time of the command line: ``aipol-mj --help``, ``--version`` and ``tasks``.

Each command runs ``--repeats`` times, each in a fresh process (the cost a user meets: the
interpreter, the imports, the answer), and the median wall time is printed. These three
answer without importing MuJoCo, dm_control, scikit-learn, matplotlib or scipy
(`aipol_mj.cli` imports them inside the commands that need them).

    python benchmarks/cli_startup.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import time

COMMANDS = (("--help",), ("--version",), ("tasks",))


def command_line() -> list[str]:
    """The installed ``aipol-mj`` script, or ``python -m aipol_mj`` without one."""
    script = shutil.which("aipol-mj")
    return [script] if script else [sys.executable, "-m", "aipol_mj"]


def median_seconds(argv: list[str], repeats: int) -> float:
    """Median wall time of ``repeats`` fresh runs of ``argv`` (each must exit 0)."""
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, env=os.environ)
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="fresh processes per command")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    base = command_line()
    print(f"{'command':<24} median of {args.repeats} (s)")
    for words in COMMANDS:
        seconds = median_seconds([*base, *words], args.repeats)
        print(f"{'aipol-mj ' + ' '.join(words):<24} {seconds:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
