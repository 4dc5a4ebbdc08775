"""Safe .npz files: reads bounded by the headers, corrupt members as ValueErrors, atomic writes."""

import io
import os
import signal
import subprocess
import sys
import textwrap
import time
import zipfile

import numpy as np
import pytest

from aipol_mj import archive


def _npy_header(shape, descr="<f8") -> bytes:
    stream = io.BytesIO()
    header = {"descr": descr, "fortran_order": False, "shape": shape}
    np.lib.format.write_array_header_1_0(stream, header)
    return stream.getvalue()


def test_arrays_round_trip(tmp_path):
    arrays = {"a": np.arange(6.0).reshape(2, 3), "b/c": np.array("text"), "e": np.empty((0, 2))}
    path = archive.write_npz(tmp_path / "x.npz", arrays)
    read = archive.read_npz(path)
    assert sorted(read) == sorted(arrays)
    for name, array in arrays.items():
        np.testing.assert_array_equal(read[name], array)
        assert read[name].dtype == array.dtype and read[name].shape == array.shape
    with np.load(path) as data:  # numpy reads it as its own
        np.testing.assert_array_equal(data["a"], arrays["a"])


def test_a_member_that_inflates_beyond_the_bound_is_refused_from_the_headers(tmp_path):
    path = tmp_path / "bomb.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as bundle:
        with bundle.open("x.npy", "w", force_zip64=True) as member:
            member.write(_npy_header((2_500_000,)))
            member.write(b"\0" * 20_000_000)  # 20 MB inflated, 20 kB on disk
    assert path.stat().st_size < 100_000
    started = time.perf_counter()
    with pytest.raises(ValueError, match=r"inflate to 20,000,\d+ bytes, over the bound"):
        archive.read_npz(path, max_bytes=10_000_000)
    assert time.perf_counter() - started < 0.5  # nothing inflated


def test_an_absurd_declared_shape_is_refused_before_allocating(tmp_path):
    path = tmp_path / "shape.npz"
    with zipfile.ZipFile(path, "w") as bundle:
        bundle.writestr("x.npy", _npy_header((10**12,)) + b"\0" * 80)
    with pytest.raises(ValueError, match=r"declares shape \(1000000000000,\).*holds 80 bytes"):
        archive.read_npz(path)


def test_object_arrays_are_refused_unread(tmp_path):
    path = tmp_path / "objects.npz"
    np.savez(path, x=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ValueError, match="Python objects"):
        archive.read_npz(path)


@pytest.mark.parametrize(
    "compression", [zipfile.ZIP_DEFLATED, zipfile.ZIP_LZMA, zipfile.ZIP_BZIP2],
    ids=["deflate", "lzma", "bzip2"],
)
def test_corrupt_compressed_members_are_value_errors_naming_the_file(tmp_path, compression):
    path = tmp_path / "corrupt.npz"
    data = io.BytesIO()
    np.save(data, np.random.default_rng(0).normal(size=1000))
    with zipfile.ZipFile(path, "w", compression) as bundle:
        bundle.writestr("x.npy", data.getvalue())
    raw = bytearray(path.read_bytes())
    raw[200:260] = bytes(b ^ 0xFF for b in raw[200:260])  # inside the compressed data
    path.write_bytes(bytes(raw))
    with pytest.raises(ValueError, match=f"^{path}: an unreadable npz archive"):
        archive.read_npz(path)


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_the_mode_follows_the_umask_as_numpys(tmp_path, umask, mode):
    previous = os.umask(umask)
    try:
        path = archive.write_npz(tmp_path / "x.npz", {"a": np.zeros(3)})
        np.savez(tmp_path / "numpy.npz", a=np.zeros(3))
    finally:
        os.umask(previous)
    assert path.stat().st_mode & 0o777 == mode == (tmp_path / "numpy.npz").stat().st_mode & 0o777


def test_an_interrupted_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    path = archive.write_npz(tmp_path / "x.npz", {"a": np.zeros(3)})

    def interrupted(stream, **arrays):
        stream.write(b"partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez", interrupted)
    with pytest.raises(KeyboardInterrupt):
        archive.write_npz(path, {"a": np.ones(3)})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.npz"]
    np.testing.assert_array_equal(archive.read_npz(path)["a"], np.zeros(3))


_HANGING_WRITE = """
import sys, time
import numpy as np
from aipol_mj import archive
archive.write_npz(sys.argv[1], {"a": np.zeros(3)})
def hang(stream, **arrays):
    stream.write(b"x" * 1_000_000)
    print("writing", flush=True)
    time.sleep(60)
np.savez = hang
archive.write_npz(sys.argv[1], {"a": np.ones(3)})
"""


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGKILL], ids=["TERM", "KILL"])
def test_a_write_killed_midway_leaves_no_temporary(tmp_path, signum):
    path = tmp_path / "x.npz"
    process = subprocess.Popen([sys.executable, "-c", textwrap.dedent(_HANGING_WRITE), str(path)],
                               stdout=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() == "writing"
    assert len(list(tmp_path.iterdir())) == 2  # the file and its temporary
    process.send_signal(signum)
    assert process.wait(timeout=30) == -signum  # killed by the signal, as without the write
    if signum == signal.SIGKILL:  # no cleanup can run: the next write removes it
        assert len(list(tmp_path.iterdir())) == 2
        archive.write_npz(tmp_path / "x.npz", {"a": np.zeros(3)})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.npz"]
    np.testing.assert_array_equal(archive.read_npz(path)["a"], np.zeros(3))


# Through the agent files, which read and write with these functions ------------------------


@pytest.fixture(scope="module")
def agent():
    from aipol_mj import suite
    from aipol_mj.aipol import AIPoL

    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    return AIPoL.for_domain("mountain_car", n_cds=2, cd_length=20).fit(env, seed=0)


def test_agent_files_get_the_umasks_mode_and_no_stray_file(tmp_path, agent):
    previous = os.umask(0o022)
    try:
        path = agent.save(tmp_path / "car.npz")
    finally:
        os.umask(previous)
    assert path.stat().st_mode & 0o777 == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["car.npz"]


def test_a_bomb_or_corrupt_member_in_an_agent_file_is_a_clear_error(tmp_path, agent):
    from aipol_mj import cli
    from aipol_mj.aipol import AIPoL

    path = agent.save(tmp_path / "car.npz")
    with zipfile.ZipFile(path) as bundle:
        members = {info.filename: bundle.read(info) for info in bundle.infolist()}
    bomb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as bundle:
        for name, data in members.items():
            bundle.writestr(name, data)
        bundle.writestr("huge.npy", _npy_header((10**12,)) + b"\0" * 80)
    with pytest.raises(ValueError, match=r"not a readable AIPoL agent file: member 'huge.npy'"):
        AIPoL.load(bomb)
    corrupt = tmp_path / "corrupt.npz"
    with zipfile.ZipFile(corrupt, "w", zipfile.ZIP_LZMA) as bundle:
        for name, data in members.items():
            bundle.writestr(name, data)
    raw = bytearray(corrupt.read_bytes())
    raw[300:340] = bytes(b ^ 0x5A for b in raw[300:340])
    corrupt.write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="unreadable npz archive"):
        AIPoL.load(corrupt)
    assert cli.main(["evaluate", "mountain_car", "--runs", "1", "--agent", str(corrupt)]) == 2
