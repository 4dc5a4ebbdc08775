"""aipol_mj: Anti Imitation-based Policy Learning on a MuJoCo suite."""

__version__ = "0.1.0"
