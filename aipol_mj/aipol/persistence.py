"""The file format of a fitted AIPoL agent: one ``.npz`` of plain arrays, never a pickle.

Layout: ``metadata`` (UTF-8 JSON as uint8: format version, config, the task's signature with
its arguments (`task_arguments`: friction, speed, action set...), each ranker's registered
name, parameters and scalar attributes), one array per learned array
(the agent's own, and ``ranker/<name>/<attribute>`` for each ranker's declared
``fitted_state()``), and ``sha256``, a digest of all of them. Reading checks the digest, so
a truncated or altered file raises a ValueError instead of loading something else than what
was saved, and then the content: a file whose arrays do not make an agent is refused too.
The digest guards integrity, not authenticity: whoever can write the file can also write a
matching digest.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import json
import math
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from dm_control.rl import control

from aipol_mj import archive, suite
from aipol_mj.ranking import Ranker, ranker_name, restore_ranker
from aipol_mj.suite import dm_control_tasks, protocol
from aipol_mj.suite.environment import step_limit

FORMAT = "aipol_mj.AIPoL"
FORMAT_VERSION = 1
_SUITE_MODULE = "aipol_mj.suite."


#: Task arguments that set up an episode (its length, its start, whether success ends it), not
#: the task the agent learned: recorded and rebuilt by `load_env`, but not compared by
#: `check_compatible`, so that an agent may play episodes of other lengths or from other starts.
EPISODE_ARGUMENTS = ("time_limit", "start", "stop_on_success")
# A task keeps its named action set as `action_set`; `actions` are that set's rows.
_ARGUMENT_ATTRIBUTES = {"actions": "action_set"}
_NOT_ARGUMENTS = ("random", "environment_kwargs")
_MISSING = object()  # a task that keeps no value of an argument


def _task_factory(domain: str, task_name: str):
    """The factory ``suite.load`` builds ``domain/task_name`` with, and the arguments it takes
    besides the factory's own (dm_control's tasks: those of `AIPoLTask`)."""
    if domain.startswith(dm_control_tasks.PREFIX):
        name = domain[len(dm_control_tasks.PREFIX):]
        module = importlib.import_module(f"dm_control.suite.{name}")
        return module.SUITE[task_name], ("start", "actions")
    if domain in suite.TASKS_BY_DOMAIN:
        return importlib.import_module(f"{_SUITE_MODULE}{domain}").SUITE[task_name], ()
    return suite._REFERENCE[domain][task_name], ()


def _plain(value: Any) -> Any:
    """``value`` as JSON (arrays as lists), or None when it is not plain data."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value if isinstance(value, (str, bool, int, float, list)) else None


def task_arguments(env: control.Environment, domain: str | None, task_name: str | None
                   ) -> dict[str, Any] | None:
    """The arguments of ``suite.load(domain, task_name, task_kwargs=...)`` that built a task
    like ``env``'s, read back from the env (``time_limit``; None: no limit) and its task (the
    others, but ``random``); None for a task the suite does not build."""
    try:
        factory, extra = _task_factory(domain, task_name)
    except (KeyError, ModuleNotFoundError, AttributeError, TypeError):
        return None
    task = env.task
    names = [n for n in inspect.signature(factory).parameters if n not in _NOT_ARGUMENTS]
    arguments = {}
    for name in dict.fromkeys([*names, *extra]):
        if name == "time_limit":
            limit = step_limit(env) * float(env.control_timestep())
            arguments[name] = float(f"{limit:.12g}") if math.isfinite(limit) else None
            continue
        value = _MISSING
        if name in _ARGUMENT_ATTRIBUTES:
            value = protocol.task_argument(task, _ARGUMENT_ATTRIBUTES[name], _MISSING)
        if value is _MISSING:
            value = protocol.task_argument(task, name, _MISSING)
        if value is not _MISSING and (value := _plain(value)) is not None:
            arguments[name] = value
    return arguments


