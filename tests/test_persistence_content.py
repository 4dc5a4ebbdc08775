"""Agent files whose digest matches but whose content does not make an agent are refused at
load, with a ValueError naming the member, instead of failing (or acting wrongly) later."""

import json

import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.aipol import AIPoL, persistence


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    folder = tmp_path_factory.mktemp("agents")
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    agent = AIPoL.for_domain("mountain_car", model_free=True, n_cds=2, cd_length=30)
    path = agent.fit(env, seed=0).save(folder / "car.npz")
    return path, env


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


def _refused(path, env, *words):
    with pytest.raises(ValueError) as caught:
        AIPoL.load(path, env=env)
    text = str(caught.value)
    assert str(path) in text and "\n" not in text
    for word in words:
        assert word in text, text


def test_a_non_numeric_control_timestep(saved, tmp_path):
    def edit(document, contents):
        document["task"]["control_timestep"] = "fast"

    _refused(_rewrite(saved[0], tmp_path / "a.npz", edit), saved[1], "'control_timestep'")


def test_non_numeric_actions_in_the_signature(saved, tmp_path):
    def edit(document, contents):
        document["task"]["actions"] = [["left"], ["none"], ["right"]]

    _refused(_rewrite(saved[0], tmp_path / "a.npz", edit), saved[1], "'actions'")


def test_fractional_cd_lengths(saved, tmp_path):
    def edit(document, contents):
        contents["cd_lengths"] = np.array([29.5, 30.5])

    _refused(_rewrite(saved[0], tmp_path / "a.npz", edit), saved[1], "'cd_lengths'")


def test_out_of_range_feature_columns(saved, tmp_path):
    def edit(document, contents):
        contents["feature_columns"] = np.array([0, 99])

    _refused(_rewrite(saved[0], tmp_path / "a.npz", edit), saved[1], "'feature_columns'")


@pytest.mark.parametrize("attribute", ["dual_coef_", "landmarks_"])
def test_ranker_coefficients_with_nan(saved, tmp_path, attribute):
    def edit(document, contents):
        contents[f"ranker/u/{attribute}"] = np.full_like(contents[f"ranker/u/{attribute}"],
                                                         np.nan)

    _refused(_rewrite(saved[0], tmp_path / "a.npz", edit), saved[1], f"'{attribute}'")


def test_a_negative_gamma(saved, tmp_path):
    def edit(document, contents):
        document["rankers"]["q"]["scalars"]["gamma_"] = -1.0

    _refused(_rewrite(saved[0], tmp_path / "a.npz", edit), saved[1], "'q'", "gamma_")


def test_actions_that_are_not_the_signatures(saved, tmp_path):
    def edit(document, contents):
        contents["actions"] = np.array([[50.0], [0.0], [1.0]])

    _refused(_rewrite(saved[0], tmp_path / "a.npz", edit), saved[1], "'actions'", "[[50.0]")


def test_json_nested_too_deep(saved, tmp_path):
    deep = "[" * 100_000 + "]" * 100_000

    def text(document):
        return document[:-1] + f', "deep": {deep}}}'

    _refused(_rewrite(saved[0], tmp_path / "a.npz", text=text), saved[1], "nested")


def test_an_intact_file_still_loads(saved, tmp_path):
    path = _rewrite(saved[0], tmp_path / "a.npz")
    assert AIPoL.load(path, env=saved[1]).u_ is not None
