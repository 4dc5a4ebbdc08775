"""``aipol-mj reproduce``: the paper's experiments, figures, results and videos."""

from __future__ import annotations

import argparse

from aipol_mj.scripts import add_reproduce_arguments, run_reproduce


def add_reproduce_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "reproduce",
        help="run the paper's experiments (Figs. 1-4): figures, CSV tables, results.md, videos",
        description="Sweeps the paper's four experiments into OUT/results.sqlite (resumable: "
        "rerun to continue), then writes OUT/<experiment>.png and .csv, OUT/results.md (the "
        "paper's claims beside the measured values), OUT/index.html (the same as a page) and "
        "OUT/videos/<domain>.mp4 (kept on a rerun while what makes them is unchanged). Before "
        "any run it prints the scale, the runs to do and already stored, their estimated CPU "
        "time and the output folder; work estimated above 30 CPU-minutes (the paper scale) "
        "needs --yes.",
    )
    add_reproduce_arguments(parser)
    parser.set_defaults(run=_run_reproduce)


def _run_reproduce(args: argparse.Namespace) -> int:
    return run_reproduce(args)