def task_signature(env: control.Environment) -> dict[str, Any]:
    """What identifies the task an agent was fitted for: class, arguments (`task_arguments`),
    observations, actions, control step."""
    task = env.task
    # A wrapped task (dm_control's, made AIPoL-ready) is identified by the task it wraps.
    task_class = type(protocol.wrapped_task(task))
    module = type(task).__module__
    domain = task_name = None
    if protocol.task_names(task) is not None:  # dm_control's task made AIPoL-ready
        domain, task_name = protocol.task_names(task)
    elif module.startswith(_SUITE_MODULE):
        domain = module[len(_SUITE_MODULE) :]
        tasks = suite.TASKS_BY_DOMAIN.get(domain, ())
        # A domain with one task names it; otherwise the task is left open.
        task_name = tasks[0] if len(tasks) == 1 else None
    layout = [[key, int(np.prod(spec.shape))] for key, spec in env.observation_spec().items()]
    signature = {
        "domain": domain,
        "task": task_name,
        "task_class": f"{task_class.__module__}.{task_class.__qualname__}",
        "observation_layout": layout,
        "actions": np.asarray(task.actions, dtype=float).tolist(),
        "control_timestep": float(env.control_timestep()),
    }
    arguments = task_arguments(env, domain, task_name)
    if arguments is not None:  # files of a task the suite does not build have none
        signature["task_kwargs"] = arguments
    return signature


def _same(a: Any, b: Any) -> bool:
    """Whether two task arguments (JSON values) are the same: numbers to rounding."""
    if isinstance(a, bool) or isinstance(b, bool) or isinstance(a, str) or isinstance(b, str):
        return a == b
    if a is None or b is None:
        return a is b
    try:
        return bool(np.shape(a) == np.shape(b) and np.allclose(a, b, rtol=1e-9, atol=0.0))
    except (TypeError, ValueError):
        return a == b


def check_compatible(
    expected: dict[str, Any], actual: dict[str, Any], source: str | os.PathLike | None = None
) -> None:
    """Raises a ValueError naming what differs between the task signature an agent was fitted
    for (``expected``; read from the file ``source`` if given) and an env's (``actual``).

    Task arguments are compared where both signatures record them (files written before
    they were recorded have none), but the `EPISODE_ARGUMENTS`.
    """
    where = "for the agent" if source is None else "in the file"
    problems = []

    def differs(what: str, mine: Any, theirs: Any) -> None:
        problems.append(f"{what} {mine} {where}, {theirs} in this env")

    if expected["task_class"] != actual["task_class"]:
        differs("task", expected["task_class"], actual["task_class"])
    mine, theirs = expected.get("task_kwargs") or {}, actual.get("task_kwargs") or {}
    for name in sorted(set(mine) & set(theirs) - set(EPISODE_ARGUMENTS)):
        if expected["task_class"] == actual["task_class"] and not _same(mine[name], theirs[name]):
            differs(name, repr(mine[name]), repr(theirs[name]))
    if expected["observation_layout"] != actual["observation_layout"]:
        differs("observations", expected["observation_layout"], actual["observation_layout"])
    same_actions = np.shape(expected["actions"]) == np.shape(actual["actions"]) and np.allclose(
        expected["actions"], actual["actions"]
    )
    if not same_actions and not any(p.startswith("actions ") for p in problems):
        differs("actions", expected["actions"], actual["actions"])
    if not np.isclose(expected["control_timestep"], actual["control_timestep"]):
        differs("control timestep", f"{expected['control_timestep']} s",
                f"{actual['control_timestep']} s")
    if problems:
        agent = "The agent" if source is None else f"The agent of {source}"
        raise ValueError(
            f"{agent} was fitted for another task than this env's: " + "; ".join(problems) + "."
        )


def _digest(metadata: bytes, arrays: dict[str, np.ndarray]) -> str:
    digest = hashlib.sha256(metadata)
    for name in sorted(arrays):
        array = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}|{array.dtype.str}|{array.shape}|".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def _ranker_parts(name: str, ranker: Ranker) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """A ranker's declared fitted state, split into JSON scalars and arrays."""
    scalars, arrays = {}, {}
    for attribute, value in ranker.fitted_state().items():
        if isinstance(value, np.ndarray):
            arrays[f"ranker/{name}/{attribute}"] = value
        else:
            scalars[attribute] = value
    params = {key: (value.item() if isinstance(value, np.generic) else value)
              for key, value in ranker.get_params().items()}
    return {"params": params, "scalars": scalars}, arrays


