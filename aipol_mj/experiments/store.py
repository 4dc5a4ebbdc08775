"""The SQLite file of a sweep: one row per run, keyed by (experiment, config hash, seed).

The file carries a ``sweep_meta`` table naming its format and schema version, so that a foreign
or newer SQLite file is refused rather than written into, and is opened in WAL mode so that
readers (figures, a second terminal) never block the sweep that writes it. Each run's row is
written in one transaction: a crash loses at most the runs still in flight.

One sweep at a time writes a file: `SweepLock` holds it for the whole sweep (see there for
the mechanism), and a second sweep on the same file stops at once with `DatabaseBusyError`
naming the process that holds it, before it runs anything.
"""

from __future__ import annotations

import dataclasses
import datetime
import errno
import json
import os
import socket
import sqlite3
import stat
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from aipol_mj import __version__
from aipol_mj.validation import validate_choice

FORMAT = "aipol_mj.sweep"
SCHEMA_VERSION = 1
STATUSES = ("finished", "failed")

_SCHEMA = """
CREATE TABLE sweep_meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE runs (
    experiment TEXT NOT NULL,
    config_hash TEXT NOT NULL,
    seed INTEGER NOT NULL,
    config_json TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('finished', 'failed')),
    result_json TEXT,
    error TEXT,
    started TEXT NOT NULL,
    finished TEXT NOT NULL,
    duration_s REAL NOT NULL,
    worker TEXT,
    version TEXT NOT NULL,
    PRIMARY KEY (experiment, config_hash, seed)
);
"""


_COLUMNS = (
    "experiment", "config_hash", "seed", "config_json", "status", "result_json", "error",
    "started", "finished", "duration_s", "worker", "version",
)


class DatabaseBusyError(RuntimeError):
    """Another live sweep holds the SQLite file."""


