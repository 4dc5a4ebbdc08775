"""The declared seams: the task protocol, the ranker and planner registries, the config's
constraints and cross-field check, and the lab notebook kept in docs/."""

import ast
import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.aipol import AIPoL, AIPoLConfig
from aipol_mj.aipol.flat import Q_FIELDS
from aipol_mj.aipol.planning import registry as planner_registry
from aipol_mj.aipol.planning.options import PlannerOptions
from aipol_mj.aipol.recipes import DEFAULTS, DEVIATIONS
from aipol_mj.aipol.recipes.dm_control_defaults import DM_CONTROL_DEFAULTS
from aipol_mj.params import Integer
from aipol_mj.ranking import RANKERS, FittedState, register_ranker
from aipol_mj.suite.dm_control_tasks import PREFIX, RECIPES

ROOT = Path(__file__).resolve().parents[1]


# The task protocol ---------------------------------------------------------------------------


def test_a_plain_dm_control_task_is_refused_once_naming_every_missing_member():
    from dm_control import suite as dm_suite

    env = dm_suite.load("cartpole", "balance", task_kwargs={"random": 0})
    with pytest.raises(ValueError) as caught:
        AIPoL().fit(env, seed=0)
    text = str(caught.value)
    for member in ("'actions'", "'STARTS'", "'start'", "'control'", "'failed'", "AIPoLTask"):
        assert member in text


def test_bind_checks_the_protocol_too():
    from dm_control import suite as dm_suite

    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    agent = AIPoL.for_domain("mountain_car", n_cds=1, cd_length=30).fit(env, seed=0)
    with pytest.raises(ValueError, match="AIPoLTask"):
        agent.bind(dm_suite.load("cartpole", "balance", task_kwargs={"random": 0}))


# Rankers --------------------------------------------------------------------------------------


class MeanPairRanker(FittedState):
    """A trivial linear ranker: w is the mean difference x_i - x_j over the ordered pairs."""

    def __init__(self, C=1.0, gamma=1.0, kernel="linear", random_state=None):
        self.C, self.gamma, self.kernel, self.random_state = C, gamma, kernel, random_state

    def get_params(self, deep=True):
        return dict(C=self.C, gamma=self.gamma, kernel=self.kernel,
                    random_state=self.random_state)

    def fit(self, X, y, groups=None):
        X, y = np.asarray(X, dtype=float), np.asarray(y, dtype=float)
        groups = np.zeros(len(y)) if groups is None else np.asarray(groups)
        coef = np.zeros(X.shape[1])
        for group in np.unique(groups):
            rows = groups == group
            coef += (y[rows] - y[rows].mean()) @ (X[rows] - X[rows].mean(axis=0))
        self.coef_, self.n_features_in_ = coef / len(y), X.shape[1]
        return self

    def fit_pairs(self, X, pairs):
        X, pairs = np.asarray(X, dtype=float), np.asarray(pairs)
        self.coef_ = (X[pairs[:, 0]] - X[pairs[:, 1]]).mean(axis=0)
        self.n_features_in_ = X.shape[1]
        return self

    def check_fitted_state(self):
        coef = np.asarray(getattr(self, "coef_", None), dtype=float)
        if coef.shape != (self.n_features_in_,) or not np.isfinite(coef).all():
            raise ValueError("has a bad 'coef_'")

    def scorer(self):
        coef = np.asarray(self.coef_, dtype=float)
        return lambda rows: np.asarray(rows, dtype=float) @ coef


@pytest.fixture
def mean_pair():
    register_ranker("mean_pair", MeanPairRanker)
    yield "mean_pair"
    del RANKERS["mean_pair"]


@pytest.mark.parametrize("model_free", [False, True])
def test_a_second_ranker_plugs_in_by_one_entry_and_is_saved_and_loaded(
    mean_pair, model_free, tmp_path
):
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    agent = AIPoL.for_domain(
        "mountain_car", model_free=model_free, ranker=mean_pair, n_cds=2, cd_length=40
    ).fit(env, seed=0)
    assert type(agent.u_) is MeanPairRanker
    loaded = AIPoL.load(agent.save(tmp_path / "agent.npz"), env=env)
    for part in ("u", "q") if model_free else ("u",):
        assert type(getattr(loaded, f"{part}_")) is MeanPairRanker
        np.testing.assert_array_equal(getattr(loaded, f"{part}_").coef_,
                                      getattr(agent, f"{part}_").coef_)
    observations = np.array([[-0.5, 0.0], [-1.0, 0.03], [0.2, -0.02]])
    np.testing.assert_array_equal(loaded.pseudo_value(observations),
                                  agent.pseudo_value(observations))


