"""Agent files are data: anything but an intact AIPoL file is refused, and nothing is unpickled.

The pickle payloads here write a marker file when unpickled; every test checks that it was
never written, and that no error message advises ``allow_pickle``.
"""

import io
import json
import pickle
import zipfile

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from aipol_mj import suite
from aipol_mj.aipol import AIPoL, persistence


class _Payload:
    """Unpickling this writes ``marker``: what a hostile agent file would do."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').write('unpickled')",))


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    folder = tmp_path_factory.mktemp("agents")
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    agent = AIPoL.for_domain("mountain_car", model_free=True, n_cds=2, cd_length=30)
    path = agent.fit(env, seed=0).save(folder / "car.npz")
    return path, env, agent


def _refused(path, env, *words):
    with pytest.raises(ValueError) as caught:
        AIPoL.load(path, env=env)
    text = str(caught.value)
    assert "\n" not in text and "allow_pickle" not in text
    for word in words:
        assert word in text
    return text


def _rewrite(source, target, edit=lambda d, c: None, text=lambda t: t):
    """Copies an agent file with ``edit(document, contents)`` and ``text(json)`` applied, and
    a matching digest (what someone who can write the file can do)."""
    with np.load(source) as data:
        contents = {name: data[name] for name in data.files}
    document = json.loads(contents.pop("metadata").tobytes().decode())
    contents.pop("sha256")
    edit(document, contents)
    document["arrays"] = sorted(contents)
    encoded = text(json.dumps(document, sort_keys=True)).encode()
    np.savez(
        target,
        metadata=np.frombuffer(encoded, dtype=np.uint8),
        sha256=np.array(persistence._digest(encoded, contents)),
        **contents,
    )
    return target


def test_npy_renamed_npz(saved, tmp_path):
    path = tmp_path / "array.npz"
    with path.open("wb") as stream:
        np.save(stream, np.zeros(3))
    _refused(path, saved[1], "not an npz archive (a single .npy array)", "never unpickled")


def test_pickle_is_never_unpickled(saved, tmp_path):
    marker = tmp_path / "marker"
    path = tmp_path / "agent.npz"
    path.write_bytes(pickle.dumps(_Payload(marker)))
    _refused(path, saved[1], "looks like a pickle", "never unpickled")
    assert not marker.exists()


def test_npz_holding_a_pickled_object_array(saved, tmp_path):
    marker = tmp_path / "marker"
    path = tmp_path / "agent.npz"
    evil = np.empty(1, dtype=object)
    evil[0] = _Payload(marker)
    np.savez(path, metadata=evil, sha256=np.array("0"))
    _refused(path, saved[1], "arrays of Python objects", "never unpickled")
    assert not marker.exists()


@pytest.mark.parametrize("content", [b"", b"\x00" * 100, b"PK\x03\x04garbage", b"hello"])
def test_random_bytes(saved, tmp_path, content):
    path = tmp_path / "agent.npz"
    path.write_bytes(content)
    _refused(path, saved[1], "not a readable AIPoL agent file", "never unpickled")


def test_foreign_npz(saved, tmp_path):
    path = tmp_path / "agent.npz"
    np.savez(path, weights=np.zeros(3))
    _refused(path, saved[1], "without the 'metadata' array")


def test_a_folder_is_not_an_agent_file(saved, tmp_path):
    _refused(tmp_path, saved[1], "is a folder")
    with pytest.raises(ValueError, match="is a folder"):
        saved[2].save(tmp_path)
    assert not (tmp_path.parent / f"{tmp_path.name}.npz").exists()


def test_metadata_without_its_config(saved, tmp_path):
    path = _rewrite(saved[0], tmp_path / "a.npz", lambda d, c: d.pop("config"))
    _refused(path, saved[1], "incomplete", "'config'")


def test_unknown_ranker_parameter(saved, tmp_path):
    def edit(document, contents):
        document["rankers"]["u"]["params"]["bandwidth"] = 3

    path = _rewrite(saved[0], tmp_path / "a.npz", edit)
    _refused(path, saved[1], "unknown parameters 'bandwidth'", "'gamma'")


def test_ranker_attribute_that_is_a_method(saved, tmp_path):
    def edit(document, contents):
        document["rankers"]["u"]["scalars"]["fit"] = 1

    path = _rewrite(saved[0], tmp_path / "a.npz", edit)
    _refused(path, saved[1], "'fit'", "not a fitted attribute")


def test_inconsistent_arrays(saved, tmp_path):
    def edit(document, contents):
        contents["cd_lengths"] = contents["cd_lengths"] + 1

    path = _rewrite(saved[0], tmp_path / "a.npz", edit)
    _refused(path, saved[1], "do not add up")


def test_model_free_agent_without_q(saved, tmp_path):
    def edit(document, contents):
        del document["rankers"]["q"]
        for key in [k for k in contents if k.startswith("ranker/q/")]:
            del contents[key]

    path = _rewrite(saved[0], tmp_path / "a.npz", edit)
    _refused(path, saved[1], "'q'")


def _same_agent(loaded, agent):
    np.testing.assert_array_equal(loaded.u_.dual_coef_, agent.u_.dual_coef_)
    np.testing.assert_array_equal(loaded.q_.dual_coef_, agent.q_.dual_coef_)
    assert loaded.config == agent.config


@given(data=st.data())
def test_truncated_or_flipped_files_are_refused_or_identical(saved, tmp_path_factory, data):
    path, env, agent = saved
    original = path.read_bytes()
    if data.draw(st.booleans(), label="truncate"):
        content = original[: data.draw(st.integers(0, len(original) - 1), label="length")]
    else:
        content = bytearray(original)
        for _ in range(data.draw(st.integers(1, 3), label="flips")):
            where = data.draw(st.integers(0, len(content) - 1), label="where")
            content[where] ^= data.draw(st.integers(1, 255), label="mask")
        content = bytes(content)
    target = tmp_path_factory.mktemp("flips") / "agent.npz"
    target.write_bytes(content)
    try:
        loaded = AIPoL.load(target, env=env)
    except ValueError as error:
        assert "\n" not in str(error) and "allow_pickle" not in str(error)
        return
    _same_agent(loaded, agent)  # a flip in a byte that no reader uses (a zip timestamp)


_ARRAYS = st.one_of(
    st.builds(np.zeros, st.integers(0, 4)),
    st.builds(lambda t: np.array(t), st.text(max_size=4)),
    st.builds(lambda n: np.frombuffer(json.dumps({"format": n}).encode(), np.uint8),
              st.sampled_from([persistence.FORMAT, "other"])),
)


@given(
    arrays=st.dictionaries(
        st.sampled_from(["metadata", "sha256", "actions", "u", "ranker/u/coef_", "x"]),
        _ARRAYS,
        max_size=4,
    ),
    wrap_pickle=st.booleans(),
)
def test_foreign_npz_and_pickles_are_refused(saved, tmp_path_factory, arrays, wrap_pickle):
    folder = tmp_path_factory.mktemp("foreign")
    marker = folder / "marker"
    target = folder / "agent.npz"
    if wrap_pickle:
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w") as archive:
            archive.writestr("metadata.npy", pickle.dumps(_Payload(marker)))
            for name, array in arrays.items():
                if name == "metadata":
                    continue
                member = io.BytesIO()
                np.save(member, array)
                archive.writestr(f"{name}.npy", member.getvalue())
        target.write_bytes(buffer.getvalue())
    else:
        np.savez(target, **arrays)
    _refused(target, saved[1])
    assert not marker.exists()


# Files whose digest matches but whose content does not make an agent: refused at load,
# with a ValueError naming the file and the member.


def _refused_at(path, env, *words):
    assert str(path) in _refused(path, env, *words)


def test_a_non_numeric_control_timestep(saved, tmp_path):
    def edit(document, contents):
        document["task"]["control_timestep"] = "fast"

    _refused_at(_rewrite(saved[0], tmp_path / "a.npz", edit), saved[1], "'control_timestep'")


def test_non_numeric_actions_in_the_signature(saved, tmp_path):
    def edit(document, contents):
        document["task"]["actions"] = [["left"], ["none"], ["right"]]

    _refused_at(_rewrite(saved[0], tmp_path / "a.npz", edit), saved[1], "'actions'")


def test_fractional_cd_lengths(saved, tmp_path):
    def edit(document, contents):
        contents["cd_lengths"] = np.array([29.5, 30.5])

    _refused_at(_rewrite(saved[0], tmp_path / "a.npz", edit), saved[1], "'cd_lengths'")


def test_out_of_range_feature_columns(saved, tmp_path):
    def edit(document, contents):
        contents["feature_columns"] = np.array([0, 99])

    _refused_at(_rewrite(saved[0], tmp_path / "a.npz", edit), saved[1], "'feature_columns'")


@pytest.mark.parametrize("attribute", ["dual_coef_", "landmarks_"])
def test_ranker_coefficients_with_nan(saved, tmp_path, attribute):
    def edit(document, contents):
        contents[f"ranker/u/{attribute}"] = np.full_like(contents[f"ranker/u/{attribute}"],
                                                         np.nan)

    _refused_at(_rewrite(saved[0], tmp_path / "a.npz", edit), saved[1], f"'{attribute}'")


def test_a_negative_gamma(saved, tmp_path):
    def edit(document, contents):
        document["rankers"]["q"]["scalars"]["gamma_"] = -1.0

    _refused_at(_rewrite(saved[0], tmp_path / "a.npz", edit), saved[1], "'q'", "gamma_")


def test_actions_that_are_not_the_signatures(saved, tmp_path):
    def edit(document, contents):
        contents["actions"] = np.array([[50.0], [0.0], [1.0]])

    _refused_at(_rewrite(saved[0], tmp_path / "a.npz", edit), saved[1], "'actions'", "[[50.0]")


def test_json_nested_too_deep(saved, tmp_path):
    deep = "[" * 100_000 + "]" * 100_000

    def text(document):
        return document[:-1] + f', "deep": {deep}}}'

    _refused_at(_rewrite(saved[0], tmp_path / "a.npz", text=text), saved[1], "nested")


def test_an_intact_file_still_loads(saved, tmp_path):
    path = _rewrite(saved[0], tmp_path / "a.npz")
    assert AIPoL.load(path, env=saved[1]).u_ is not None
