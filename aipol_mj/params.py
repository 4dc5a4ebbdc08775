"""Declarative parameter constraints, in the style of scikit-learn's ``_parameter_constraints``.

A table maps each parameter's name to one constraint; `check_table` checks a set of values
against it and raises the first ValueError, which names the parameter and what is valid.

A config holds its values as `plain` makes them: numpy scalars as the Python ones they equal
(so that every value is JSON), and mappings as `FrozenMap` copies (so that neither the
caller's dict nor a module's defaults can change a frozen config, nor the config itself).
`thawed` turns them back into plain dicts.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any

import numpy as np


def _why(why: str) -> str:
    return f" ({why})" if why else ""


@dataclasses.dataclass(frozen=True)
class Integer:
    """An int (not a bool) in [low, high]; ``high`` None: no upper bound."""

    low: int
    high: int | None = None
    why: str = ""

    def check(self, name: str, value: Any) -> None:
        integer = isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))
        if not integer or value < self.low:
            raise ValueError(f"{name} must be an integer >= {self.low}{_why(self.why)}, "
                             f"got {value!r}.")
        if self.high is not None and value > self.high:
            raise ValueError(f"{name} must lie in [{self.low}, {self.high}]{_why(self.why)}, "
                             f"got {value!r}.")


@dataclasses.dataclass(frozen=True)
class Real:
    """A finite real number (not a bool) > low (>= low with ``closed``), or in (low, high]
    with ``high``; ``low`` None: any finite number."""

    low: float | None = 0.0
    high: float | None = None
    closed: bool = False

    def check(self, name: str, value: Any) -> None:
        bracket, relation = ("[", ">=") if self.closed else ("(", ">")
        if self.low is None:
            valid = "be a finite number"
        elif self.high is not None:
            valid = f"lie in {bracket}{self.low:g}, {self.high:g}]"
        else:
            valid = f"be a finite number {relation} {self.low:g}"
        ok = isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
        if ok:
            try:
                number = float(value)
            except OverflowError:  # a Python int beyond float range
                ok = False
            else:
                if self.low is None:
                    above = True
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
    """None, or a mapping whose keys are names (str); its owner checks the values."""

    what: str

    def check(self, name: str, value: Any) -> None:
        if value is not None and (
            not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value)
        ):
            shown = repr(value) if len(repr(value)) <= 40 else f"{repr(value)[:37]}..."
            raise ValueError(f"{name} must be None or a dict of {self.what}, got {shown}.")


Constraint = Integer | Real | Options | Flag | Text | Fields


def check_table(table: Mapping[str, Constraint], values: Mapping[str, Any]) -> None:
    """Checks every value named in ``table``; a ValueError for the first that is not valid."""
    for name, constraint in table.items():
        if name in values:
            constraint.check(name, values[name])


class FrozenMap(Mapping):
    """A read-only mapping over its own copy of ``items``: ``m[key]`` reads, ``m[key] = v``
    raises a TypeError. Equal to a dict of the same items; picklable and hashable (where
    its values are)."""

    __slots__ = ("_items",)

    def __init__(self, items: Mapping[str, Any] | Iterable[tuple[str, Any]] = ()) -> None:
        object.__setattr__(self, "_items", dict(items))

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"{type(self).__name__} is read-only.")

    def __reduce__(self) -> tuple:
        return (type(self), (self._items,))

    def __getitem__(self, key: str) -> Any:
        return self._items[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __hash__(self) -> int:
        return hash(frozenset(self._items.items()))

    def __repr__(self) -> str:
        return repr(self._items)


def plain(value: Any) -> Any:
    """``value`` as a config holds it: a numpy scalar as the Python scalar it equals, a
    mapping as a `FrozenMap` of plain values; anything else as it is (its constraint judges
    it)."""
    if isinstance(value, np.generic) and value.ndim == 0:
        return value.item()
    if isinstance(value, Mapping):
        return FrozenMap({key: plain(item) for key, item in value.items()})
    return value


def thawed(value: Any) -> Any:
    """The inverse of `plain` for mappings: every `FrozenMap` (nested ones too) as a dict."""
    if isinstance(value, Mapping):
        return {key: thawed(item) for key, item in value.items()}
    return value
