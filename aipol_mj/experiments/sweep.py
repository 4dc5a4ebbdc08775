"""Resumable sweeps: a grid of configs x seeds on local processes or a Ray cluster, in SQLite.

    from aipol_mj.experiments.sweep import Experiment, ResultStore, run_sweep
    experiment = Experiment("friction", run_friction, grid=[{"friction": f} for f in fs],
                            seeds=range(20))
    report = run_sweep(experiment, "runs/results.sqlite")          # one worker per core
    report = run_sweep(experiment, "runs/results.sqlite", backend="ray", address="auto")

A run is ``run(config, seed) -> dict``, a module-level function (worker processes and Ray import
it by name) whose result is JSON. Every run is one row of the ``runs`` table, keyed by
(experiment, config hash, seed), written by the parent process in one transaction as soon as
the run ends. A rerun skips the keys already in the table, so a sweep killed midway resumes
with nothing lost and nothing run twice. A run that raises (a physics divergence is a
``dm_control`` ``PhysicsError``) is stored as ``failed`` with its traceback, and the sweep goes
on; failed runs are kept, and tried again only with ``retry_failed=True``.

Both backends share one code path: each turns a run into a ``concurrent.futures.Future`` (Ray
through ``ObjectRef.future()``), and the parent records futures as they complete.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import hashlib
import importlib
import json
import os
import socket
import time
import traceback
import types
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from joblib.externals.loky import get_reusable_executor
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from aipol_mj.experiments.store import (
    DatabaseBusyError,
    ResultStore,
    RunRecord,
    SweepLock,
    canonical_json,
)
from aipol_mj.validation import validate_choice

__all__ = [
    "BACKENDS",
    "DatabaseBusyError",
    "available_cpus",
    "Experiment",
    "ResultStore",
    "RunRecord",
    "SweepReport",
    "check_backend",
    "config_hash",
    "experiment_records",
    "last_line",
    "local_pool",
    "run_sweep",
]

BACKENDS = ("local", "ray")
RunFunction = Callable[[dict, int], Mapping[str, Any]]


def config_hash(config: Mapping[str, Any]) -> str:
    """sha256 of the canonical JSON of ``config`` (sorted keys, no spaces)."""
    return hashlib.sha256(canonical_json(config).encode()).hexdigest()


def _check_importable(run: Callable) -> None:
    function = isinstance(run, types.FunctionType)
    module, qualname = (run.__module__, run.__qualname__) if function else (None, "")
    found = None
    if module and "<" not in qualname:
        try:
            found = importlib.import_module(module)
            for part in qualname.split("."):
                found = getattr(found, part)
        except (ImportError, AttributeError):
            found = None
    if found is not run:
        raise ValueError(
            f"run must be a module-level function that workers can import by name, got "
            f"{run!r}; define it at the top level of an importable module."
        )


@dataclasses.dataclass(frozen=True)
class Experiment:
    """A named grid of configs, each run once per seed.

    Args:
      name: Name of the experiment, the first part of every row's key.
      run: ``run(config, seed) -> dict`` of JSON values, module-level.
      grid: Configs, each a non-empty dict of JSON values (str keys); no two alike.
      seeds: Non-negative int seeds, no two alike.
    """

    name: str
    run: RunFunction
    grid: Sequence[Mapping[str, Any]]
    seeds: Sequence[int]

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError(f"Experiment name must be a non-empty string, got {self.name!r}.")
        if not callable(self.run):
            raise ValueError(f"run must be callable, got {self.run!r}.")
        _check_importable(self.run)
        grid = list(self.grid)
        if not grid:
            raise ValueError(f"Experiment {self.name!r}: the grid is empty; give >= 1 config.")
        normalised, hashes = [], set()
        for index, config in enumerate(grid):
            if not isinstance(config, Mapping) or not config:
                raise ValueError(
                    f"Experiment {self.name!r}: grid[{index}] must be a non-empty dict, "
                    f"got {config!r}."
                )
            try:
                text = canonical_json(config)
            except (TypeError, ValueError) as error:
                raise ValueError(
                    f"Experiment {self.name!r}: grid[{index}] is not JSON data (str keys; "
                    f"str, int, finite float, bool, None, lists, dicts): {error}"
                ) from None
            digest = hashlib.sha256(text.encode()).hexdigest()
            if digest in hashes:
                raise ValueError(f"Experiment {self.name!r}: grid[{index}] repeats a config.")
            hashes.add(digest)
            normalised.append(json.loads(text))
        seeds = list(self.seeds)
        if not seeds:
            raise ValueError(f"Experiment {self.name!r}: no seeds; give >= 1.")
        bad = [s for s in seeds if isinstance(s, bool) or not isinstance(s, int) or s < 0]
        if bad:
            raise ValueError(f"Experiment {self.name!r}: seeds must be ints >= 0, got {bad}.")
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"Experiment {self.name!r}: seeds repeat: {seeds}.")
        object.__setattr__(self, "grid", tuple(normalised))
        object.__setattr__(self, "seeds", tuple(seeds))

    def keys(self) -> list[tuple[str, int, dict]]:
        """(config hash, seed, config) of every run, configs in grid order, then seeds."""
        return [(config_hash(c), s, c) for c in self.grid for s in self.seeds]

    def __len__(self) -> int:
        return len(self.grid) * len(self.seeds)


@dataclasses.dataclass
class SweepReport:
    """What a `run_sweep` call did: runs executed now, skipped as done, and failed now."""

    executed: int = 0
    skipped: int = 0
    failed: int = 0
    seconds: float = 0.0
    #: Parallel workers the runs had (0 when nothing was left to run).
    workers: int = 0
    errors: list[str] = dataclasses.field(default_factory=list)

    def __str__(self) -> str:
        text = (
            f"{self.executed} run{'' if self.executed == 1 else 's'} executed "
            f"({self.failed} failed), {self.skipped} already "
            f"done, in {self.seconds:.1f} s"
        )
        if self.failed:
            text += "; failed runs are stored with their errors (retry_failed=True reruns them)"
        return text


def execute_run(run: RunFunction, config: dict, seed: int) -> dict[str, Any]:
    """Runs one config and seed in a worker; returns the row's fields, never raises.

    BLAS and OpenMP pools are held to one thread: the sweep already uses one process per core.
    """
    started = time.time()
    result_json, error = None, None
    try:
        with threadpool_limits(limits=1):
            result = run(dict(config), seed)
        if not isinstance(result, Mapping):
            raise TypeError(f"run returned {type(result).__name__}, not a dict")
        try:
            result_json = canonical_json(result)
        except (TypeError, ValueError) as json_error:
            raise TypeError(
                f"run result is not JSON (use None, not NaN or inf): {json_error}"
            ) from None
    except Exception:
        error = traceback.format_exc()
        result_json = None
    return {
        "status": "failed" if error else "finished",
        "result_json": result_json,
        "error": error,
        "started": started,
        "finished": time.time(),
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }


# How often a worker checks that the process that started it is still alive.
_PARENT_POLL_S = 0.5


def _exit_with_parent(parent: int) -> None:
    """Worker initializer: a thread that ends this worker once ``parent`` is gone.

    loky's workers outlive a parent killed by SIGKILL (or SIGTERM, which skips the pool's
    shutdown) by up to a minute, running and competing with a rerun; this bounds it to
    `_PARENT_POLL_S`. The thread only reads ``os.getppid()``, which turns into another
    process's pid (init's, or a subreaper's) once the parent has died.
    """
    import threading

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(_PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def local_pool(workers: int | None = None) -> concurrent.futures.Executor:
    """``workers`` processes (default: one per core) from joblib's loky: fresh interpreters (no
    forked MuJoCo or thread state) that do not re-run the caller's ``__main__``, reused from
    one call to the next. The sweeps and `aipol_mj.experiments.evaluation.run_trials` share it.
    A worker ends within a second of its parent's death (`_exit_with_parent`).
    """
    return get_reusable_executor(
        max_workers=workers or available_cpus(),
        initializer=_exit_with_parent,
        initargs=(os.getpid(),),
    )


class _LocalExecutor:
    """Runs on the `local_pool`."""

    def __init__(self, workers: int | None) -> None:
        self.workers = workers or available_cpus()
        self._pool = local_pool(self.workers)

    def submit(self, run: RunFunction, config: dict, seed: int) -> concurrent.futures.Future:
        return self._pool.submit(execute_run, run, config, seed)

    def shutdown(self, cancel: bool) -> None:
        if cancel:  # stop the runs in flight too; the next sweep starts fresh workers
            self._pool.shutdown(wait=False, kill_workers=True)


class _RayExecutor:
    """One task per run, one CPU each, over every worker of the cluster Ray is connected to."""

    def __init__(self, address: str | None) -> None:
        try:
            import ray
        except ImportError:
            raise RuntimeError(
                "The ray backend needs Ray: pip install 'aipol_mj[ray]' (or --backend local)."
            ) from None
        self._ray = ray
        self._owns_ray = not ray.is_initialized()
        if self._owns_ray:
            ray.init(address=address, log_to_driver=False)
        self.workers = int(ray.cluster_resources().get("CPU", 1))
        self._remote = ray.remote(num_cpus=1)(execute_run)
        self._refs: list = []

    def submit(self, run: RunFunction, config: dict, seed: int) -> concurrent.futures.Future:
        ref = self._remote.remote(run, config, seed)
        self._refs.append(ref)
        return ref.future()

    def shutdown(self, cancel: bool) -> None:
        if cancel:
            for ref in self._refs:
                self._ray.cancel(ref, force=True)
        if self._owns_ray:
            self._ray.shutdown()


def available_cpus() -> int:
    """The CPUs this process may run on (its affinity mask, e.g. under taskset or a cgroup)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def check_backend(backend: str, address: str | None = None, workers: int | None = None) -> None:
    """Raises a ValueError naming what is valid, for a bad backend, address or worker count."""
    validate_choice("backend", backend, BACKENDS)
    if workers is not None and (
        not isinstance(workers, int) or isinstance(workers, bool) or workers < 1
    ):
        raise ValueError(f"workers must be a positive int or None (one per core), got {workers!r}.")
    if backend == "local" and address is not None:
        raise ValueError("address is only for the ray backend; drop it or use backend='ray'.")


