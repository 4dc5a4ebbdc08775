"""The file format of a fitted AIPoL agent: one ``.npz`` of plain arrays, never a pickle.

Layout: ``metadata`` (UTF-8 JSON as uint8: format version, config, the task's signature,
the rankers' parameters and scalar attributes), one array per learned array (the agent's
own, and ``ranker/<name>/<attribute>`` for each RankSVM), and ``sha256``, a digest of all of
them. Reading checks the digest, so a truncated or altered file raises a ValueError instead
of loading something else than what was saved. The digest guards integrity, not
authenticity: whoever can write the file can also write a matching digest.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from dm_control.rl import control

from aipol_mj import archive, suite
from aipol_mj.ranking import RankSVM

FORMAT = "aipol_mj.AIPoL"
FORMAT_VERSION = 1
_SUITE_MODULE = "aipol_mj.suite."


def task_signature(env: control.Environment) -> dict[str, Any]:
    """What identifies the task an agent was fitted for: class, observations, actions."""
    task = env.task
    # A wrapped task (dm_control's, made AIPoL-ready) is identified by the task it wraps.
    task_class = type(getattr(task, "inner", task))
    module = type(task).__module__
    domain = task_name = None
    if isinstance(getattr(task, "name", None), tuple):  # dm_control's task made AIPoL-ready
        domain, task_name = task.name
    elif module.startswith(_SUITE_MODULE):
        domain = module[len(_SUITE_MODULE) :]
        tasks = suite.TASKS_BY_DOMAIN.get(domain, ())
        # A domain with one task names it; otherwise the task is left open.
        task_name = tasks[0] if len(tasks) == 1 else None
    layout = [[key, int(np.prod(spec.shape))] for key, spec in env.observation_spec().items()]
    return {
        "domain": domain,
        "task": task_name,
        "task_class": f"{task_class.__module__}.{task_class.__qualname__}",
        "observation_layout": layout,
        "actions": np.asarray(task.actions, dtype=float).tolist(),
        "control_timestep": float(env.control_timestep()),
    }


def check_compatible(expected: dict[str, Any], actual: dict[str, Any]) -> None:
    """Raises a ValueError naming what differs between two task signatures."""
    problems = []
    if expected["task_class"] != actual["task_class"]:
        problems.append(f"task {actual['task_class']} instead of {expected['task_class']}")
    if expected["observation_layout"] != actual["observation_layout"]:
        problems.append(
            f"observations {actual['observation_layout']} instead of "
            f"{expected['observation_layout']}"
        )
    same_actions = np.shape(expected["actions"]) == np.shape(actual["actions"]) and np.allclose(
        expected["actions"], actual["actions"]
    )
    if not same_actions:
        problems.append(f"actions {actual['actions']} instead of {expected['actions']}")
    if not np.isclose(expected["control_timestep"], actual["control_timestep"]):
        problems.append(
            f"control timestep {actual['control_timestep']} s instead of "
            f"{expected['control_timestep']} s"
        )
    if problems:
        raise ValueError(
            "The agent was fitted for another task than this env's: " + "; ".join(problems) + "."
        )


def _digest(metadata: bytes, arrays: dict[str, np.ndarray]) -> str:
    digest = hashlib.sha256(metadata)
    for name in sorted(arrays):
        array = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}|{array.dtype.str}|{array.shape}|".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def _ranker_parts(name: str, ranker: RankSVM) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    scalars, arrays = {}, {}
    for attribute, value in vars(ranker).items():
        if not attribute.endswith("_") or attribute.startswith("_"):
            continue
        if value is None or isinstance(value, (bool, int, float, str)):
            scalars[attribute] = value
        elif isinstance(value, (np.integer, np.floating)):
            scalars[attribute] = value.item()
        else:
            array = np.asarray(value)
            if array.dtype.hasobject:
                raise ValueError(f"RankSVM attribute {attribute} is not plain data.")
            arrays[f"ranker/{name}/{attribute}"] = array
    params = {key: (value.item() if isinstance(value, np.generic) else value)
              for key, value in ranker.get_params().items()}
    return {"params": params, "scalars": scalars}, arrays


def write(
    path: str | os.PathLike,
    metadata: dict[str, Any],
    arrays: dict[str, np.ndarray],
    rankers: dict[str, RankSVM],
) -> Path:
    """Writes an agent file; ``.npz`` is appended to ``path`` when missing."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(
            f"{path} is a folder; give the agent file's path, such as {path / 'agent.npz'}."
        )
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    arrays = {name: np.asarray(value) for name, value in arrays.items()}
    ranker_metadata = {}
    for name, ranker in rankers.items():
        ranker_metadata[name], ranker_arrays = _ranker_parts(name, ranker)
        arrays.update(ranker_arrays)
    document = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        **metadata,
        "rankers": ranker_metadata,
        "arrays": sorted(arrays),
    }
    encoded = json.dumps(document, sort_keys=True).encode()
    contents = {"metadata": np.frombuffer(encoded, dtype=np.uint8), **arrays}
    contents["sha256"] = np.array(_digest(encoded, arrays))
    # Atomic, no stray temporary file, the umask's mode (aipol_mj.archive).
    return archive.write_npz(path, contents)


