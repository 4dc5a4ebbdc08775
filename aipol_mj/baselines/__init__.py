"""Baseline agents the paper compares AIPoL with: SARSA(lambda) with tile coding (Sec. 4.2)."""

from aipol_mj.baselines.sarsa import SarsaConfig, SarsaLambda

__all__ = ["SarsaConfig", "SarsaLambda"]