def _make_executor(backend: str, address: str | None, workers: int | None):
    return _LocalExecutor(workers) if backend == "local" else _RayExecutor(address)


def run_sweep(
    experiments: Experiment | Iterable[Experiment],
    database: str | os.PathLike | ResultStore,
    *,
    backend: str = "local",
    address: str | None = None,
    workers: int | None = None,
    retry_failed: bool = False,
    progress: bool = True,
    cost: Callable[[Experiment, dict], float] | None = None,
) -> SweepReport:
    """Runs every (config, seed) of ``experiments`` not yet in ``database``; returns a report.

    Args:
      experiments: One experiment or several; their runs share one pool of workers.
      database: Path of the SQLite file (created if absent) or an open `ResultStore`.
      backend: ``'local'`` (processes on this machine) or ``'ray'``.
      address: Ray cluster address (``'auto'``, ``'ray://head:10001'``); None starts a local
        Ray, or uses the one this process already initialised.
      workers: Local processes (default: one per core), at most one per run to make and per
        CPU of this machine (`available_cpus`); Ray uses every CPU of the cluster.
      retry_failed: Run again the runs stored as failed (their rows are replaced).
      progress: Show a progress bar with the ETA.
      cost: ``cost(experiment, config)``, the expected cost of a run (any unit, > 0); the
        bar then advances by each run's cost, not by one, so that its ETA holds when cheap and
        costly runs are mixed. Without it every run weighs one.

    Raises:
      ValueError: for an unknown backend, a bad experiment, or a database that is not a sweep
        database of this package; nothing stored is changed then.
      DatabaseBusyError: if another live sweep holds ``database`` (a lock file beside it,
        see `aipol_mj.experiments.store.SweepLock`); nothing is run then.
    """
    experiments = [experiments] if isinstance(experiments, Experiment) else list(experiments)
    if not experiments or not all(isinstance(e, Experiment) for e in experiments):
        raise ValueError("experiments must be one Experiment or a non-empty list of them.")
    names = [e.name for e in experiments]
    if len(set(names)) != len(names):
        raise ValueError(f"Experiment names repeat: {names}.")
    check_backend(backend, address, workers)
    store = database if isinstance(database, ResultStore) else ResultStore(database)
    try:
        with SweepLock(store.path):
            return _run_locked(experiments, store, backend, address, workers, retry_failed,
                               progress, cost)
    finally:
        if not isinstance(database, ResultStore):
            store.close()


