"""Declarative parameter constraints, in the style of scikit-learn's ``_parameter_constraints``.

A table maps each parameter's name to one constraint; `check_table` checks a set of values
against it and raises the first ValueError, which names the parameter and what is valid.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Iterable, Mapping
from typing import Any


def _why(why: str) -> str:
    return f" ({why})" if why else ""


@dataclasses.dataclass(frozen=True)
class Integer:
    """An int (not a bool) in [low, high]; ``high`` None: no upper bound."""

    low: int
    high: int | None = None
    why: str = ""

    def check(self, name: str, value: Any) -> None:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < self.low:
            raise ValueError(f"{name} must be an integer >= {self.low}{_why(self.why)}, "
                             f"got {value!r}.")
        if self.high is not None and value > self.high:
            raise ValueError(f"{name} must lie in [{self.low}, {self.high}]{_why(self.why)}, "
                             f"got {value!r}.")


@dataclasses.dataclass(frozen=True)
class Real:
    """A finite real number (not a bool) > low (>= low with ``closed``), or in (low, high]
    with ``high``."""

    low: float = 0.0
    high: float | None = None
    closed: bool = False

    def check(self, name: str, value: Any) -> None:
        bracket, relation = ("[", ">=") if self.closed else ("(", ">")
        valid = (f"lie in {bracket}{self.low:g}, {self.high:g}]" if self.high is not None
                 else f"be a finite number {relation} {self.low:g}")
        ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
        if ok:
            try:
                number = float(value)
            except OverflowError:  # a Python int beyond float range
                ok = False
            else:
                above = number >= self.low if self.closed else number > self.low
                ok = math.isfinite(number) and above
                ok = ok and (self.high is None or number <= self.high)
        if not ok:
            shown = repr(value) if len(repr(value)) <= 40 else f"{repr(value)[:37]}..."
            raise ValueError(f"{name} must {valid}, got {shown}.")


@dataclasses.dataclass(frozen=True)
class Options:
    """One of ``values`` (compared by type too, so 1 is not True and 2.0 is not 2)."""

    values: tuple | Callable[[], Iterable]
    text: str = ""

    def valid(self) -> tuple:
        return tuple(self.values() if callable(self.values) else self.values)

    def check(self, name: str, value: Any) -> None:
        valid = self.valid()
        if not any(type(value) is type(v) and value == v for v in valid):
            text = self.text or f"one of {', '.join(map(repr, valid))}"
            raise ValueError(f"{name} must be {text}, got {value!r}.")


@dataclasses.dataclass(frozen=True)
class Flag:
    """True or False."""

    def check(self, name: str, value: Any) -> None:
        if not isinstance(value, bool):
            raise ValueError(f"{name} must be True or False, got {value!r}.")


@dataclasses.dataclass(frozen=True)
class Text:
    """Any str, such as a start name the task checks later."""

    what: str

    def check(self, name: str, value: Any) -> None:
        if not isinstance(value, str):
            raise ValueError(f"{name} must be {self.what} (str), got {value!r}.")


@dataclasses.dataclass(frozen=True)
class Fields:
    """None, or a dict whose keys are names (str); its owner checks the values."""

    what: str

    def check(self, name: str, value: Any) -> None:
        if value is not None and (
            not isinstance(value, dict) or not all(isinstance(k, str) for k in value)
        ):
            shown = repr(value) if len(repr(value)) <= 40 else f"{repr(value)[:37]}..."
            raise ValueError(f"{name} must be None or a dict of {self.what}, got {shown}.")


Constraint = Integer | Real | Options | Flag | Text | Fields


def check_table(table: Mapping[str, Constraint], values: Mapping[str, Any]) -> None:
    """Checks every value named in ``table``; a ValueError for the first that is not valid."""
    for name, constraint in table.items():
        if name in values:
            constraint.check(name, values[name])
