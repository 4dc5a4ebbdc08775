"""What every stage's options share: one frozen dataclass per stage, its fields the one
spelling of their names and defaults, ``CONSTRAINTS`` the one of their constraints.

`StageOptions` turns numpy scalars into Python ones (``aipol_mj.params.plain``), checks each
field against its constraint (naming it with the stage's ``PREFIX``, e.g. ``cd.length``),
then the stage's own cross-field rules (``check``); ``to_dict``/``from_dict`` are exact
inverses over plain (JSON) values. Light: importing it loads no physics.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar

from aipol_mj.params import Constraint, Integer, check_table, plain

#: The near-goal agent's ``steps`` (`aipol_mj.aipol.config.NearGoal`; flat ``near_goal_steps``).
NEAR_GOAL_STEPS = Integer(0)


@dataclasses.dataclass(frozen=True)
class StageOptions:
    """The base of a stage's options (`aipol_mj.aipol.cd.options.CDOptions`, ...)."""

    PREFIX: ClassVar[str] = ""
    CONSTRAINTS: ClassVar[Mapping[str, Constraint]] = {}
    #: Fields holding nested options: name -> their class.
    NESTED: ClassVar[Mapping[str, type]] = {}

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name in self.NESTED:
                if not isinstance(value, self.NESTED[field.name]):
                    raise ValueError(f"{self.PREFIX}{field.name} must be a "
                                     f"{self.NESTED[field.name].__name__}, got {value!r}.")
            else:
                object.__setattr__(self, field.name, plain(value))
        check_table({self.PREFIX + k: c for k, c in self.CONSTRAINTS.items()},
                    {self.PREFIX + f.name: getattr(self, f.name)
                     for f in dataclasses.fields(self)})
        self.check()

    def check(self) -> None:
        """The stage's cross-field rules: a ValueError naming both fields; none here."""

    def to_dict(self) -> dict[str, Any]:
        """Every field as plain values, nested options as dicts."""
        return {f.name: (getattr(self, f.name).to_dict() if f.name in self.NESTED
                         else getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, values: Any) -> StageOptions:
        """Inverse of `to_dict`; unknown keys and refused values raise a ValueError."""
        if not isinstance(values, Mapping):
            raise ValueError(f"{cls.__name__} must be given a dict of its fields, got "
                             f"{values!r}.")
        check_names(cls, values)
        return cls(**{k: cls.NESTED[k].from_dict(v) if k in cls.NESTED else v
                      for k, v in values.items()})

    def default(self, name: str) -> Any:
        """The default of field ``name``."""
        return type(self).__dataclass_fields__[name].default


def check_names(cls: type, values: Mapping[str, Any], what: str | None = None) -> None:
    """A ValueError naming the keys of ``values`` that are no fields of ``cls``, and the
    valid ones."""
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted((k for k in values if k not in names), key=str)
    if unknown:
        raise ValueError(f"Unknown {what or cls.__name__} fields {unknown}; valid: {names}.")
