"""The options of the planning stage: one dataclass per planner, the one spelling of its
names, defaults and constraints (`GreedyOptions`: Eq. 5-6; `SamplingOptions`: the
receding-horizon sampler), and `NearGoal` options sit in ``aipol_mj.aipol.config`` (they
hold a config). Light: importing it loads no physics.

A planner's options also answer what the config asks of any planner, without the planner:
``horizon()`` (the control steps its noise draws cover), ``batch(n_actions)`` (its largest
batched rollout, for the memory estimate), ``simulated_steps(n_actions)`` (the model steps
it simulates per control step, for ordering candidates by cost), ``noise_samples`` (Eq. 6's
k; 0: the noise-free model) and ``check_task(n_actions, prefix)`` (what the task's size
refuses).
"""

from __future__ import annotations

import dataclasses

from aipol_mj.aipol.options import StageOptions
from aipol_mj.params import Flag, Integer, Options, Real

METHODS = ("sampling", "cem")


def branch_horizon(lookahead: int, hold: int = 1, tail: int = 0) -> int:
    """Control steps of one branch of the greedy planner: l * L + T."""
    return int(lookahead) * int(hold) + int(tail)


@dataclasses.dataclass(frozen=True)
class PlannerOptions(StageOptions):
    """The base of a planner's options: one branch per action over one step, no noise."""

    PREFIX = "planner."

    @property
    def noise_samples(self) -> int:
        """Noise draws averaged per branch (Eq. 6); 0 for a planner on the noise-free model."""
        return 0

    def horizon(self) -> int:
        """Control steps the noise draws must cover."""
        return 1

    def batch(self, n_actions: int) -> tuple[int, int, str]:
        """(branches, control steps each, the fields that scale them) of its largest
        batched rollout on a task of ``n_actions`` actions, noise draws aside."""
        return n_actions, self.horizon(), f"planner={type(self).__name__}"

    def simulated_steps(self, n_actions: int) -> float:
        """Model control steps simulated per control step acted, on average, on a task of
        ``n_actions`` actions: the largest batch's branches times their steps."""
        branches, steps, _ = self.batch(n_actions)
        return float(branches * steps * max(self.noise_samples, 1))

    def check_task(self, n_actions: int, prefix: str = "") -> None:
        """A ValueError for what a task of ``n_actions`` actions refuses; none here."""


@dataclasses.dataclass(frozen=True)
class GreedyOptions(PlannerOptions):
    """The greedy planner on U through the model (Eq. 5-6).

    Attributes:
      lookahead: Control steps looked ahead per decision (2 for the bicycle, Sec. 4.3).
      hold: Control steps each action of a branch is held for (1: Eq. 5-6 as written).
      tail: Control steps of the neutral action after each branch before U is read.
      tail_top: With a tail and lookahead > 1: the continuations of each first action, best
        first by U without the tail, that get the tail (0: all of them).
      noise_samples: k noise draws averaged per branch (Eq. 6); 0: the noise-free model.
      commit: Control steps each decision's first action is followed for before the next
        decision (1: a decision every step; at most ``hold``, the steps its branch held it).
    """

    CONSTRAINTS = {
        "lookahead": Integer(1, 4, why="|A|^lookahead branches per decision"),
        "hold": Integer(1),
        "tail": Integer(0),
        "tail_top": Integer(0),
        "noise_samples": Integer(0),
        "commit": Integer(1),
    }

    lookahead: int = 1
    hold: int = 1
    tail: int = 0
    tail_top: int = 0
    noise_samples: int = 0
    commit: int = 1

    def check(self) -> None:
        if self.commit > self.hold:
            raise ValueError(f"planner.commit={self.commit!r} with planner.hold={self.hold!r} "
                             "(a decision is followed for at most the steps its branch held "
                             f"the action; raise hold or lower commit to at most {self.hold}).")
        if self.tail_top and not self.tail:
            raise ValueError(f"planner.tail_top={self.tail_top!r} with planner.tail=0 (no "
                             "tail to give the continuations; leave tail_top at 0).")
        if self.tail_top and self.lookahead == 1:
            raise ValueError(f"planner.tail_top={self.tail_top!r} with planner.lookahead=1 "
                             "(each first action has one continuation; leave tail_top at 0).")

    def horizon(self) -> int:
        return branch_horizon(self.lookahead, self.hold, self.tail)

    def batch(self, n_actions: int) -> tuple[int, int, str]:
        steps = self.horizon()
        if self.tail_top and self.tail and self.lookahead > 1:
            steps += branch_horizon(self.lookahead, self.hold)  # the branches without the tail
        shown = ", ".join(f"{name}={getattr(self, name)!r}"
                          for name in ("lookahead", "hold", "tail"))
        return n_actions ** self.lookahead, steps, shown

    def simulated_steps(self, n_actions: int) -> float:
        return super().simulated_steps(n_actions) / self.commit  # one decision per commit

    def check_task(self, n_actions: int, prefix: str = "") -> None:
        continuations = n_actions ** (self.lookahead - 1)
        if self.tail and self.tail_top > continuations:
            raise ValueError(
                f"{prefix}tail_top must lie in [0, {continuations}] on this task (the "
                f"|A|^(lookahead - 1) = {n_actions}^{self.lookahead - 1} continuations "
                f"of each first action; 0: all), got {self.tail_top!r}."
            )