_NEVER_UNPICKLED = "agent files hold plain arrays and JSON and are never unpickled"
# What `AIPoL.save` writes besides the format fields: metadata key -> JSON type(s).
_METADATA = {
    "config": dict,
    "task": dict,
    "fit_seconds": dict,
    "q_constraints_available": (int, type(None)),
}
_TASK_KEYS = ("task_class", "observation_layout", "actions", "control_timestep")
_ARRAYS = (
    "actions",
    "action_features",
    "feature_columns",
    "feature_low",
    "feature_high",
    "cd_observations",
    "cd_lengths",
)


def _kind_of_file(path: Path) -> str:
    """What a file that is not a zip archive looks like, from its first bytes."""
    with path.open("rb") as stream:
        head = stream.read(8)
    if not head:
        return "an empty file"
    if head.startswith(b"\x93NUMPY"):
        return "a single .npy array"
    if head[:1] == b"\x80" or head[:1] in (b"(", b"]", b"}"):
        return "it looks like a pickle"
    return "unrecognised bytes"


def _not_agent(path: Path, what: str) -> ValueError:
    return ValueError(f"{path} is not a readable AIPoL agent file: {what}; {_NEVER_UNPICKLED}.")


def read(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, np.ndarray], dict]:
    """Reads an agent file: (metadata, arrays, fitted rankers), or raises a ValueError.

    Nothing in the file is ever unpickled: a pickle, a ``.npy`` or an archive holding Python
    objects is refused, with a message saying what the file is not.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path} is a folder, not an agent file (.npz).")
    if not path.is_file():
        raise ValueError(f"{path}: no such agent file.")
    if not zipfile.is_zipfile(path):
        raise _not_agent(path, f"not an npz archive ({_kind_of_file(path)})")
    try:  # sizes and shapes checked from the headers before anything is inflated
        contents = archive.read_npz(path)
    except archive.ArchiveError as error:
        raise _not_agent(path, error.reason) from None
    for reserved in ("metadata", "sha256"):
        if not isinstance(contents.get(reserved), np.ndarray):
            raise _not_agent(path, f"an npz archive without the {reserved!r} array")
    try:
        encoded = contents.pop("metadata").tobytes()
        document = json.loads(encoded.decode())
        stored_digest = str(contents.pop("sha256"))
    except (ValueError, UnicodeDecodeError):
        raise _not_agent(path, "its metadata is not JSON (truncated or corrupt?)") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise ValueError(f"{path} is not an AIPoL agent file (format {FORMAT!r} expected).")
    if document.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{path} has format version {document.get('format_version')!r}; this version of "
            f"aipol_mj reads version {FORMAT_VERSION}."
        )
    if any(not isinstance(a, np.ndarray) for a in contents.values()) or (
        sorted(contents) != document.get("arrays")
        or _digest(encoded, contents) != stored_digest
    ):
        raise ValueError(f"{path} has been altered since it was written (digest mismatch).")
    _check_document(path, document, contents)
    rankers = {}
    for name, parts in document.pop("rankers").items():
        rankers[name] = _read_ranker(path, name, parts, contents)
    return document, contents, rankers


def _check_document(path: Path, document: dict, arrays: dict[str, np.ndarray]) -> None:
    """Refuses a well-formed file that lacks what an agent needs (a file made by hand)."""

    def incomplete(what: str) -> ValueError:
        return ValueError(f"{path} is an incomplete AIPoL agent file: {what}.")

    for key, kinds in _METADATA.items():
        if key not in document:
            raise incomplete(f"no {key!r} in its metadata")
        if not isinstance(document[key], kinds) or isinstance(document[key], bool):
            raise incomplete(f"its {key!r} is {type(document[key]).__name__}")
    missing = [key for key in _TASK_KEYS if key not in document["task"]]
    if missing:
        raise incomplete(f"its task signature lacks {', '.join(map(repr, missing))}")
    for name in _ARRAYS:
        if name not in arrays:
            raise incomplete(f"no {name!r} array")
        if arrays[name].dtype.kind not in "biuf":
            raise incomplete(f"{name!r} holds {arrays[name].dtype}, not numbers")
    lengths, observations = arrays["cd_lengths"], arrays["cd_observations"]
    if lengths.ndim != 1 or lengths.size == 0 or lengths.min() < 1:
        raise incomplete("'cd_lengths' must be positive counter-demonstration lengths")
    if observations.ndim != 2 or lengths.sum() != observations.shape[0]:
        raise incomplete("'cd_lengths' do not add up to the rows of 'cd_observations'")
    rankers = document.get("rankers")
    if not isinstance(rankers, dict) or "u" not in rankers:
        raise incomplete("no ranker 'u' (the pseudo-value U)")
    if document["config"].get("model_free") is True and "q" not in rankers:
        raise incomplete("a model-free config without the ranker 'q'")


_RANKER_PARAMS = tuple(RankSVM().get_params())


def _read_ranker(path: Path, name: str, parts: Any, arrays: dict[str, np.ndarray]) -> RankSVM:
    def bad(what: str) -> ValueError:
        return ValueError(f"{path}: ranker {name!r} {what}.")

    if not isinstance(parts, dict) or not isinstance(parts.get("params"), dict):
        raise bad("has no parameters")
    unknown = sorted(map(repr, set(parts["params"]) - set(_RANKER_PARAMS)))
    if unknown:
        raise bad(
            f"names unknown parameters {', '.join(unknown)}; valid: "
            f"{', '.join(map(repr, _RANKER_PARAMS))}"
        )
    ranker = RankSVM(**parts["params"])
    try:
        ranker._check_params()
    except ValueError as error:
        raise bad(f"has a bad parameter: {error}") from None
    scalars = parts.get("scalars", {})
    if not isinstance(scalars, dict):
        raise bad("has no fitted scalars")
    prefix = f"ranker/{name}/"
    fitted = {**scalars, **{k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}}
    for attribute, value in fitted.items():
        # Only fitted attributes (trailing underscore), never methods or private state.
        if not attribute.endswith("_") or attribute.startswith("_") or hasattr(RankSVM, attribute):
            raise bad(f"sets {attribute!r}, not a fitted attribute of RankSVM")
        if attribute in scalars and not (
            value is None or isinstance(value, (bool, int, float, str))
        ):
            raise bad(f"has a non-scalar {attribute!r}")
        setattr(ranker, attribute, value)
    for key in [k for k in arrays if k.startswith(prefix)]:
        del arrays[key]
    needed = ("coef_",) if ranker.kernel == "linear" else ("landmarks_", "dual_coef_", "gamma_")
    for attribute in (*needed, "n_features_in_"):
        if getattr(ranker, attribute, None) is None:
            raise bad(f"lacks its fitted {attribute!r}")
    if ranker.kernel == "rbf":
        landmarks, coef = np.asarray(ranker.landmarks_), np.asarray(ranker.dual_coef_)
        if landmarks.ndim != 2 or coef.shape != landmarks.shape[:1]:
            raise bad("has landmarks_ and dual_coef_ of mismatched shapes")
        if landmarks.shape[1] != ranker.n_features_in_:
            raise bad("has landmarks_ of another width than n_features_in_")
    return ranker


def load_env(signature: dict[str, Any], path: str | os.PathLike) -> control.Environment:
    """The suite env an agent file was made for (default task arguments)."""
    if signature.get("domain") is None or signature.get("task") is None:
        raise ValueError(
            f"{path} was fitted on {signature['task_class']}, not a task aipol_mj.suite can "
            "build; pass env= to AIPoL.load."
        )
    return suite.load(signature["domain"], signature["task"])
