"""The options of the value stage: U's (Alg. 1, Eq. 4) and, model-free, Q's (Alg. 2)."""

from __future__ import annotations

import dataclasses

from aipol_mj.aipol.options import StageOptions
from aipol_mj.aipol.value.feature_maps import FEATURE_MAPS
from aipol_mj.params import Flag, Integer, Options, Real, Text
from aipol_mj.ranking.registry import RANKERS

#: Units of the kernels' features (`aipol_mj.aipol.value.features.StateFeatures`).
FEATURE_UNITS = ("scaled", "paper")


@dataclasses.dataclass(frozen=True)
class RankerOptions(StageOptions):
    """A ranker of ``aipol_mj.ranking.RANKERS`` and its hyper-parameters.

    Attributes:
      name: The registered ranker.
      C: Its regularisation (RankSVM's C1 of U, C2 of Q).
      gamma: Its Gaussian kernel's 1/sigma^2 on the scaled features (not read beside the
        'quadratic' feature map, which is fitted by a linear ranker).
    """

    PREFIX = "ranker."
    CONSTRAINTS = {"name": Options(lambda: tuple(RANKERS)), "C": Real(), "gamma": Real()}

    name: str = "rank_svm"
    C: float = 1e3
    gamma: float = 1e-3


def _check_gamma(options, prefix: str) -> None:
    ranker = options.ranker
    if options.features == "quadratic" and ranker.gamma != ranker.default("gamma"):
        raise ValueError(f"{prefix}.ranker.gamma={ranker.gamma!r} with {prefix}.features="
                         "'quadratic' (the quadratic map is fitted by a linear ranker; leave "
                         f"gamma at {ranker.default('gamma')!r}).")


@dataclasses.dataclass(frozen=True)
class UOptions(StageOptions):
    """The pseudo-value U.

    Attributes:
      ranker: Its ranker and hyper-parameters (Table 1's C1 and 1/sigma1^2).
      features: Its feature map: 'rbf', the Gaussian-kernel RankSVM (the paper's), or
        'quadratic', a linear ranker on the centred features and their pairwise products.
      units: Units of the state features (U's and Q's): 'scaled', each coordinate to [0, 1]
        by the task's bounds, angles as (cos, sin); or 'paper', the paper's physical units.
      unknown: > 0: U far from every CD state falls to U's lowest CD score, with a Gaussian
        weight of this 1/sigma^2 on the distance to the nearest CD state; 0: off.
      ensemble: Rankers U is the mean of, each fitted on its own ``cd.n_cds`` CDs and scaled
        by its scores' spread on them; the first is the one ranker of 1.
    """

    PREFIX = "u."
    NESTED = {"ranker": RankerOptions}
    CONSTRAINTS = {
        "features": Options(FEATURE_MAPS),
        "units": Options(FEATURE_UNITS),
        "unknown": Real(0.0, closed=True),
        "ensemble": Integer(1),
    }

    ranker: RankerOptions = RankerOptions()
    features: str = "rbf"
    units: str = "scaled"
    unknown: float = 0.0
    ensemble: int = 1

    def check(self) -> None:
        _check_gamma(self, "u")


@dataclasses.dataclass(frozen=True)
class QOptions(StageOptions):
    """The pseudo Q-value of a model-free agent (Alg. 2; Table 1's nb const, C2, 1/sigma2^2).

    Attributes:
      ranker: Its ranker and hyper-parameters.
      features: Its feature map, as U's ('quadratic': products of state and action features).
      constraints: Ranking constraints sampled to learn Q.
      eta: Proximity threshold of Eq. 12, a fraction of the feature space's diameter.
      horizon: 1: Eq. 13 compares U(s') - U(s); 2: the two-step form of Sec. 4.3.
      tail: Neutral steps each trace coasts after its ``horizon`` random actions before
        Eq. 13 reads U.
      sequence: False: Q ranks (s, a_1), Alg. 2's pairs; True: (s, a_1, ..., a_horizon),
        every random action of the trace, and pi_Q maximises over the action sequences and
        acts the first of the best (deciding again at the next step).
      hold: Steps each random action of a trace is held (an option of ``hold`` steps);
        Eq. 13 reads U after ``horizon * hold + tail`` steps. 1: Alg. 2's traces.
      commit: pi_Q keeps its action for ``hold`` steps before deciding again (the option
        executed as the traces held it); False: it decides at every step.
      memory: The actions taken in the last ``memory`` steps before s, which Q's rows also
        hold (the actuator states the observation leaves out, as the MuJoCo bicycle's rider
        servo); each trace draws them at random before its own actions, and pi_Q remembers
        its own. 0: Alg. 2's rows.
      mirror: Add every constraint mirrored, state and action together.
      transitions: Random-controller transitions collected for the triplets (s, a, s').
      episode_length: Length of each random-controller episode collecting them.
      start: Start of those episodes: a name of ``task.STARTS``.
    """

    PREFIX = "q."
    NESTED = {"ranker": RankerOptions}
    CONSTRAINTS = {
        "features": Options(FEATURE_MAPS),
        "constraints": Integer(1),
        "eta": Real(0.0, 1.0),
        "horizon": Options((1, 2), "1 or 2"),
        "tail": Integer(0),
        "sequence": Flag(),
        "hold": Integer(1),
        "commit": Flag(),
        "memory": Integer(0),
        "mirror": Flag(),
        "transitions": Integer(1),
        "episode_length": Integer(2, why="an episode must hold one triplet"),
        "start": Text("a start name"),
    }

    ranker: RankerOptions = RankerOptions()
    features: str = "rbf"
    constraints: int = 500
    eta: float = 0.10
    horizon: int = 1
    tail: int = 0
    sequence: bool = False
    hold: int = 1
    commit: bool = False
    memory: int = 0
    mirror: bool = False
    transitions: int = 3000
    episode_length: int = 100
    start: str = "uniform"

    def check(self) -> None:
        _check_gamma(self, "q")
        if self.sequence and self.horizon < 2:
            raise ValueError("q.sequence=True with q.horizon=1: a sequence of one action is "
                             "Alg. 2's pair; set q.horizon=2 or q.sequence=False.")
        if self.commit and self.hold == 1:
            raise ValueError("q.commit=True with q.hold=1: there is no held action to keep; "
                             "set q.hold >= 2 or q.commit=False.")
        least = self.period + 1
        if self.episode_length < least:
            raise ValueError(
                f"q_episode_length must be an integer >= {least} (an episode must hold one "
                f"triplet: q_memory + q_horizon * q_hold + q_tail + 1 steps), got "
                f"{self.episode_length!r}."
            )

    @property
    def period(self) -> int:
        """The steps of one trace: its remembered actions, its held random actions, then
        the tail."""
        return self.memory + self.horizon * self.hold + self.tail
