"""The CD generators, by name (``CDOptions.generator``): the seam of counter-demonstrations.

A generator is a callable ``(env, n, length, start, seed) -> list[CounterDemonstration]``
(`aipol_mj.aipol.cd.counterdemo.CounterDemonstration`): ``n`` CDs of at most ``length``
states from the task's ``start``, everything random decided by ``seed``. A new generator is
one function and one `register_cd_generator` call (or entry here). The paper's are the
neutral and the random controller from the start (Def. 1). Light: the registered callables
import the physics when called.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["CD_GENERATORS", "CDGenerator", "register_cd_generator"]

CDGenerator = Callable[[Any, int, int, str, int], list]


def _controller(name: str) -> CDGenerator:
    def generate(env, n: int, length: int, start: str, seed: int) -> list:
        from aipol_mj.aipol.cd.counterdemo import counter_demonstrations

        return counter_demonstrations(env, n, length, start, name, seed=seed)

    generate.__name__ = f"{name}_controller_cds"
    return generate


#: Generator name -> generator.
CD_GENERATORS: dict[str, CDGenerator] = {
    "neutral": _controller("neutral"),
    "random": _controller("random"),
}


def register_cd_generator(name: str, generate: CDGenerator) -> None:
    """Registers ``generate`` as ``name`` (a ValueError if it is not callable)."""
    if not isinstance(name, str) or not callable(generate):
        raise ValueError(f"A CD generator is a name and a callable, got {name!r}, {generate!r}.")
    CD_GENERATORS[name] = generate
