"""AIPoL's config: one immutable, nested record of the stages' options.

``AIPoLConfig(cd=CDOptions(...), u=UOptions(...), q=None | QOptions(...),
planner=GreedyOptions(...) | SamplingOptions(...) | None, near_goal=None | NearGoal(...))``:
each stage's options are a frozen dataclass, the one spelling of its names, defaults and
constraints (``aipol_mj.aipol.cd.options``, ``value.options``, ``planning.options``). An
option the agent would ignore cannot be written: Q's options exist only in `QOptions` (a
model-free agent: ``q`` set and ``planner=None``), a planner's only in its own options.

``for_domain`` gives a suite domain's recipe (``aipol_mj.aipol.recipes``), with overrides in
the old flat names (``n_cds=5``, `aipol_mj.aipol.flat`) or dotted ones (``**{"planner.
segments": 12}``); ``from_flat`` (and ``from_dict``/``from_saved`` on a flat dict: agent files
written before the stage packages) maps the 38 flat names onto this form, checked as they
always were. ``to_dict``/``from_dict`` are exact inverses over nested plain (JSON) dicts.
Light: importing it loads neither mujoco nor dm_control.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from aipol_mj.aipol import flat
from aipol_mj.aipol.cd.options import CDOptions
from aipol_mj.aipol.options import NEAR_GOAL_STEPS, StageOptions, check_names
from aipol_mj.aipol.planning.options import GreedyOptions, PlannerOptions, SamplingOptions
from aipol_mj.aipol.planning.registry import planner_entry, planner_name
from aipol_mj.aipol.value.options import QOptions, RankerOptions, UOptions

__all__ = ["AIPoLConfig", "CDOptions", "GreedyOptions", "NearGoal", "QOptions",
           "RankerOptions", "SamplingOptions", "UOptions"]

_STAGES = {"cd": CDOptions, "u": UOptions, "q": QOptions}


@dataclasses.dataclass(frozen=True)
class AIPoLConfig:
    """Hyper-parameters of one AIPoL agent (paper Table 1 and Sec. 3-4), by stage.

    Attributes:
      cd: The counter-demonstrations (`CDOptions`).
      u: The pseudo-value U (`UOptions`).
      q: The pseudo Q-value of a model-free agent (`QOptions`), or None: model-based.
      planner: pi_U's planner options (`GreedyOptions`, `SamplingOptions`, or a registered
        planner's), or None for a model-free agent.
      near_goal: A second agent acting near the goal (`NearGoal`), or None.

    The defaults here are generic; ``AIPoLConfig.for_domain(domain)`` gives a suite domain's.
    """

    cd: CDOptions = CDOptions()
    u: UOptions = UOptions()
    q: QOptions | None = None
    planner: PlannerOptions | None = GreedyOptions()
    near_goal: NearGoal | None = None

    def __post_init__(self) -> None:
        for name, cls in (("cd", CDOptions), ("u", UOptions)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__name__}, got {getattr(self, name)!r}.")
        if self.q is not None and not isinstance(self.q, QOptions):
            raise ValueError(f"q must be None or a QOptions, got {self.q!r}.")
        if (self.q is None) == (self.planner is None):
            raise ValueError("A config is model-based (planner set, q=None) or model-free (q "
                             f"set, planner=None: a model-free agent plans nothing); got q="
                             f"{self.q!r}, planner={self.planner!r}.")
        if self.planner is not None:
            if not isinstance(self.planner, PlannerOptions):
                raise ValueError(f"planner must be a planner's options, got {self.planner!r}.")
            planner_name(self.planner)  # a registered planner's
        if self.near_goal is not None and not isinstance(self.near_goal, NearGoal):
            raise ValueError(f"near_goal must be None or a NearGoal, got {self.near_goal!r}.")
        if self.near_goal is None and isinstance(self.planner, SamplingOptions) and (
            self.planner.to_region
        ):
            raise ValueError("planner_options to_region=True with near_goal=None: no near-goal "
                             "region to reach; set near_goal or drop to_region.")

    @property
    def model_free(self) -> bool:
        """Whether the agent learns Q and acts by pi_Q (Alg. 2)."""
        return self.q is not None

    @property
    def planner_name(self) -> str | None:
        """The registered name of the planner (None for a model-free agent)."""
        return None if self.planner is None else planner_name(self.planner)

    def near_goal_config(self) -> AIPoLConfig | None:
        """The near-goal agent's config, or None."""
        return None if self.near_goal is None else self.near_goal.config

    # The memory estimate (aipol_mj.aipol.memory) ------------------------------------------

    def memory_parts(self, obs_dim: int, n_actions: int, noise_dim: int,
                     sub_steps: int = 1) -> list[tuple[str, str, int]]:
        """(what, the fields that scale it, bytes) of each of the largest arrays of ``fit``
        and of the planner (`aipol_mj.aipol.memory.memory_parts`)."""
        from aipol_mj.aipol.memory import memory_parts

        return memory_parts(self, obs_dim, n_actions, noise_dim, sub_steps)

    def memory_estimate(self, obs_dim: int, n_actions: int, noise_dim: int,
                        sub_steps: int = 1) -> int:
        """Bytes the largest arrays of ``fit`` and of the planner take, roughly."""
        return sum(size for _, _, size in self.memory_parts(
            obs_dim, n_actions, noise_dim, sub_steps))

    def check_task_sizes(self, obs_dim: int, n_actions: int, noise_dim: int, memory: int,
                         sub_steps: int = 1) -> None:
        """Refuses, before any work, what this config cannot do on a task of these sizes
        (`aipol_mj.aipol.memory.check_task_sizes`)."""
        from aipol_mj.aipol.memory import check_task_sizes

        check_task_sizes(self, obs_dim, n_actions, noise_dim, memory, sub_steps)

    # Recipes and the flat names -----------------------------------------------------------

    @classmethod
    def for_domain(cls, domain: str, paper: bool = False, task: str | None = None,
                   task_kwargs: Mapping[str, Any] | None = None,
                   **overrides: Any) -> AIPoLConfig:
        """The recipe of a suite domain (`aipol_mj.aipol.recipes.recipe_values`), with
        ``overrides`` applied: flat names (``n_cds=5``, ``model_free=True``) first, then
        dotted ones (``**{"planner.segments": 12}``). The recipe's values that the agent's
        kind ignores are left at their defaults; overrides are not.

        Args:
          domain: 'mountain_car', 'bicycle' or 'pendulum', 'reference/bicycle' (the
            bicycle's), or 'dm_control/<domain>' for dm_control's own tasks (need ``task``).
          paper: Use Table 1's values verbatim, even where ``DEVIATIONS`` lists a better one.
          task: The task, for dm_control's domains.
          task_kwargs: The ``task_kwargs`` the environment is loaded with; the record's
            `TaskRule` s read them (the bicycle's ``speed``).
        """
        from aipol_mj.aipol import recipes

        flat_overrides = {k: v for k, v in overrides.items() if "." not in k}
        dotted = {k: v for k, v in overrides.items() if "." in k}
        values = recipes.recipe_values(domain, paper, task, task_kwargs,
                                       flat_overrides.get("model_free") is True)
        return cls.from_record(values, **flat_overrides).replace_paths(dotted)

    @classmethod
    def from_record(cls, record: Mapping[str, Any], **overrides: Any) -> AIPoLConfig:
        """A flat recipe (``record``) with flat ``overrides``; the record's fields that the
        overrides make the agent ignore are dropped, the overrides never are."""
        unknown = sorted((set(overrides) | set(record)) - set(flat.FLAT))
        if unknown:
            raise ValueError(f"Unknown AIPoLConfig fields {unknown}; valid: "
                             f"{sorted(flat.FLAT)} or the dotted {cls.keys()}.")
        return cls.from_flat(**flat.without_ignored(dict(record), overrides))

    @classmethod
    def from_flat(cls, **values: Any) -> AIPoLConfig:
        """The config of the old flat fields (`aipol_mj.aipol.flat.FLAT`), checked as they
        always were: unknown and wrong-typed fields, and those the agent would ignore,
        raise a ValueError naming them."""
        values = flat.full(values)
        return cls(*flat.stages(values, _near))

    def to_flat(self) -> dict[str, Any]:
        """The flat dict of this config (`from_flat` gives it back)."""
        return flat.to_flat(self)

    # Dicts --------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Every stage as a nested plain (JSON) dict; `from_dict` gives the config back. The
        planner's dict names it (``name``)."""
        planner = None
        if self.planner is not None:
            planner = {"name": planner_name(self.planner), **self.planner.to_dict()}
        near = None if self.near_goal is None else {
            "config": self.near_goal.config.to_dict(), "steps": self.near_goal.steps}
        return {"cd": self.cd.to_dict(), "u": self.u.to_dict(),
                "q": None if self.q is None else self.q.to_dict(), "planner": planner,
                "near_goal": near}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> AIPoLConfig:
        """Inverse of `to_dict` (a flat dict: `from_flat`); unknown keys and every value
        the stages refuse raise a ValueError naming them."""
        if not isinstance(values, Mapping):
            raise ValueError(f"An AIPoLConfig dict must be a dict of fields, got {values!r}.")
        if not _is_nested(values):
            return cls.from_flat(**values)
        check_names(cls, values, "AIPoLConfig")
        stages = {name: _STAGES[name].from_dict(values[name]) for name in ("cd", "u", "q")
                  if values.get(name) is not None}
        planner = values.get("planner", {"name": "greedy"})
        if planner is not None:
            if not isinstance(planner, Mapping) or "name" not in planner:
                raise ValueError(f"planner must be None or a dict with its name, got "
                                 f"{planner!r}.")
            options = {k: v for k, v in planner.items() if k != "name"}
            planner = planner_entry(planner["name"]).options.from_dict(options)
        near = values.get("near_goal")
        if near is not None:
            if not isinstance(near, Mapping):
                raise ValueError(f"near_goal must be None or a dict, got {near!r}.")
            check_names(NearGoal, near, "near_goal")
            near = NearGoal(cls.from_dict(near.get("config", {})), near.get("steps", 60))
        return cls(**stages, planner=planner, near_goal=near)

    @classmethod
    def from_saved(cls, values: Mapping[str, Any]) -> AIPoLConfig:
        """The config of an agent file's metadata (``AIPoL.save`` writes `to_dict`).

        A flat config (files written before the stage packages) is read as `from_flat`; one
        written before ``q_tail`` (one ``tail`` for both kinds of agent) is read as it
        acted: a model-free agent's tail was its traces' ``q_tail``, and the fields its
        kind ignored are left at their defaults. A ``near_goal`` without ``q_tail`` was read
        that way too; everything else is as strict as `from_dict`.
        """
        if isinstance(values, Mapping) and not _is_nested(values):
            values = dict(values)
            if "q_tail" not in values:
                values = flat.as_acted(values)
            near = values.get("near_goal")
            if isinstance(near, Mapping) and "q_tail" not in near:
                values["near_goal"] = {key: value for key, value in
                                       flat.as_acted(dict(near)).items() if key in near}
        return cls.from_dict(values)

    # Dotted names -------------------------------------------------------------------------

    @classmethod
    def keys(cls, config: AIPoLConfig | None = None) -> list[str]:
        """Every dotted name of ``config`` (the default config's, and a sampling
        planner's, where None): what ``--set`` and `replace_paths` take."""
        def walk(prefix: str, values: Any) -> list[str]:
            if isinstance(values, Mapping):
                return [k for key, v in values.items() for k in walk(f"{prefix}{key}.", v)]
            return [prefix[:-1]]

        names = walk("", (config or cls()).to_dict())
        if config is None:
            sampling = {"name": "sampling", **SamplingOptions().to_dict()}
            names += [n for n in walk("planner.", sampling) if n not in names]
        return names

    def replace_paths(self, values: Mapping[str, Any]) -> AIPoLConfig:
        """This config with ``values`` at their dotted names (``{"u.ranker.C": 10}``); a
        ValueError for a name it has not, listing those it has."""
        if not values:
            return self
        tree = self.to_dict()
        for path, value in values.items():
            node, *keys = tree, *path.split(".")
            for key in keys[:-1]:
                node = node.get(key) if isinstance(node, dict) else None
            if not isinstance(node, dict) or keys[-1] not in node:
                raise ValueError(f"Unknown AIPoLConfig field {path!r}; valid: "
                                 f"{', '.join(self.keys(self))} (or a flat name: "
                                 f"{', '.join(flat.FLAT)}).")
            node[keys[-1]] = value
        return type(self).from_dict(tree)


