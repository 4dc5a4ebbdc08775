"""The package's validation errors, in one form: "Unknown X; valid: ...", "X must ...".

Imports nothing heavier than numpy, so that every layer can use it.
"""

from __future__ import annotations

import math
import numbers
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np


def validate_choice(kind: str, value: str, valid: Sequence[str]) -> str:
    """Returns ``value`` if it is one of ``valid``, else raises a ValueError naming them."""
    # Compared one by one and by type, so that arrays or unhashable values are refused too.
    if not any(isinstance(value, type(choice)) and value == choice for choice in valid):
        raise ValueError(f"Unknown {kind} {value!r}; valid: {', '.join(map(repr, valid))}.")
    return value


def validate_keys(kind: str, value: Any, valid: Sequence[str]) -> dict:
    """``value``, a mapping whose keys are all in ``valid``, as a dict; else a ValueError
    naming ``kind``'s unknown keys and the valid ones (or that it must be a dict)."""
    if not isinstance(value, Mapping):
        raise ValueError(f"{kind} must be a dict, got {value!r}.")
    unknown = sorted(map(repr, set(value) - set(valid)))
    if unknown:
        raise ValueError(
            f"Unknown {kind} {', '.join(unknown)}; valid: {', '.join(map(repr, valid))}."
        )
    return dict(value)


def validate_number(
    name: str,
    value: Any,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    allow_inf: bool = False,
    unit: str = "",
) -> float:
    """Returns ``value`` as a float if it is a real number in range, else raises a ValueError.

    Booleans, strings, None and arrays are refused (``True`` is not a friction), so are NaN and,
    unless ``allow_inf``, infinities. ``low_open`` excludes ``low`` itself.
    """
    unit = f" {unit}" if unit else ""
    if low is not None and high is not None:
        valid = f"lie in {'(' if low_open else '['}{float(low)}, {float(high)}]{unit}"
    elif low is not None:
        valid = f"be a number {'>' if low_open else '>='} {float(low)}{unit}"
    elif high is not None:
        valid = f"be a number <= {float(high)}{unit}"
    else:
        valid = f"be a finite number{unit}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must {valid}, got {value!r}.")
    try:
        number = float(value)
    except OverflowError:  # an int beyond float range, such as 10**400
        raise ValueError(
            f"{name} must {valid}, got an integer of about {_digits(value)} digits."
        ) from None
    if math.isnan(number) or (math.isinf(number) and not allow_inf):
        raise ValueError(f"{name} must {valid}, got {value!r}.")
    too_low = low is not None and (number <= low if low_open else number < low)
    if too_low or (high is not None and number > high):
        raise ValueError(f"{name} must {valid}, got {value!r}.")
    return number


def _digits(value: numbers.Integral) -> int:
    """Decimal digits of a big int, about (str() refuses ints beyond 4,300 digits)."""
    return int(int(value).bit_length() * math.log10(2)) + 1


def validate_bool(name: str, value: Any) -> bool:
    """Returns ``value`` if it is True or False (numpy's too), else raises a ValueError."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}.")
    return bool(value)


def _unwritable(folder: Path) -> str | None:
    """Why no file can be written in ``folder`` (created if needed), or None if one can."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        return f"cannot create it ({error.strerror or type(error).__name__})"
    try:
        handle, probe = tempfile.mkstemp(prefix=".write-check-", dir=folder)
        os.close(handle)
        os.unlink(probe)
    except OSError as error:
        return f"cannot write in it ({error.strerror or type(error).__name__})"
    return None


def validate_output_folder(path: str | os.PathLike, what: str = "output folder") -> Path:
    """Creates the folder ``path`` if needed and checks that a file can be written in it.

    Run before any work, so that a long run never ends on an unwritable path. The check
    writes and removes a file: permission bits alone miss read-only mounts and /proc.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"The {what} {folder} is a file, not a folder.")
    reason = _unwritable(folder)
    if reason:
        raise ValueError(f"Unusable {what} {folder}: {reason}.")
    return folder


def validate_output_file(path: str | os.PathLike, what: str = "output file") -> Path:
    """Checks that the file ``path`` can be written (its folder created); returns it.

    A folder is refused: a file path names the file to write, never the folder to put it in.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"The {what} {path} is a folder; give a file path inside it.")
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"Cannot write the {what} {path}: permission denied.")
    if path.parent.exists() and not path.parent.is_dir():
        raise ValueError(f"Cannot write the {what} {path}: {path.parent} is a file.")
    reason = _unwritable(path.parent)
    if reason:
        raise ValueError(f"Cannot write the {what} {path}: its folder {path.parent}: {reason}.")
    return path