@dataclasses.dataclass(frozen=True)
class SamplingOptions(PlannerOptions):
    """The receding-horizon sampling planner (`aipol_mj.aipol.planning.sampling`).

    Attributes:
      method: 'sampling' (predictive sampling) or 'cem' (the cross-entropy method).
      sequences: Uniform random sequences per batch.
      segments: Held segments per sequence.
      segment_steps: Control steps each segment's action is held for; the horizon is
        ``segments * segment_steps`` control steps.
      replan: Control steps between replans (1 <= replan <= horizon).
      mutations: Mutations of the warm start per batch.
      iterations: Batches per replan for 'cem' (1 for 'sampling').
      elites: Best sequences that update the 'cem' distribution.
      along: Weight of the mean U at the segment ends, added to U at the end (0: the end).
      to_region: Score a sequence that ends in the near-goal agent's region above any that
        does not (needs a near-goal agent).
      seed: Seeds the sampler at every new episode.
    """

    CONSTRAINTS = {
        "method": Options(METHODS),
        "sequences": Integer(1),
        "segments": Integer(1),
        "segment_steps": Integer(1),
        "replan": Integer(1),
        "mutations": Integer(0),
        "iterations": Integer(1),
        "elites": Integer(1),
        "along": Real(0.0, closed=True),
        "to_region": Flag(),
        "seed": Integer(0),
    }

    method: str = "sampling"
    sequences: int = 48
    segments: int = 8
    segment_steps: int = 6
    replan: int = 6
    mutations: int = 16
    iterations: int = 1
    elites: int = 8
    along: float = 0.0
    to_region: bool = False
    seed: int = 0

    def check(self) -> None:
        if self.replan > self.horizon():
            raise ValueError(f"planner_options replan must lie in [1, segments * segment_steps"
                             f" = {self.horizon()}], got {self.replan!r}.")
        if self.method != "cem" and self.iterations != 1:
            raise ValueError(f"planner_options iterations={self.iterations!r} with method="
                             f"{self.method!r} (only 'cem' runs several batches per replan; "
                             "leave iterations at 1).")

    def horizon(self) -> int:
        return self.segments * self.segment_steps

    def batch(self, n_actions: int) -> tuple[int, int, str]:
        names = ("sequences", "mutations", "segments", "segment_steps")
        shown = ", ".join(f"{name}={getattr(self, name)!r}" for name in names)
        return (1 + self.mutations + self.sequences, self.horizon(),
                f"planner_options {shown}")

    def simulated_steps(self, n_actions: int) -> float:
        # One batch per iteration at each replan.
        return super().simulated_steps(n_actions) * self.iterations / self.replan