def _run_locked(experiments, store, backend, address, workers, retry_failed, progress,
                cost=None):
    names = [e.name for e in experiments]
    report = SweepReport()
    begin = time.perf_counter()
    pending = _pending(experiments, store, retry_failed, report)
    if not pending:
        report.seconds = time.perf_counter() - begin
        return report
    # Checked before any worker starts: a bad cost costs no run.
    weights = {id(item): _weight(cost, item[0], item[3]) if cost else 1.0 for item in pending}
    # No more processes than runs to make, nor than CPUs to run them on.
    workers = min(workers or available_cpus(), len(pending), available_cpus())
    executor = _make_executor(backend, address, workers)
    report.workers = executor.workers
    futures: dict[concurrent.futures.Future, tuple] = {}
    completed = False
    try:
        for item in pending:
            experiment, _, seed, config = item
            futures[executor.submit(experiment.run, config, seed)] = item
        desc = f"{'+'.join(names)} ({backend}, {executor.workers} workers)"
        bar_options: dict[str, Any] = {"total": len(pending), "unit": "run"}
        if cost is not None:  # a bar over the expected cost, the runs counted beside it
            bar_options = {
                "total": sum(weights.values()),
                "bar_format": "{desc}: {percentage:3.0f}%|{bar}| {postfix} "
                "[{elapsed}<{remaining}]",
            }
        with tqdm(desc=desc, disable=not progress, **bar_options) as bar:
            if cost is not None:
                bar.set_postfix_str(f"0/{len(pending)} runs", refresh=False)
            for future in concurrent.futures.as_completed(futures):
                item = futures.pop(future)
                _record(store, report, item, _fields_of(future))
                if cost is not None:
                    failed = f", {report.failed} failed" if report.failed else ""
                    bar.set_postfix_str(f"{report.executed}/{len(pending)} runs{failed}",
                                        refresh=False)
                elif report.failed:
                    bar.set_postfix(failed=report.failed, refresh=False)
                bar.update(weights[id(item)])
        completed = True
    finally:
        executor.shutdown(cancel=not completed)
    report.seconds = time.perf_counter() - begin
    return report