@dataclasses.dataclass(frozen=True)
class NearGoal(StageOptions):
    """A second, model-based agent fitted on the same task that acts near the goal: where
    its U is at least that of its CDs' states ``steps`` steps from the goal (the median over
    them), it plans; elsewhere the first agent's planner does.

    Attributes:
      config: Its config (model-based, with no near-goal agent of its own).
      steps: Steps along its CDs that bound where it acts.
    """

    PREFIX = "near_goal."
    NESTED = {"config": AIPoLConfig}
    CONSTRAINTS = {"steps": NEAR_GOAL_STEPS}

    config: AIPoLConfig = AIPoLConfig()
    steps: int = 60

    def check(self) -> None:
        if self.config.near_goal is not None:
            raise ValueError("near_goal cannot set near_goal (one hand-over).")
        if self.config.model_free:
            raise ValueError("near_goal cannot set model_free=True (it plans).")


def _near(values: Any, steps: int) -> NearGoal:
    """The near-goal agent of a flat ``near_goal`` dict, its errors prefixed."""
    for name, why in (("near_goal", "one hand-over"), ("model_free", "it plans")):
        if values.get(name, flat.default(name)) not in (None, False):
            raise ValueError(f"near_goal cannot set {name}={values[name]!r} ({why}).")
    try:  # checked as any config: the same constraints and cross-field check
        return NearGoal(AIPoLConfig.from_flat(**values), steps)
    except ValueError as error:
        raise ValueError(f"near_goal: {error}") from None


def _is_nested(values: Mapping[str, Any]) -> bool:
    """Whether a config dict is nested (`AIPoLConfig.to_dict`), not flat (the old names)."""
    return bool({"cd", "u", "q"} & set(values)) or isinstance(values.get("planner"), Mapping)