def checked(path: str | os.PathLike, build, *args):
    """``build(*args)``, its ValueError prefixed with the file that holds the bad content."""
    try:
        return build(*args)
    except ValueError as error:
        raise ValueError(f"{path} is an inconsistent AIPoL agent file: {error}") from None


def write(
    path: str | os.PathLike,
    metadata: dict[str, Any],
    arrays: dict[str, np.ndarray],
    rankers: dict[str, Ranker],
) -> Path:
    """Writes an agent file; ``.npz`` is appended to ``path`` when missing.

    Each ranker is saved under its registered name (``aipol_mj.ranking.RANKERS``).
    """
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
        ranker_metadata[name]["class"] = ranker_name(ranker)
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
    except RecursionError:
        raise _not_agent(path, "its metadata is JSON nested too deep") from None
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
    task = document["task"]
    missing = [key for key in _TASK_KEYS if key not in task]
    if missing:
        raise incomplete(f"its task signature lacks {', '.join(map(repr, missing))}")
    problem = _signature_problem(task)
    if problem:
        raise ValueError(f"{path} is an inconsistent AIPoL agent file: its task signature's "
                         f"{problem}.")
    for name in ("actions", "action_features"):
        if name not in arrays:
            raise incomplete(f"no {name!r} array")
        if arrays[name].dtype.kind not in "biuf" or not np.isfinite(arrays[name]).all():
            raise incomplete(f"{name!r} holds {arrays[name].dtype}, not finite numbers")
    actions = arrays["actions"]
    if actions.shape != np.shape(task["actions"]) or not np.array_equal(
        actions, np.asarray(task["actions"], dtype=float)
    ):
        raise ValueError(f"{path} is an inconsistent AIPoL agent file: its 'actions' "
                         f"{actions.tolist()} are not its task signature's {task['actions']}.")
    if arrays["action_features"].ndim != 2 or len(arrays["action_features"]) != len(actions):
        raise incomplete("'action_features' must hold one row per action")
    rankers = document.get("rankers")
    if not isinstance(rankers, dict) or "u" not in rankers:
        raise incomplete("no ranker 'u' (the pseudo-value U)")
    config = document["config"]
    free = config.get("model_free") is True or isinstance(config.get("q"), dict)
    if free and "q" not in rankers:
        raise incomplete("a model-free config without the ranker 'q'")


def _signature_problem(task: dict) -> str | None:
    """What is wrong with a task signature read from a file, or None."""
    layout = task["observation_layout"]
    if not isinstance(layout, list) or not all(
        isinstance(e, list) and len(e) == 2 and isinstance(e[0], str)
        and isinstance(e[1], int) and not isinstance(e[1], bool) and e[1] >= 0 for e in layout
    ):
        return "'observation_layout' is not a list of [key, size]"
    step = task["control_timestep"]
    if isinstance(step, bool) or not isinstance(step, (int, float)) or not 0 < step < np.inf:
        return f"'control_timestep' {step!r} is not a positive number of seconds"
    actions = task["actions"]
    if not _finite_rows(actions):
        return "'actions' are not rows of finite numbers"
    arguments = task.get("task_kwargs", {})
    if not isinstance(arguments, dict):
        return "'task_kwargs' is not a dict"
    for name, value in arguments.items():
        plain = value is None or isinstance(value, (str, bool)) or (
            isinstance(value, (int, float)) and math.isfinite(value)
        )
        if not (plain or _finite_rows(value)):
            return f"task argument {name!r} is {value!r}, not a plain value"
    return None


def _finite_rows(rows: Any) -> bool:
    """Whether ``rows`` is a non-empty list of equal, non-empty lists of finite numbers."""
    return isinstance(rows, list) and bool(rows) and all(
        isinstance(r, list) and r and len(r) == len(rows[0]) and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x) for x in r
        ) for r in rows
    )


