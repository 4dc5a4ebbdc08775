"""Safe ``.npz`` files: reading bounded by the archive's own headers, writing atomic.

`read_npz` checks, before it allocates anything, what each member declares: its inflated size
in the zip headers (a small file that would inflate to gigabytes is refused) and the shape and
dtype in its ``.npy`` header (a member declaring shape (10**12,) is refused, as is one whose
header disagrees with its size); it never unpickles, and a corrupt member (bad deflate or LZMA
data, a CRC mismatch) is an `ArchiveError`, a ValueError naming the file.

`write_npz` writes to a temporary file beside the target (``.<name>.<pid>.tmp``) and renames
it over the target: a reader sees the old file or the new one, never half of one. The
temporary file is removed when the write fails, is interrupted (Ctrl-C, SIGTERM, SIGHUP), or,
after a SIGKILL, at the next write into that folder (temporaries of dead processes). A new file
gets the mode ``open`` gives under the umask (0644 under umask 022); a file written over keeps
its permission bits (0600 stays 0600), as with ``numpy.savez``.

Imports nothing of the package but numpy: every layer may use it.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import signal
import stat
import threading
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np

#: Default bound on the inflated size of all of an archive's members together.
MAX_BYTES = 1 << 30
_HEADER_BYTES = 10_000  # numpy's own default bound on a .npy header (max_header_size)
_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)\.tmp$")
_SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name))


class ArchiveError(ValueError):
    """An ``.npz`` file that cannot be read safely; ``reason`` says why, without the path."""

    def __init__(self, path: str | os.PathLike, reason: str) -> None:
        super().__init__(f"{path}: {reason}")
        self.path, self.reason = Path(path), reason


def _npy_header(stream) -> tuple[tuple[int, ...], bool, np.dtype]:
    version = np.lib.format.read_magic(stream)
    if version == (1, 0):
        return np.lib.format.read_array_header_1_0(stream, max_header_size=_HEADER_BYTES)
    if version == (2, 0):
        return np.lib.format.read_array_header_2_0(stream, max_header_size=_HEADER_BYTES)
    raise ValueError(f"unsupported .npy format version {version}")


def _check_member(path: Path, archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> None:
    """Refuses a member whose .npy header is not plain data of the size the zip declares."""
    name = info.filename
    with archive.open(info) as stream:
        try:
            shape, _, dtype = _npy_header(stream)
        except ValueError as error:
            reason = f"member {name!r} has no valid .npy header ({error})"
            raise ArchiveError(path, reason) from None
        header = stream.tell()
    if dtype.hasobject:
        raise ArchiveError(path, "it holds arrays of Python objects")
    declared = math.prod(shape) * dtype.itemsize  # Python ints: no overflow
    if declared != info.file_size - header:
        raise ArchiveError(
            path,
            f"member {name!r} declares shape {shape} of {dtype} ({declared:,} bytes) but holds "
            f"{info.file_size - header:,} bytes",
        )


def read_npz(path: str | os.PathLike, max_bytes: int = MAX_BYTES) -> dict[str, np.ndarray]:
    """The arrays of the ``.npz`` file ``path``, by name, or an `ArchiveError`.

    Args:
      path: An archive that ``numpy.savez`` (or `write_npz`) wrote.
      max_bytes: Bound on the inflated size of all members together, from the zip headers.
    """
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            infos = archive.infolist()
            names = [info.filename for info in infos]
            if len(set(names)) != len(names):
                raise ArchiveError(path, "it names a member twice")
            strange = [name for name in names if not name.endswith(".npy")]
            if strange:
                raise ArchiveError(path, f"member {strange[0]!r} is not an .npy array")
            total = sum(info.file_size for info in infos)
            if total > max_bytes:
                raise ArchiveError(
                    path,
                    f"its members would inflate to {total:,} bytes, over the bound of "
                    f"{max_bytes:,} ({os.path.getsize(path):,} bytes on disk)",
                )
            for info in infos:
                _check_member(path, archive, info)
            arrays = {}
            for info in infos:
                with archive.open(info) as stream:
                    array = np.lib.format.read_array(
                        stream, allow_pickle=False, max_header_size=_HEADER_BYTES
                    )
                arrays[info.filename[: -len(".npy")]] = array
            return arrays
    except ArchiveError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError) as error:
        reason = f"an unreadable npz archive (truncated or corrupt?): {error}"
        raise ArchiveError(path, reason) from None
    except (NotImplementedError, RuntimeError) as error:  # unknown compression, encryption
        raise ArchiveError(path, f"an npz archive numpy cannot read: {error}") from None
    except Exception as error:  # zlib.error, lzma.LZMAError, bz2's OSError: a corrupt member
        raise ArchiveError(
            path, f"an unreadable npz archive (corrupt member: {type(error).__module__}."
            f"{type(error).__name__}: {error})"
        ) from None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _remove_stale_temporaries(folder: Path, name: str) -> None:
    """Removes the temporaries of ``name`` that writes killed before their cleanup left."""
    with contextlib.suppress(OSError):
        for entry in os.scandir(folder):
            match = _TEMPORARY.match(entry.name)
            if match and match["name"] == name and not _alive(int(match["pid"])):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)


class _Interrupted(BaseException):
    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


@contextlib.contextmanager
def _signals_raise() -> Iterator[None]:
    """Turns SIGTERM and SIGHUP into an exception while the block runs (main thread only), so
    that its cleanup runs; the signal is raised again afterwards, to its own handler."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise _Interrupted(signum)

    previous = {}
    for signum in _SIGNALS:
        # Ignored stays ignored; None: a handler set outside Python, which it cannot restore.
        if signal.getsignal(signum) not in (signal.SIG_IGN, None):
            previous[signum] = signal.signal(signum, interrupt)
    try:
        yield
    except _Interrupted as interrupted:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        previous.clear()
        signal.raise_signal(interrupted.signum)  # by default: the process ends here
        raise InterruptedError(f"interrupted by signal {interrupted.signum}") from None
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def write_npz(path: str | os.PathLike, arrays: Mapping[str, np.ndarray]) -> Path:
    """Writes ``arrays`` to the ``.npz`` file ``path`` atomically (see the module); returns it.

    A new file gets the mode ``open`` gives under the umask; a file replaced keeps its
    permission bits (as ``numpy.savez``, which writes into it). Nothing is pickled.
    """
    path = Path(path)
    folder = path.parent
    folder.mkdir(parents=True, exist_ok=True)
    _remove_stale_temporaries(folder, path.name)
    temporary = folder / f".{path.name}.{os.getpid()}.tmp"
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW | os.O_CLOEXEC
    try:
        existing = os.stat(path)
    except OSError:  # no file there yet (or none readable): the umask's mode
        existing = None
    with _signals_raise():
        try:
            handle = os.open(temporary, flags, 0o666)
            with os.fdopen(handle, "wb") as stream:
                if existing is not None and stat.S_ISREG(existing.st_mode):
                    # Before any byte is written: a 0600 file never has a readable copy.
                    os.fchmod(stream.fileno(), stat.S_IMODE(existing.st_mode) & 0o777)
                np.savez(stream, **arrays)
                stream.flush()
                os.fsync(stream.fileno())
            os.replace(temporary, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(temporary)
            raise
    return path
