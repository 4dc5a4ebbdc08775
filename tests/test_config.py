"""AIPoL hyper-parameters: Table 1 in one place, the defaults, and their validation."""

import dataclasses

import pytest

from aipol_mj.aipol import AIPoLConfig
from aipol_mj.aipol.flat import FLAT, Q_FIELDS
from aipol_mj.aipol.recipes import DEVIATIONS, TABLE_1


@pytest.mark.parametrize("domain", sorted(TABLE_1))
def test_defaults_are_table_1_except_the_documented_deviations(domain):
    # Each kind of agent holds the fields it reads (Q's are model-free only), so each field is
    # compared in the kind that reads it.
    differing = set()
    for model_free in (False, True):
        config = AIPoLConfig.for_domain(domain, model_free=model_free)
        paper = AIPoLConfig.for_domain(domain, paper=True, model_free=model_free)
        every = set(FLAT)
        read = set(Q_FIELDS) if model_free else every - set(Q_FIELDS)
        config, paper = config.to_flat(), paper.to_flat()
        for name, value in TABLE_1[domain].items():
            if name in read:
                assert paper[name] == value
                if name not in DEVIATIONS[domain]:
                    assert config[name] == value, name
        names = [name for name in FLAT if name in read]
        differing |= {name for name in names if config[name] != paper[name]}
    assert differing == set(DEVIATIONS[domain])


def test_table_1_as_printed():
    assert TABLE_1["mountain_car"]["cd_length"] == 1000 and TABLE_1["mountain_car"]["eta"] == 0.1
    assert TABLE_1["bicycle"]["n_cds"] == 20 and TABLE_1["bicycle"]["cd_length"] == 5
    assert TABLE_1["bicycle"]["q_constraints"] == 5000 and TABLE_1["bicycle"]["eta"] == 0.01
    assert (TABLE_1["pendulum"]["u_C"], TABLE_1["pendulum"]["u_gamma"]) == (1e-5, 0.5)
    assert AIPoLConfig.for_domain("bicycle").planner.lookahead == 2  # Sec. 4.3


def test_overrides_and_round_trip():
    config = AIPoLConfig.for_domain("mountain_car", model_free=True, q_constraints=50)
    assert config.model_free and config.q.constraints == 50
    assert AIPoLConfig.from_dict(config.to_dict()) == config
    held = AIPoLConfig.for_domain("bicycle", hold=20)
    assert held.planner.hold == 20 and AIPoLConfig.from_dict(held.to_dict()) == held
    with pytest.raises(ValueError, match=r"Unknown AIPoLConfig fields \['colour'\]"):
        AIPoLConfig.for_domain("mountain_car", colour="red")
    with pytest.raises(ValueError, match="No defaults for domain 'cartpole'"):
        AIPoLConfig.for_domain("cartpole")
    with pytest.raises(ValueError, match="Unknown AIPoLConfig fields"):
        AIPoLConfig.from_dict({**config.to_dict(), "extra": 1})


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("n_cds", 0, "n_cds must be an integer >= 1"),
        ("cd_length", 1, r"cd_length must be an integer >= 2 \(a CD ranks at least two states\)"),
        ("cd_length", 2.5, "cd_length must be an integer"),
        ("u_C", 0.0, "u_C must be a finite number > 0"),
        ("u_gamma", float("inf"), "u_gamma must be a finite number > 0"),
        ("q_gamma", -1.0, "q_gamma must be a finite number > 0"),
        ("eta", 1.5, r"eta must lie in \(0, 1\]"),
        ("lookahead", 0, "lookahead must be an integer >= 1"),
        ("lookahead", 5, r"lookahead must lie in \[1, 4\]"),
        ("hold", 0, "hold must be an integer >= 1"),
        ("hold", 2.0, "hold must be an integer >= 1"),
        ("noise_samples", -1, "noise_samples must be an integer >= 0"),
        ("tail", -1, "tail must be an integer >= 0"),
        ("feature_units", "metric", "feature_units must be one of 'scaled', 'paper'"),
        ("tail_top", 1.5, "tail_top must be an integer >= 0"),
        ("commit", 0, "commit must be an integer >= 1"),
        ("commit", 2, r"commit=2 with planner.hold=1 .*lower commit to at most 1"),
        ("q_horizon", 3, "q_horizon must be 1 or 2"),
        ("cd_controller", "expert", "cd_controller must be one of 'neutral', 'random'"),
        ("model_free", "yes", "model_free must be True or False"),
        ("q_episode_length", 1, "q_episode_length must be an integer >= 2"),
    ],
)
def test_out_of_range_values_are_refused(field, value, message):
    with pytest.raises(ValueError, match=message):
        AIPoLConfig.from_flat(**{field: value})


def test_dm_control_defaults_need_their_task():
    config = AIPoLConfig.for_domain("dm_control/pendulum", task="swingup")
    assert config.cd.start == "target" and config.cd.mirror and config.planner.tail > 0
    with pytest.raises(ValueError, match="task='swingup'"):
        AIPoLConfig.for_domain("dm_control/pendulum")
    with pytest.raises(ValueError, match="no values"):
        AIPoLConfig.for_domain("dm_control/pendulum", task="swingup", paper=True)


