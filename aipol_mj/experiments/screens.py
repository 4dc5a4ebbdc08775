"""The command line the screens in ``agents/`` share: ``run`` a grid of variants into a sweep's
SQLite store, print its ``table``, ``export`` its runs as JSONL beside the docs.

    def main(argv=None) -> int:
        parser = screen_parser(__doc__, "runs/acrobot.sqlite", "docs/acrobot_runs.jsonl")
        parser.add_argument("--variants", nargs="+", default=["before"])
        args = parser.parse_args(argv)
        if args.command == "run":
            refuse_unknown(parser, "variants", args.variants, VARIANTS)
        return dispatch(args, run=screen, table=table, export=export)
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Callable, Collection, Iterable
from pathlib import Path
from typing import Any

from dm_control.rl import control as rl_control

from aipol_mj.experiments.store import write_jsonl

COMMANDS = ("run", "table", "export")
__all__ = ["COMMANDS", "dispatch", "export_runs", "play_variant", "refuse_unknown",
           "screen_parser"]


def screen_parser(doc: str, store: str, jsonl: str, seeds: str = "0-9"
                  ) -> argparse.ArgumentParser:
    """A parser of ``command`` (`COMMANDS`), ``--seeds``, ``--store`` and ``--jsonl``, with
    the script's defaults; its description is the first line of ``doc``."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("command", choices=COMMANDS)
    parser.add_argument("--seeds", default=seeds, help="e.g. 0-9 or 1000-1009,5")
    parser.add_argument("--store", type=Path, default=Path(store), help="the sweep's store")
    parser.add_argument("--jsonl", type=Path, default=Path(jsonl),
                        help="export: the runs' JSONL")
    return parser


def refuse_unknown(parser: argparse.ArgumentParser, kind: str, given: Iterable[str],
                   known: Collection[str]) -> None:
    """Exits through ``parser.error`` (status 2) if any of ``given`` is not ``known``,
    naming the unknown and the known ones."""
    unknown = [name for name in given if name not in known]
    if unknown:
        parser.error(f"unknown {kind} {unknown}; known: {', '.join(known)}")


def dispatch(args: argparse.Namespace, *, run: Callable[[argparse.Namespace], Any],
             table: Callable[[argparse.Namespace], Any],
             export: Callable[[argparse.Namespace], Any]) -> int:
    """Calls the function of ``args.command`` with ``args`` and returns 0. The package's own
    warnings (a fit's convergence, say) are silenced: a screen records figures, not them."""
    warnings.filterwarnings("ignore", module="aipol_mj")
    {"run": run, "table": table, "export": export}[args.command](args)
    return 0


def export_runs(records: Iterable[dict], path: Path, key: Callable[[dict], Any]) -> None:
    """Writes ``records`` sorted by ``key`` to the JSONL at ``path`` (replacing it) and says
    how many."""
    records = sorted(records, key=key)
    write_jsonl(records, path)
    print(f"wrote {len(records)} runs to {path}")


def play_variant(env: rl_control.Environment, domain: str, task: str, fields: dict | None,
                 seed: int, control: str, max_steps: int | None = None) -> dict:
    """One screen run on dm_control's ``domain``/``task``: the variant's config (the field
    dict ``fields``; None: the task's recipe) fitted on ``env`` with ``seed`` and played by
    `fit_and_evaluate`, on the learned U (``control`` 'none') or on a constant U with its
    ties ``control`` ('neutral', 'random'). Its record, with the config, ``train_s`` and
    ``episode_s``."""
    from aipol_mj.aipol import AIPoLConfig
    from aipol_mj.experiments.evaluation import fit_and_evaluate

    config = (AIPoLConfig.for_domain(f"dm_control/{domain}", task=task) if fields is None
              else AIPoLConfig.from_record(fields))
    started = time.perf_counter()
    record = fit_and_evaluate(env, config, seed, max_steps=max_steps,
                              control_u=control != "none",
                              ties="neutral" if control == "none" else control)
    record.update(train_s=record["train_seconds"], config=config.to_dict(),
                  episode_s=time.perf_counter() - started - record["train_seconds"])
    return record