def _read_ranker(path: Path, name: str, parts: Any, arrays: dict[str, np.ndarray]) -> Ranker:
    if not isinstance(parts, dict) or not isinstance(parts.get("params"), dict):
        raise ValueError(f"{path}: ranker {name!r} has no parameters.")
    scalars = parts.get("scalars", {})
    if not isinstance(scalars, dict) or not all(
        value is None or isinstance(value, (bool, int, float, str)) for value in scalars.values()
    ):
        raise ValueError(f"{path}: ranker {name!r} has no plain fitted scalars.")
    prefix = f"ranker/{name}/"
    state = {**scalars, **{k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}}
    for key in [k for k in arrays if k.startswith(prefix)]:
        del arrays[key]
    try:
        # Files written before the ranker registry hold RankSVMs.
        return restore_ranker(parts.get("class", "rank_svm"), parts["params"], state)
    except (ValueError, TypeError) as error:
        raise ValueError(f"{path}: ranker {name!r} {error}.") from None


def load_env(
    signature: dict[str, Any], path: str | os.PathLike, task_kwargs: dict | None = None
) -> control.Environment:
    """The suite env an agent file was made for: its task with the file's task arguments
    (default ones for a file that records none), updated by ``task_kwargs`` (``random``)."""
    if signature.get("domain") is None or signature.get("task") is None:
        raise ValueError(
            f"{path} was fitted on {signature['task_class']}, not a task aipol_mj.suite can "
            "build; pass env= to AIPoL.load."
        )
    arguments = dict(signature.get("task_kwargs") or {})
    if arguments.get("time_limit", 0.0) is None:  # recorded as None: no limit
        arguments["time_limit"] = math.inf
    arguments.update(task_kwargs or {})
    return suite.load(signature["domain"], signature["task"], task_kwargs=arguments)


# The agent's file layout -----------------------------------------------------------------

#: Fitted arrays saved as they are: file name -> attribute (None where absent).
ARRAYS = {"actions": "actions_", "action_features": "action_features_", "noise": "noise_",
          "u_scales": "u_scales_"}
NEAR = "near_goal/"  # prefix of the near-goal agent's arrays in the file


def u_ranker_names(count: int) -> list[str]:
    """The file's names of U's rankers (``u.ensemble`` of them): 'u', then 'u_1', ..."""
    return ["u"] + [f"u_{k}" for k in range(1, count)]


def agent_arrays(agent) -> dict[str, np.ndarray]:
    """Every fitted array of ``agent``, by its name in the file: `ARRAYS`, then the parts'
    own, then the near-goal agent's under ``near_goal/``."""
    from aipol_mj.aipol.cd.counterdemo import cds_to_arrays

    arrays = {name: vars(agent)[attribute] for name, attribute in ARRAYS.items()}
    parts = {"feature": agent.features_.to_arrays(),
             "cd": cds_to_arrays(agent.counter_demonstrations_)}
    arrays.update({f"{part}_{k}": v for part, named in parts.items() for k, v in named.items()})
    if agent.near_goal_ is not None:
        arrays.update({NEAR + k: v for k, v in agent_arrays(agent.near_goal_).items()})
    return {name: value for name, value in arrays.items() if value is not None}


def agent_rankers(agent) -> dict[str, Ranker]:
    """The fitted rankers of ``agent`` by their name in the file (the near-goal agent's U:
    'near_u', 'near_u_1', ...)."""
    rankers = dict(zip(u_ranker_names(len(agent.u_members_)), agent.u_members_, strict=True))
    if agent.q_ is not None:
        rankers["q"] = agent.q_
    if agent.near_goal_ is not None:
        rankers.update({f"near_{name}": ranker
                        for name, ranker in agent_rankers(agent.near_goal_).items()})
    return rankers


