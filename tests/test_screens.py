"""The command line the screens in agents/ share (aipol_mj.experiments.screens)."""

import json

import pytest

from aipol_mj.experiments.screens import (
    COMMANDS,
    dispatch,
    export_runs,
    refuse_unknown,
    screen_parser,
)


def _parser():
    return screen_parser("A screen.\n\nMore.", "runs/x.sqlite", "docs/x_runs.jsonl")


def test_the_parser_holds_the_commands_and_the_scripts_defaults(tmp_path):
    parser = _parser()
    assert parser.description == "A screen."
    args = parser.parse_args(["table"])
    assert args.command == "table" and args.seeds == "0-9"
    assert str(args.store) == "runs/x.sqlite" and str(args.jsonl) == "docs/x_runs.jsonl"
    with pytest.raises(SystemExit) as exit_:
        parser.parse_args(["plot"])
    assert exit_.value.code == 2


def test_an_unknown_name_exits_naming_the_known_ones(capsys):
    parser = _parser()
    refuse_unknown(parser, "variants", ["a"], ["a", "b"])  # all known: nothing happens
    with pytest.raises(SystemExit) as exit_:
        refuse_unknown(parser, "variants", ["a", "c"], ["a", "b"])
    assert exit_.value.code == 2
    assert "unknown variants ['c']; known: a, b" in capsys.readouterr().err


@pytest.mark.parametrize("command", COMMANDS)
def test_dispatch_calls_the_commands_function_alone(command):
    called = []
    functions = {name: (lambda args, name=name: called.append(name)) for name in COMMANDS}
    assert dispatch(_parser().parse_args([command]), **functions) == 0
    assert called == [command]


def test_the_export_is_the_runs_sorted_one_json_object_a_line(tmp_path, capsys):
    path = tmp_path / "deep" / "runs.jsonl"
    export_runs([{"seed": 2, "x": 1.5}, {"seed": 1, "x": None}], path,
                key=lambda r: r["seed"])
    assert [json.loads(line) for line in path.read_text().splitlines()] == [
        {"seed": 1, "x": None}, {"seed": 2, "x": 1.5}]
    assert f"wrote 2 runs to {path}" in capsys.readouterr().out