def _pending(experiments: list[Experiment], store: ResultStore, retry_failed: bool,
             report: SweepReport) -> list[tuple]:
    """The (experiment, digest, seed, config) not stored yet; the stored ones counted as
    skipped in ``report``."""
    pending = []
    for experiment in experiments:
        done = store.done_keys(experiment.name, include_failed=not retry_failed)
        for digest, seed, config in experiment.keys():
            if (digest, seed) in done:
                report.skipped += 1
            else:
                pending.append((experiment, digest, seed, config))
    return pending


def _record(store: ResultStore, report: SweepReport, item: tuple,
            fields: dict[str, Any]) -> None:
    """One run's outcome stored, and counted in ``report`` (its error line if it failed)."""
    experiment, digest, seed, config = item
    store.record(experiment.name, digest, seed, config, **fields)
    report.executed += 1
    if fields["status"] == "failed":
        report.failed += 1
        report.errors.append(
            f"{experiment.name} seed {seed} {canonical_json(config)}: "
            f"{last_line(fields['error'])}"
        )


def _weight(cost: Callable[[Experiment, dict], float], experiment: Experiment,
            config: dict) -> float:
    """``cost(experiment, config)``, checked: a positive finite number."""
    value = cost(experiment, config)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
        0 < value < float("inf")
    ):
        raise ValueError(f"cost of an {experiment.name} run must be a number > 0, got {value!r}.")
    return float(value)


def last_line(error: str | None) -> str:
    """The last non-blank line of a run's error text (its exception), or a placeholder."""
    lines = [line for line in (error or "").splitlines() if line.strip()]
    return lines[-1].strip() if lines else "(no error text stored)"


def _fields_of(future: concurrent.futures.Future) -> dict[str, Any]:
    """The row fields of a completed future; a worker that died is re-raised, not recorded."""
    error = future.exception()
    if error is None:
        return future.result()
    if isinstance(error, concurrent.futures.BrokenExecutor):
        raise RuntimeError(
            "A worker process died (killed, or a crash in native code); the runs finished so "
            "far are saved, and rerunning the sweep resumes from them."
        ) from error
    # The executor could not run it (a Ray worker crash, an unpicklable config): a failed run.
    now = time.time()
    text = "".join(traceback.format_exception(type(error), error, error.__traceback__))
    return {
        "status": "failed",
        "result_json": None,
        "error": text,
        "started": now,
        "finished": now,
        "worker": None,
    }


def experiment_records(store: ResultStore, experiment: Experiment) -> list[RunRecord]:
    """The stored runs of ``experiment``'s own grid and seeds, in grid order, then seed order.

    Runs of other configs that the same file holds under this experiment's name (an earlier,
    bigger sweep, say) are left out.
    """
    stored = {(r.config_hash, r.seed): r for r in store.records(experiment.name)}
    return [stored[key] for key in ((d, s) for d, s, _ in experiment.keys()) if key in stored]


def default_database(out_dir: str | os.PathLike) -> Path:
    """The SQLite file a sweep writing into ``out_dir`` uses by default."""
    return Path(out_dir) / "results.sqlite"