def test_an_unregistered_ranker_is_refused():
    with pytest.raises(ValueError, match="ranker must be one of 'rank_svm', got 'forest'"):
        AIPoLConfig.from_flat(ranker="forest")
    with pytest.raises(ValueError, match="lacks fit_pairs"):
        register_ranker("half", type("Half", (), {"fit": lambda self: self}))


# Planners -------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class FixedOptions(PlannerOptions):
    """The fixed planner's one option."""

    CONSTRAINTS = {"action": Integer(0)}
    action: int = 0


class FixedPlanner:
    """Always the same action: the smallest planner the registry takes."""

    def __init__(self, problem):
        self.action = problem.options.action
        self.n_actions = len(problem.actions)

    def __call__(self, state):
        return self.action


@pytest.fixture
def fixed():
    planner_registry.register_planner("fixed", FixedPlanner, FixedOptions)
    yield "fixed"
    del planner_registry.PLANNERS["fixed"]


def test_a_second_planner_plugs_in_by_one_entry(fixed):
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    config = AIPoLConfig.from_flat(n_cds=1, cd_length=30, planner=fixed,
                                   planner_options={"action": 2})
    agent = AIPoL(config).fit(env, seed=0)
    assert isinstance(agent._planner, FixedPlanner)
    assert agent.act_now() == 2
    with pytest.raises(ValueError, match="lookahead=2 with planner='fixed'"):
        AIPoLConfig.from_flat(planner=fixed, lookahead=2)
    with pytest.raises(ValueError, match=r"planner_options \['depth'\].*valid: 'action'"):
        AIPoLConfig.from_flat(planner=fixed, planner_options={"depth": 3})
    with pytest.raises(ValueError, match="action must be an integer >= 0"):
        AIPoLConfig.from_flat(planner=fixed, planner_options={"action": -1})
    with pytest.raises(ValueError, match=r"planner_options \['action'\].*valid: none"):
        AIPoLConfig.from_flat(planner_options={"action": 1})


# The config -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "fields, named",
    [
        (dict(tail=0, tail_top=2), ("tail_top=2", "tail=0")),
        (dict(lookahead=1, tail=5, tail_top=1), ("tail_top=1", "lookahead=1")),
        (dict(u_features="quadratic", u_gamma=5.0), ("u_gamma=5.0", "u_features='quadratic'")),
        (dict(q_features="quadratic", q_gamma=5.0, model_free=True), ("q_gamma", "q_features")),
        (dict(q_gamma=0.03), ("q_gamma=0.03", "model_free=False")),
        (dict(eta=0.5), ("eta=0.5", "model_free=False")),
        (dict(q_tail=10), ("q_tail=10", "model_free=False")),
        (dict(model_free=True, tail=10), ("tail=10", "model_free=True")),
        (dict(model_free=True, lookahead=2), ("lookahead=2", "model_free=True")),
        (dict(model_free=True, noise_samples=3), ("noise_samples=3", "model_free=True")),
    ],
)
def test_an_option_the_agent_would_ignore_is_refused_naming_both_fields(fields, named):
    with pytest.raises(ValueError) as caught:
        AIPoLConfig.from_flat(**fields)
    for word in named:
        assert word in str(caught.value)


def _every_domain_default():
    for domain in DEFAULTS:
        for paper in (False, True):
            yield domain, None, paper
    for domain, task in DM_CONTROL_DEFAULTS:
        yield PREFIX + domain, task, False


@pytest.mark.parametrize("model_free", [False, True])
@pytest.mark.parametrize("domain, task, paper", list(_every_domain_default()))
def test_every_domain_default_constructs(domain, task, paper, model_free):
    config = AIPoLConfig.for_domain(domain, task=task, paper=paper, model_free=model_free)
    assert AIPoLConfig.from_dict(config.to_dict()) == config
    ignored = [f for f in Q_FIELDS if not model_free]
    values, default = config.to_flat(), AIPoLConfig.from_flat().to_flat()
    assert all(values[f] == default[f] for f in ignored)


