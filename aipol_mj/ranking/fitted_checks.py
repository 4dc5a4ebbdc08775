"""What a restored `RankSVM`'s learned attributes must be before it scores: present, finite,
of matching shapes, for the kernel its parameters name."""

from __future__ import annotations

import numbers

import numpy as np


def check_kernel_state(state: dict, kernel: str) -> None:
    """A ValueError naming the attribute unless ``state`` (the fitted attributes by name)
    is a usable fit of the ``kernel`` ('linear' or 'rbf')."""
    linear = kernel == "linear"
    needed = ("coef_",) if linear else ("landmarks_", "dual_coef_", "gamma_")
    for attribute in (*needed, "n_features_in_"):
        if state.get(attribute) is None:
            raise ValueError(f"lacks its fitted {attribute!r}")
    width = state["n_features_in_"]
    if isinstance(width, bool) or not isinstance(width, numbers.Integral) or width < 1:
        raise ValueError(f"has n_features_in_ {width!r}, not a positive integer")
    shapes = {"coef_": (width,)} if linear else {"dual_coef_": None,
                                                  "landmarks_": (None, width)}
    for attribute, shape in shapes.items():
        value = np.asarray(state[attribute])
        if value.dtype.kind not in "biuf" or not np.isfinite(value).all():
            raise ValueError(f"has a {attribute!r} that is not all finite numbers")
        if shape is not None and (value.ndim != len(shape) or any(
                n is not None and n != m for n, m in zip(shape, value.shape, strict=False))):
            raise ValueError(f"has a {attribute!r} of shape {value.shape}, not {shape}")
    if not linear:
        landmarks, coef = np.asarray(state["landmarks_"]), np.asarray(state["dual_coef_"])
        if coef.shape != landmarks.shape[:1]:
            raise ValueError("has landmarks_ and dual_coef_ of mismatched shapes")
        gamma = state["gamma_"]
        if (isinstance(gamma, bool) or not isinstance(gamma, numbers.Real)
                or not np.isfinite(gamma) or gamma <= 0):
            raise ValueError(f"has gamma_ {gamma!r}, not a positive finite number")