class SweepLock:
    """An exclusive hold on a sweep's SQLite file for one sweep, across processes.

    Mechanism: a lock file beside the database, ``<database>.lock``, locked with
    ``fcntl.flock`` and holding the holder's host and pid, removed when the sweep ends. The
    kernel drops a flock when its holder exits however it ends (SIGKILL included), so a lock
    file left behind never blocks a rerun; the pid in it only names the holder. The file is
    opened without following links (``O_NOFOLLOW``): a planted link is refused, never written.
    SQLite's own locks are not enough: they last one transaction, and two sweeps interleave
    their transactions without noticing each other.
    Readers (figures, ``ResultStore.records``) take no lock.
    """

    def __init__(self, database: str | os.PathLike) -> None:
        self.path = Path(f"{Path(database)}.lock")
        self._stream = None

    def acquire(self) -> SweepLock:
        import fcntl

        while True:
            stream = self._open()
            try:
                fcntl.flock(stream, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                stream.seek(0)
                holder = stream.read().strip() or "another process"
                stream.close()
                raise DatabaseBusyError(
                    f"{self.path.with_suffix('')} is in use by another sweep ({holder}); wait "
                    "for it to end, or give this sweep another database file."
                ) from None
            # The holder before us removes the file as it releases it: a lock on a file no
            # longer at the path would hold nothing, so lock the one there now.
            try:
                same = os.path.samestat(os.stat(self.path), os.fstat(stream.fileno()))
            except FileNotFoundError:
                same = False
            if same:
                break
            stream.close()
        stream.seek(0)
        stream.truncate()
        stream.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
        stream.flush()
        self._stream = stream
        return self

    def _open(self):
        """The lock file, opened without following a link: a symlink or hard link planted
        at its path would make the truncation below clobber another file."""
        flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK
        try:
            handle = os.open(self.path, flags, 0o666)
        except OSError as error:
            if error.errno == errno.ELOOP:
                raise ValueError(
                    f"The lock file {self.path} is a symbolic link; a sweep never follows "
                    "it. Remove the link (or choose another database file)."
                ) from None
            raise
        info = os.fstat(handle)
        if not stat.S_ISREG(info.st_mode) or info.st_nlink > 1:
            os.close(handle)
            what = "not a plain file" if not stat.S_ISREG(info.st_mode) else "a hard link"
            raise ValueError(
                f"The lock file {self.path} is {what}; a sweep writes only its own lock "
                "file. Remove it (or choose another database file)."
            )
        os.set_blocking(handle, True)
        return os.fdopen(handle, "r+")

    def release(self) -> None:
        """Removes the lock file, then drops the lock: no file names a finished sweep."""
        if self._stream is not None:
            try:
                if os.path.samestat(os.stat(self.path), os.fstat(self._stream.fileno())):
                    os.unlink(self.path)
            except FileNotFoundError:
                pass
            self._stream.close()  # closing the file drops the flock
            self._stream = None

    def __enter__(self) -> SweepLock:
        return self.acquire()

    def __exit__(self, *exc_info) -> None:
        self.release()


def _is_locked(error: sqlite3.OperationalError) -> bool:
    return "locked" in str(error) or "busy" in str(error)


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no spaces; NaN and infinities are refused (not JSON)."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _iso(timestamp: float) -> str:
    return datetime.datetime.fromtimestamp(timestamp, datetime.timezone.utc).isoformat()


class StoredResult(dict):
    """A run's result as stored: a dict whose missing key is a ValueError naming the
    database and row it came from (a row that lacks what its experiment's run returns)."""

    def __init__(self, result: dict, where: str) -> None:
        super().__init__(result)
        self._where = where

    def __missing__(self, key):
        raise ValueError(f"{self._where} is corrupt: its result has no {key!r}.")


@dataclasses.dataclass(frozen=True)
class RunRecord:
    """One stored run."""

    experiment: str
    config_hash: str
    seed: int
    config: dict
    status: str
    result: dict | None
    error: str | None
    started: str
    finished: str
    duration_s: float
    worker: str | None
    version: str


class ResultStore:
    """A sweep's SQLite file, created on first use.

    Raises:
      ValueError: if ``path`` cannot be created or written, is not an SQLite file, is corrupted,
        or is an SQLite file of something else (or of a newer schema). The file is left as is.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        folder = self.path.parent
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise ValueError(f"Cannot create the folder {folder} of {self.path}: {error}") from None
        if not os.access(folder, os.W_OK):
            raise ValueError(f"Cannot write the folder {folder}; choose another output folder.")
        if self.path.exists() and not os.access(self.path, os.W_OK):
            raise ValueError(f"Cannot write {self.path}; choose another database file.")
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0)
        except sqlite3.Error as error:
            raise ValueError(f"Cannot open {self.path} as an SQLite database: {error}") from None
        try:
            self._check_or_create_when_free()
        except BaseException:
            self._db.close()
            raise

    def _check_or_create_when_free(self, patience_s: float = 30.0) -> None:
        """`_check_or_create`, tried again while other first openers hold the file: switching
        to WAL mode needs the file alone, and SQLite answers 'locked' without waiting."""
        deadline = time.monotonic() + patience_s
        while True:
            try:
                return self._check_or_create()
            except sqlite3.OperationalError as error:
                if not _is_locked(error) or time.monotonic() > deadline:
                    raise ValueError(f"Cannot open {self.path}: {error}") from None
            time.sleep(0.01)

    def _check_or_create(self) -> None:
        try:
            integrity = self._db.execute("PRAGMA quick_check").fetchone()[0]
            # One opener at a time creates the schema: BEGIN IMMEDIATE takes SQLite's write
            # lock before the tables are read, so two first openers never both create them.
            self._db.execute("BEGIN IMMEDIATE")
            try:
                tables = {row[0] for row in self._db.execute("SELECT name FROM sqlite_master")}
                if not tables and integrity == "ok":
                    for statement in filter(str.strip, _SCHEMA.split(";")):
                        self._db.execute(statement)
                    self._db.executemany(
                        "INSERT INTO sweep_meta VALUES (?, ?)",
                        [("format", FORMAT), ("schema_version", str(SCHEMA_VERSION))],
                    )
                self._db.commit()
            except BaseException:
                self._db.rollback()
                raise
        except sqlite3.DatabaseError as error:
            if isinstance(error, sqlite3.OperationalError) and _is_locked(error):
                raise  # another opener holds it: tried again
            raise ValueError(
                f"{self.path} is not a readable SQLite database ({error}); it may be corrupted or "
                "another kind of file. Move it away or choose another database file."
            ) from None
        if integrity != "ok":
            raise ValueError(f"{self.path} is a corrupted SQLite database: {integrity}")
        if tables:
            meta = {}
            if "sweep_meta" in tables:
                meta = dict(self._db.execute("SELECT key, value FROM sweep_meta"))
            if meta.get("format") != FORMAT or "runs" not in tables:
                raise ValueError(
                    f"{self.path} is an SQLite database of something else (tables: "
                    f"{', '.join(sorted(tables))}), not an {FORMAT} file; choose another file."
                )
            try:
                version = int(meta.get("schema_version", "0"))
            except ValueError:
                version = None
            if version is None or version > SCHEMA_VERSION:
                raise ValueError(
                    f"{self.path} has sweep schema {meta.get('schema_version')!r}, newer than "
                    f"this aipol_mj's ({SCHEMA_VERSION}); upgrade aipol_mj to read it."
                )
            columns = tuple(row[1] for row in self._db.execute("PRAGMA table_info(runs)"))
            if columns != _COLUMNS:
                raise ValueError(
                    f"{self.path}: its runs table has the columns ({', '.join(columns)}), not "
                    f"those of an {FORMAT} file ({', '.join(_COLUMNS)}); choose another file."
                )
        self._db.execute("PRAGMA journal_mode=WAL")

    # Writing -------------------------------------------------------------------------------

    def record(
        self,
        experiment: str,
        config_hash: str,
        seed: int,
        config: Mapping[str, Any],
        *,
        status: str,
        result_json: str | None,
        error: str | None,
        started: float,
        finished: float,
        worker: str | None = None,
    ) -> None:
        """Writes one run's row in one transaction (replacing a stored row of the same key)."""
        validate_choice("status", status, STATUSES)
        row = (
            experiment,
            config_hash,
            int(seed),
            json.dumps(config, sort_keys=True, separators=(",", ":")),
            status,
            result_json,
            error,
            _iso(started),
            _iso(finished),
            max(0.0, finished - started),
            worker,
            __version__,
        )
        with self._db:
            self._db.execute(
                "INSERT OR REPLACE INTO runs VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", row
            )

    # Reading -------------------------------------------------------------------------------

    def done_keys(self, experiment: str, include_failed: bool = True) -> set[tuple[str, int]]:
        """(config hash, seed) of the stored runs of ``experiment`` (finished, and failed)."""
        statuses = STATUSES if include_failed else ("finished",)
        marks = ", ".join("?" * len(statuses))
        rows = self._db.execute(
            f"SELECT config_hash, seed FROM runs WHERE experiment = ? AND status IN ({marks})",
            (experiment, *statuses),
        )
        keys = set()
        for digest, seed in rows:
            if isinstance(seed, bool) or not isinstance(seed, int):
                raise ValueError(
                    f"{self.path}: the row ({experiment!r}, {str(digest)[:12]!r}..., seed "
                    f"{seed!r}) is corrupt: its seed is not an integer; move the file away or "
                    "delete the row."
                )
            keys.add((digest, seed))
        return keys

    def records(self, experiment: str | None = None, status: str | None = None) -> list[RunRecord]:
        """Stored runs, optionally of one experiment and status, ordered by key."""
        if status is not None:
            validate_choice("status", status, STATUSES)
        clauses, values = [], []
        if experiment is not None:
            clauses.append("experiment = ?")
            values.append(experiment)
        if status is not None:
            clauses.append("status = ?")
            values.append(status)
        where = f"WHERE {' AND '.join(clauses)}" if clauses else ""
        query = f"SELECT * FROM runs {where} ORDER BY experiment, config_hash, seed"
        return [self._record(row) for row in self._db.execute(query, values)]

    def counts(self) -> dict[str, dict[str, int]]:
        """Runs per experiment and status."""
        counts: dict[str, dict[str, int]] = {}
        query = "SELECT experiment, status, COUNT(*) FROM runs GROUP BY experiment, status"
        for experiment, status, count in self._db.execute(query):
            counts.setdefault(experiment, {})[status] = count
        return counts

    def _record(self, row: tuple) -> RunRecord:
        """A row as a `RunRecord`; a ValueError naming the database and the row if it is not
        one that `record` writes (bit rot, a row written by hand)."""
        if len(row) != len(_COLUMNS):
            raise ValueError(f"{self.path}: a row of {len(row)} fields, not {len(_COLUMNS)}.")
        (experiment, digest, seed, config, status, result, error) = row[:7]
        started, finished, duration, worker, version = row[7:]
        where = f"{self.path}: the row ({experiment!r}, {str(digest)[:12]!r}..., seed {seed!r})"
        try:
            if isinstance(seed, bool) or not isinstance(seed, int):
                raise ValueError(f"its seed {seed!r} is not an integer")
            if status not in STATUSES:
                raise ValueError(f"its status {status!r} is not one of {STATUSES}")
            config = json.loads(config)
            result = None if result is None else json.loads(result)
            if not isinstance(config, dict):
                raise ValueError("its config is not a JSON object")
            if status == "finished" and not isinstance(result, dict):
                raise ValueError("it is finished without a JSON object as its result")
            if status == "failed" and (not isinstance(error, str) or not error.strip()):
                raise ValueError(f"it is failed without its error text (error {error!r})")
            return RunRecord(
                experiment=experiment,
                config_hash=digest,
                seed=seed,
                config=config,
                status=status,
                result=None if result is None else StoredResult(result, where),
                error=error,
                started=started,
                finished=finished,
                duration_s=float(duration),
                worker=worker,
                version=version,
            )
        except (ValueError, TypeError) as problem:  # JSONDecodeError is a ValueError
            raise ValueError(f"{where} is corrupt: {problem}; move the file away or delete "
                             "the row.") from None

    # Lifetime ------------------------------------------------------------------------------

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def finished_runs(path: str | os.PathLike, experiment: str) -> list[dict[str, Any]]:
    """Every finished run of ``experiment`` in the store at ``path`` as one flat dict (its
    result, then its config's fields and its seed); none if there is no store there yet."""
    if not Path(path).exists():
        return []
    with ResultStore(path) as store:
        return [{**dict(record.result), **record.config, "seed": record.seed}
                for record in store.records(experiment, status="finished")]


def write_jsonl(records: list[dict[str, Any]], path: str | os.PathLike) -> None:
    """``records`` as one JSON object a line (keys sorted) at ``path``, its folder made."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as out:
        for record in records:
            out.write(json.dumps(record, sort_keys=True) + "\n")
