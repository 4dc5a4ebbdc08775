"""The agent's config and the task's arguments of ``train`` and ``evaluate`` (--set,
--task-kwarg, --model-free)."""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING, Any

from aipol_mj.catalog import PREFIX
from aipol_mj.cli._common import resolve_task as _resolve_task

if TYPE_CHECKING:
    from aipol_mj.aipol import AIPoLConfig


def key_value(text: str) -> tuple[str, Any]:
    """KEY=VALUE with VALUE read as JSON when it parses (numbers, true/false), else a string."""
    key, separator, value = text.partition("=")
    if not separator or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def _task_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The --task-kwarg arguments; ``random`` is refused: --seed seeds the task."""
    task_kwargs = dict(args.task_kwargs)
    if "random" in task_kwargs:
        raise ValueError(
            f"--task-kwarg random={task_kwargs['random']} is not a task argument to set: the "
            "task's random state is seeded by --seed (use --seed N)."
        )
    return task_kwargs


def _config(args: argparse.Namespace) -> AIPoLConfig:
    from aipol_mj.aipol import AIPoLConfig

    overrides = dict(args.overrides)
    if "model_free" in overrides:
        raise ValueError("--set model_free is not a field to set; use --model-free.")
    _resolve_task(args)
    task = args.task if args.domain.startswith(PREFIX) else None
    return AIPoLConfig.for_domain(
        args.domain, model_free=args.model_free, task=task,
        task_kwargs=_task_kwargs(args), **overrides
    )

