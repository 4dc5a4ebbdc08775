"""The CD stage of `AIPoL.fit`: the CDs of a config (its generator, in the damped copy of
the physics where asked, cut to their informative part), and the CDs each of U's rankers
is fitted on (mirrored with ``mirror``)."""

from __future__ import annotations

import numpy as np
from dm_control.rl import control

from aipol_mj.aipol.cd import dissipation
from aipol_mj.aipol.cd.counterdemo import CounterDemonstration, observation_symmetries
from aipol_mj.aipol.cd.generators import CD_GENERATORS
from aipol_mj.aipol.cd.options import CDOptions


def generate(env: control.Environment, options: CDOptions, count: int,
             seed: int) -> list[CounterDemonstration]:
    """``count`` CDs of ``options``' generator: in the damped copy of the physics where
    ``options`` damp it (docs/energy.md; pi_U plans in env's), each cut to its informative part
    with ``cut``."""
    cds = CD_GENERATORS[options.generator](
        dissipation.cd_environment(env, options), count, options.length, options.start, seed)
    return dissipation.informative_parts(env, cds) if options.cut else cds


def members(cds: list[CounterDemonstration], options: CDOptions,
            task) -> list[list[np.ndarray]]:
    """The CD observations of each of U's rankers (``n_cds`` each), each CD mirrored after
    them with ``mirror`` (the task's state symmetry)."""
    observations = [cd.observations for cd in cds]
    mirrors = observation_symmetries(task) if options.mirror else ()
    groups = []
    for first in range(0, len(observations), options.n_cds):
        demonstrations = observations[first:first + options.n_cds]
        groups.append(demonstrations + [cd * signs for signs in mirrors
                                        for cd in demonstrations])
    return groups


def known_observations(cds: list[CounterDemonstration], options: CDOptions,
                       task) -> np.ndarray:
    """The CD states U was fitted on: with ``mirror``, their mirror images too (U is as
    known at a state's mirror as at the state)."""
    observations = [cd.observations for cd in cds]
    mirrors = observation_symmetries(task) if options.mirror else ()
    return np.concatenate(observations + [o * signs for signs in mirrors
                                          for o in observations])