def test_an_explicit_override_the_agent_would_ignore_is_refused():
    with pytest.raises(ValueError, match="q_gamma=0.1 with model_free=False"):
        AIPoLConfig.for_domain("mountain_car", q_gamma=0.1)
    with pytest.raises(ValueError, match="tail=6 with model_free=True"):
        AIPoLConfig.for_domain("bicycle", model_free=True, tail=6)
    assert AIPoLConfig.for_domain("bicycle", model_free=True, q_tail=6).q.tail == 6


def test_the_two_tails_have_their_own_names():
    based, free = (AIPoLConfig.for_domain("bicycle", model_free=m) for m in (False, True))
    assert (based.planner.tail, based.q) == (10, None)
    assert (free.planner, free.q.tail) == (None, 11)


def test_a_dict_written_with_one_tail_is_read_as_it_acted():
    old = AIPoLConfig.from_flat().to_flat()
    del old["q_tail"], old["ranker"], old["planner"], old["planner_options"]
    free = AIPoLConfig.from_saved({**old, "model_free": True, "tail": 10, "tail_top": 1,
                                   "lookahead": 2, "q_horizon": 2})
    flat = free.to_flat()
    assert (free.q.tail, flat["tail"], flat["tail_top"], flat["lookahead"]) == (10, 0, 0, 1)
    assert free.q.horizon == 2
    based = AIPoLConfig.from_saved({**old, "q_gamma": 0.03, "tail": 10})
    assert (based.q, based.planner.tail) == (None, 10)


@pytest.mark.parametrize("field", ["u_C", "u_gamma", "q_C", "q_gamma", "eta"])
def test_python_ints_beyond_float_range_are_refused(field):
    with pytest.raises(ValueError, match=f"{field} must"):
        AIPoLConfig.from_flat(**{field: 10**400})


def test_every_field_has_one_constraint():
    from aipol_mj.aipol.flat import FLAT, constraints
    CONSTRAINTS = constraints()

    names = set(FLAT)
    assert set(CONSTRAINTS) == names - {"planner_options"}


# Seeds and memory -----------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [1.5, "x", True, -1, None])
def test_a_bad_seed_is_refused_before_any_work(seed):
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        AIPoL.for_domain("mountain_car").fit(env, seed=seed)


def test_numpy_integer_seeds_are_seeds():
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    agent = AIPoL.for_domain("mountain_car", n_cds=1, cd_length=20).fit(env, seed=np.int64(3))
    assert agent.u_ is not None


def test_a_config_whose_memory_is_absurd_is_refused_before_training():
    env = suite.load("bicycle", "balance", task_kwargs={"random": 0})
    agent = AIPoL.for_domain("bicycle", noise_samples=1_000_000_000)
    with pytest.raises(ValueError, match=r"needs about [0-9.e+]+ GiB"):
        agent.fit(env, seed=0)
    assert not hasattr(agent, "counter_demonstrations_")


# The notebook in docs/, and one spelling of each fact ----------------------------------------


def test_every_deviation_has_its_section_in_docs_and_back():
    text = (ROOT / "docs" / "deviations.md").read_text()
    sections = set(re.findall(r"^### (\w+)\.(\w+)$", text, flags=re.MULTILINE))
    entries = {(domain, field) for domain, fields in DEVIATIONS.items() for field in fields}
    assert sections == entries
    for domain, fields in DEVIATIONS.items():
        for field, reason in fields.items():
            assert "\n" not in reason and len(reason) <= 90, (domain, field)
    for domain, record in DEFAULTS.items():
        for rule in record.task_rules:
            for field in rule.values:
                heading = f"### {domain}.{field} below {rule.task_kwarg} {rule.threshold:g}"
                assert heading in text, heading


def test_dm_control_defaults_are_keyed_as_the_recipes():
    assert set(DM_CONTROL_DEFAULTS) == set(RECIPES)
    assert (ROOT / "docs" / "dm_control.md").is_file()


def test_no_module_docstring_is_longer_than_40_lines():
    long = {}
    for path in sorted((ROOT / "aipol_mj").rglob("*.py")):
        tree = ast.parse(path.read_text())
        if ast.get_docstring(tree) is not None:
            node = tree.body[0]
            lines = node.end_lineno - node.lineno + 1
            if lines > 40:
                long[str(path.relative_to(ROOT))] = lines
    assert not long
