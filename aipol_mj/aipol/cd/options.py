"""The options of the counter-demonstrations stage (Table 1, "CD"; docs/energy.md's damping)."""

from __future__ import annotations

import dataclasses

from aipol_mj.aipol.cd.generators import CD_GENERATORS
from aipol_mj.aipol.options import StageOptions
from aipol_mj.params import Flag, Integer, Options, Real, Text

CD_RANKINGS = ("within", "steps_to_end")
DAMPING_MODES = ("add", "floor", "add_below")


@dataclasses.dataclass(frozen=True)
class CDOptions(StageOptions):
    """How the CDs are made and ranked.

    Attributes:
      generator: A name of ``CD_GENERATORS``: 'neutral' (the all-zero action) or 'random'
        (uniform over ``task.actions``).
      n_cds: Number of counter-demonstrations (per ranker of U's ensemble).
      length: States per CD (the start included); a CD ends earlier if its episode ends.
      start: Start of each CD: a name of ``task.STARTS`` ('target' or 'random').
      ranking: 'within': each CD's states in time order, no pair across CDs (Eq. 3);
        'steps_to_end': every state ranked by its steps to the end of its CD.
      mirror: Add every CD mirrored by the task's state symmetry (U then fitted symmetric).
      damping: Damping added to every hinge joint of a copy of the physics the CDs run in
        (the agent plans in the true physics; `aipol_mj.aipol.cd.dissipation`); 0: none.
      slide_damping: As ``damping``, for the slide joints.
      damping_mode: 'add': the dampings add to the joints' own; 'floor': they raise each
        joint's to at least that value; 'add_below': they add to all the joints of their
        type only if the largest own damping among them is below that value.
      cut: Keep each CD only up to its first state farthest from its start.
    """

    PREFIX = "cd."
    CONSTRAINTS = {
        "generator": Options(lambda: tuple(CD_GENERATORS)),
        "n_cds": Integer(1),
        "length": Integer(2, why="a CD ranks at least two states"),
        "start": Text("a start name"),
        "ranking": Options(CD_RANKINGS),
        "mirror": Flag(),
        "damping": Real(0.0, closed=True),
        "slide_damping": Real(0.0, closed=True),
        "damping_mode": Options(DAMPING_MODES),
        "cut": Flag(),
    }

    generator: str = "neutral"
    n_cds: int = 1
    length: int = 1000
    start: str = "target"
    ranking: str = "within"
    mirror: bool = False
    damping: float = 0.0
    slide_damping: float = 0.0
    damping_mode: str = "add"
    cut: bool = False

    def check(self) -> None:
        if self.damping == 0 and self.slide_damping == 0 and self.damping_mode != "add":
            raise ValueError(f"cd.damping_mode={self.damping_mode!r} with cd.damping=0 and "
                             "cd.slide_damping=0 (no damping to apply; leave it at 'add').")