def restore(agent, path, task: dict, arrays: dict[str, np.ndarray], rankers: dict,
            prefix: str = ""):
    """Fills the unfitted ``agent`` (of its config) from a file's arrays and rankers, its
    near-goal agent's too (not yet bound); ``prefix``: that of the rankers' names in the
    file (the near-goal agent's 'near_')."""
    from aipol_mj.aipol.cd.counterdemo import cds_from_arrays
    from aipol_mj.aipol.value.features import StateFeatures

    config = agent.config
    agent.task_signature_ = task
    for name, attribute in ARRAYS.items():
        setattr(agent, attribute, arrays.get(name))
    parts = {part: {k[len(part) + 1:]: v for k, v in arrays.items()
                    if k.startswith(f"{part}_")} for part in ("feature", "cd")}
    obs_dim = sum(size for _, size in task["observation_layout"])
    agent.features_ = checked(path, StateFeatures.from_arrays, parts["feature"], obs_dim,
                              config.u.units == "scaled")
    agent.counter_demonstrations_ = checked(path, cds_from_arrays, parts["cd"], obs_dim)
    count = config.u.ensemble
    names = u_ranker_names(count)
    scales = agent.u_scales_
    if any(name not in rankers for name in names) or (count > 1) != (
        scales is not None and scales.shape == (count,)
    ):
        raise ValueError(f"{path} is an incomplete AIPoL agent file: u.ensemble={count} "
                         f"needs the rankers {[prefix + name for name in names]} and, above "
                         "1, the array 'u_scales' of that length.")
    agent.u_members_ = [rankers[name] for name in names]
    agent.u_ = agent.u_members_[0]
    agent.q_ = rankers["q"] if config.model_free else None
    if config.near_goal is not None:
        if "near_u" not in rankers:
            raise ValueError(f"{path} is an incomplete AIPoL agent file: a near-goal config "
                             "without the ranker 'near_u'.")
        restore(agent.near_goal_, path, task,
                {k[len(NEAR):]: v for k, v in arrays.items() if k.startswith(NEAR)},
                {k[len("near_"):]: v for k, v in rankers.items() if k.startswith("near_")},
                prefix="near_")
        agent.near_goal_.fit_seconds_ = {}
    return agent


def save_agent(agent, path: str | os.PathLike) -> Path:
    """Writes the fitted ``agent`` to ``path`` in this layout; returns the path."""
    metadata = {
        "config": agent.config.to_dict(),
        "task": agent.task_signature_,
        "fit_seconds": agent.fit_seconds_,
        "q_constraints_available": vars(agent).get("q_constraints_available_"),
    }
    return write(path, metadata, agent_arrays(agent), agent_rankers(agent))


def load_agent(cls, path: str | os.PathLike, env: control.Environment | None,
               task_kwargs: dict | None):
    """The agent of class ``cls`` (`AIPoL`) a file holds, bound to ``env`` (see `AIPoL.load`;
    without ``env``: the file's own suite task, updated by ``task_kwargs``)."""
    from aipol_mj.aipol.config import AIPoLConfig
    from aipol_mj.aipol.memory import check_env_sizes
    from aipol_mj.suite import protocol
    from aipol_mj.suite.environment import dm_environment

    if env is not None and task_kwargs is not None:
        raise ValueError("Give AIPoL.load an env or the task_kwargs to build one, not both.")
    metadata, arrays, rankers = read(path)
    config = checked(path, AIPoLConfig.from_saved, metadata["config"])
    agent = restore(cls(config), path, metadata["task"], arrays, rankers)
    agent.fit_seconds_ = metadata["fit_seconds"]
    if metadata["q_constraints_available"] is not None:
        agent.q_constraints_available_ = int(metadata["q_constraints_available"])
    if env is None:
        env = load_env(agent.task_signature_, path, dict(task_kwargs or {}))
    env = dm_environment(env)
    # The env's task first: the policy reads its symmetry (cd_mirror).
    protocol.check_task(env.task)
    check_compatible(agent.task_signature_, task_signature(env), path)
    # A file written before the planner's arrays were estimated: refused here, not mid-act.
    try:
        check_env_sizes(config, env)
    except ValueError as error:
        raise ValueError(f"{path} holds an agent this machine cannot run: {error}") from None
    agent._fitted = True
    if agent.near_goal_ is not None:
        agent.near_goal_._fitted = True
    agent._build_policy(env.task)
    return agent.bind(env)
