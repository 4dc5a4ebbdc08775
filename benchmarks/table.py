"""The command line the per-task benchmarks share: parse, measure each task, print a table.

    def row(name, m): return f"{name:<28} {m['decision_us']:>12.1f}"
    main_table(__doc__, "--domains", ["pendulum"], list(TASKS), "e.g. lookahead=2",
               f"{'domain':<28} {'decision us':>12}", measure, row)
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Callable, Sequence

from threadpoolctl import threadpool_limits

from aipol_mj.cli import key_value


def main_table(
    doc: str,
    option: str,
    default: list[str],
    choices: Sequence[str] | None,
    set_help: str,
    header: str,
    measure: Callable[..., dict],
    row: Callable[[str, dict], str],
    argv: Sequence[str] | None = None,
) -> None:
    """Parses ``--repeats``, ``option`` (the tasks: ``default``, among ``choices``) and
    ``--set FIELD=VALUE`` (AIPoLConfig overrides), then prints ``header`` and, on one thread,
    ``row(name, measure(name, repeats, **overrides))`` for each task."""
    parser = argparse.ArgumentParser(description=doc.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument(option, dest="names", nargs="+", default=default,
                        choices=None if choices is None else list(choices))
    parser.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE", type=key_value,
                        help=f"AIPoLConfig overrides, {set_help}")
    args = parser.parse_args(argv)
    overrides = dict(args.set)
    warnings.filterwarnings("ignore")
    print(header)
    with threadpool_limits(limits=1):
        for name in args.names:
            print(row(name, measure(name, args.repeats, **overrides)))