def test_a_domain_record_holds_values_for_the_model_free_agent_alone():
    based = AIPoLConfig.for_domain("mountain_car")
    free = AIPoLConfig.for_domain("mountain_car", model_free=True)
    assert (based.u.ranker.gamma, based.cd.slide_damping, based.cd.damping_mode) == (
        0.01, 0.5, "add_below")
    # pi_Q keeps Table 1's U; an override still wins.
    assert (free.u.ranker.gamma, free.cd.slide_damping, free.cd.damping_mode) == (
        1e-3, 0.0, "add")
    car = "mountain_car"
    assert AIPoLConfig.for_domain(car, model_free=True, u_gamma=0.05).u.ranker.gamma == 0.05
    assert AIPoLConfig.for_domain(car, model_free=True, paper=True).u.ranker.gamma == 1e-3


def test_from_record_lets_the_records_ignored_fields_yield_to_the_overrides():
    record = {"lookahead": 2, "tail": 3, "tail_top": 1}
    config = AIPoLConfig.from_record(record, planner="sampling")
    flat = config.to_flat()
    assert (config.planner_name, flat["lookahead"], flat["tail"]) == ("sampling", 1, 0)
    assert AIPoLConfig.from_record(record) == AIPoLConfig.from_flat(**record)
    with pytest.raises(ValueError, match="Unknown AIPoLConfig fields"):
        AIPoLConfig.from_record({"lookahed": 2})
    assert AIPoLConfig.from_record(record, tail=0).planner.tail_top == 0  # the record's yields
    with pytest.raises(ValueError, match="tail_top=1 with tail=0"):
        AIPoLConfig.from_record({"tail": 3}, tail=0, tail_top=1)  # an override never does


def test_a_task_rule_applies_below_its_threshold_only(monkeypatch):
    from aipol_mj.aipol.recipes import defaults as config_module

    record = config_module.DEFAULTS["pendulum"]
    rule = config_module.TaskRule("friction", 0.5, {"tail": 7}, why="a test")
    monkeypatch.setitem(config_module.DEFAULTS, "pendulum",
                        dataclasses.replace(record, task_rules=(rule,)))
    plain = AIPoLConfig.for_domain("pendulum")
    assert AIPoLConfig.for_domain("pendulum", task_kwargs={"friction": 0.1}).planner.tail == 7
    for kwargs in ({"friction": 0.5}, {"friction": 2}, {"random": 3}, {"friction": "x"}, None):
        assert AIPoLConfig.for_domain("pendulum", task_kwargs=kwargs) == plain
    # Overrides and the paper's values stay above the rule.
    rough = {"friction": 0.1}
    assert AIPoLConfig.for_domain("pendulum", task_kwargs=rough, tail=3).planner.tail == 3
    assert AIPoLConfig.for_domain("pendulum", paper=True, task_kwargs={"friction": 0.1}) == (
        AIPoLConfig.for_domain("pendulum", paper=True))


def test_the_bicycle_takes_more_cds_a_longer_tail_and_an_ensemble_below_its_rules_speeds():
    from aipol_mj import cli

    def cds_and_tail(config):
        return config.cd.n_cds, config.planner.tail

    slow = AIPoLConfig.for_domain("bicycle", task_kwargs={"speed": 2.0})
    assert cds_and_tail(slow) == (40, 20)
    for speed in (10 / 3.6, 3.5):
        paper_speed_and_up = AIPoLConfig.for_domain("bicycle", task_kwargs={"speed": speed})
        assert cds_and_tail(paper_speed_and_up) == (20, 10) == cds_and_tail(
            AIPoLConfig.for_domain("bicycle"))
    overridden = AIPoLConfig.for_domain("bicycle", task_kwargs={"speed": 2.0}, n_cds=5)
    assert cds_and_tail(overridden) == (5, 20)
    # Below the second rule's 2.25 m/s, U is also the mean of 3 rankers.
    ensembles = {speed: AIPoLConfig.for_domain("bicycle", task_kwargs={"speed": speed})
                 .u.ensemble for speed in (2.0, 2.25, 2.5, 10 / 3.6)}
    assert ensembles == {2.0: 3, 2.25: 1, 2.5: 1, 10 / 3.6: 1}
    parser = cli.build_parser()
    args = parser.parse_args(["train", "bicycle", "--task-kwarg", "speed=2.0", "--out", "a"])
    assert cds_and_tail(cli._config(args)) == (40, 20)
    assert cli._config(args).u.ensemble == 3


@pytest.mark.parametrize("domain", sorted(TABLE_1))
def test_every_task_rule_gives_its_reason_and_builds(domain):
    from aipol_mj.aipol.recipes import DEFAULTS

    for rule in DEFAULTS[domain].task_rules:
        assert rule.why
        below = AIPoLConfig.for_domain(domain, task_kwargs={rule.task_kwarg: rule.threshold / 2})
        assert {name: below.to_flat()[name] for name in rule.values} == dict(rule.values)
