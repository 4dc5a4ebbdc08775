"""``aipol-mj``: one task syntax for every command, a fast start, and refused inputs."""

import contextlib
import io
import json
import subprocess
import sys
from unittest import mock

import pytest

from aipol_mj import catalog, cli, scripts
from aipol_mj.aipol import AIPoL
from aipol_mj.cli import _common
from aipol_mj.cli.evaluate import format_summary

HEAVY = ("mujoco", "dm_control", "sklearn", "matplotlib", "scipy")


class Reached(Exception):
    """Raised by a stand-in for the command's work: the arguments got through."""


def _fail(*args, **kwargs):
    raise AssertionError("the command started its work before refusing its input")


def _run(argv):
    """(exit status, stdout, stderr) of ``aipol-mj argv``."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = cli.main(argv)
        except SystemExit as exit_:
            code = exit_.code
    return code, out.getvalue(), err.getvalue()


def _refused(argv, *words):
    code, _, err = _run(argv)
    assert code == 2, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"aipol-mj {argv[0]}: error: "), last
    for word in words:
        assert word in last, last
    return last


def _loaded_task(argv):
    """The (domain, task) that ``aipol-mj argv`` loads first."""
    seen = []

    def load(domain, task, *args, **kwargs):
        seen.append((domain, task))
        raise Reached

    with mock.patch("aipol_mj.suite.load", load):
        with pytest.raises(Reached):
            cli.main(argv)
    return seen[0]


@pytest.fixture(scope="module")
def agent_file(tmp_path_factory):
    from aipol_mj import suite

    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    agent = AIPoL.for_domain("mountain_car", n_cds=2, cd_length=30).fit(env, seed=0)
    return agent.save(tmp_path_factory.mktemp("agent") / "car.npz")


# A fast start -----------------------------------------------------------------------------

_SYS_MODULES = """
import sys
from aipol_mj import cli
argv = sys.argv[1:]
if argv:
    try:
        cli.main(argv)
    except SystemExit:
        pass
print("HEAVY", sorted(m for m in {heavy!r} if m in sys.modules))
"""


@pytest.mark.parametrize("argv", [[], ["--help"], ["--version"], ["tasks"]])
def test_the_cli_and_its_light_commands_import_no_physics_or_learning(argv):
    script = _SYS_MODULES.format(heavy=HEAVY)
    result = subprocess.run([sys.executable, "-c", script, *argv], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "HEAVY []"


def test_python_dash_m_runs_the_command():
    result = subprocess.run([sys.executable, "-m", "aipol_mj", "--version"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("aipol-mj ")
    help_ = subprocess.run([sys.executable, "-m", "aipol_mj", "evaluate", "--help"],
                           capture_output=True, text=True, timeout=120)
    assert help_.returncode == 0 and "DOMAIN" in help_.stdout and "default: 1" in help_.stdout


def test_the_catalog_holds_the_suites_tasks_and_facts():
    from aipol_mj import gym, suite
    from aipol_mj.suite.environment import task_facts

    names = [(d, t) for d, t, _ in catalog.all_tasks()]
    assert names == [*suite.ALL_TASKS, *suite.REFERENCE_TASKS, *suite.DM_CONTROL_TASKS]
    for entry in catalog.TASKS:
        env = suite.load(entry.domain, entry.task, task_kwargs={"random": 0})
        assert entry.facts() == task_facts(env), entry
    # The gymnasium ids are the registry's, with its episode lengths.
    assert {gym.ENV_IDS[e.gym_id]: gym.MAX_EPISODE_STEPS[e.gym_id] for e in catalog.TASKS
            if e.gym_id} == {(e.domain, e.task): e.episode_steps for e in catalog.TASKS
                             if e.gym_id}


def test_the_parsers_offer_what_the_modules_define():
    from aipol_mj import experiments, render
    from aipol_mj.experiments.sweep import BACKENDS
    from aipol_mj.suite.dm_control_tasks import PREFIX

    assert scripts.EXPERIMENT_NAMES == experiments.EXPERIMENTS
    assert scripts.BACKENDS == BACKENDS and _common.NAMED_POLICIES == render.NAMED_POLICIES
    assert _common.VIDEO_EXTENSIONS == tuple(render.VIDEO_CODECS) and catalog.PREFIX == PREFIX


# One task syntax: DOMAIN [TASK], or the id that `tasks` prints ---------------------------

_FORMS = {
    "train": ["--out", "{tmp}/a.npz"],
    "evaluate": ["--runs", "1"],
    "video": ["--out", "{tmp}/v.mp4"],
}


@pytest.mark.parametrize("command", sorted(_FORMS))
@pytest.mark.parametrize("entry", catalog.TASKS, ids=lambda entry: entry.name)
def test_every_command_takes_domain_task_and_the_id_tasks_prints(tmp_path, command, entry):
    rest = [word.format(tmp=tmp_path) for word in _FORMS[command]]
    expected = (entry.domain, entry.task)
    assert _loaded_task([command, entry.domain, entry.task, *rest]) == expected
    assert _loaded_task([command, entry.name, *rest]) == expected
    if len(catalog.TASKS_BY_DOMAIN[entry.domain]) == 1:
        assert _loaded_task([command, entry.domain, *rest]) == expected
    assert not list(tmp_path.iterdir())  # nothing written before the work


def test_the_ids_that_tasks_prints_are_accepted(capsys):
    assert cli.main(["tasks"]) == 0
    printed = [line.split()[0] for line in capsys.readouterr().out.splitlines()[1:-1]]
    assert printed == [entry.name for entry in catalog.TASKS]
    assert _loaded_task(["evaluate", printed[-1]]) == (catalog.TASKS[-1].domain,
                                                       catalog.TASKS[-1].task)


def test_a_wrong_form_shows_the_right_one():
    _refused(["evaluate", "dm_control/cartpole"], "several tasks",
             "aipol-mj evaluate DOMAIN [TASK]", "swingup")
    _refused(["evaluate", "cartpole"], "Unknown domain 'cartpole'", "dm_control/cartpole",
             "aipol-mj evaluate DOMAIN [TASK]")
    _refused(["evaluate", "mountain_car", "--runs", "1", "climb"],
             "unrecognized arguments: climb", "aipol-mj evaluate DOMAIN [TASK]")
    _refused(["train", "dm_control/cartpole/swingup", "balance", "--out", "a.npz"],
             "not both", "aipol-mj train DOMAIN [TASK]")
    _refused(["video", "mountain_car", "hover", "--out", "v.mp4"], "Unknown task 'hover'",
             "climb", "aipol-mj video DOMAIN [TASK]")
    _refused(["evaluate"], "aipol-mj evaluate DOMAIN [TASK]", "--agent FILE")
    _refused(["video", "--out", "v.mp4"], "aipol-mj video DOMAIN [TASK]")


def test_the_old_task_option_still_works_with_a_warning():
    argv = ["evaluate", "dm_control/cartpole", "--task", "swingup"]
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert _loaded_task(argv) == ("dm_control/cartpole", "swingup")
    assert "--task is deprecated; write aipol-mj evaluate dm_control/cartpole swingup" in (
        err.getvalue())
    _refused(["evaluate", "dm_control/cartpole", "balance", "--task", "swingup"], "disagree")


def test_an_agent_file_needs_neither_domain_nor_runs(tmp_path):
    parser = cli.build_parser()
    args = parser.parse_args(["evaluate", "--agent", "car.npz"])
    assert (args.domain, args.task, args.runs) == (None, None, 1)
    _common.resolve_task(args, agent_names_it=True)  # the file names the task: left to it
    assert (args.domain, args.task) == (None, None)
    video = parser.parse_args(["video", "mountain_car", "--agent", "a.npz", "--out", "v.mp4"])
    assert (video.domain, video.task) == ("mountain_car", None)  # no "required: task"
    missing = tmp_path / "none.npz"  # past the parser: the file itself is what is wrong
    last = _refused(["video", "mountain_car", "--agent", str(missing), "--out",
                     str(tmp_path / "v.mp4")], str(missing))
    assert "required" not in last


# Refused, or recorded, as they are ---------------------------------------------------------


def test_a_capped_episode_says_so_beside_its_success(tmp_path):
    records = tmp_path / "bicycle.json"
    code, out, err = _run(["evaluate", "bicycle", "--max-steps", "3", "--set", "n_cds=2",
                           "--json", str(records)])
    assert code == 0, err
    run = json.loads(records.read_text())["runs"][0]
    assert run["steps"] == 3 and run["capped"] is True and run["success"] is True
    summary = json.loads(records.read_text())["summary"]
    assert summary["capped"] == 1 and summary["successes"] == 1
    assert "capped by --max-steps (success over the steps run)  1 / 1" in out


@pytest.mark.parametrize("command", ["train", "evaluate"])
def test_random_is_not_a_task_kwarg_but_the_seed(tmp_path, command):
    rest = ["--out", str(tmp_path / "a.npz")] if command == "train" else []
    with mock.patch.object(AIPoL, "fit", _fail):
        _refused([command, "mountain_car", "--task-kwarg", "random=5", *rest],
                 "--task-kwarg random", "--seed")
    assert not list(tmp_path.iterdir())


_TIMINGS = ("decision_us", "decision_mean_us")


def _records(path):
    return [{k: v for k, v in r.items() if k not in _TIMINGS}
            for r in json.loads(path.read_text())["runs"]]


def test_jobs_with_an_agent_file_play_the_episodes_in_parallel_as_in_serial(agent_file,
                                                                           tmp_path):
    serial, parallel = tmp_path / "serial.json", tmp_path / "parallel.json"
    argv = ["evaluate", "--agent", str(agent_file), "--runs", "6", "--seed", "3",
            "--max-steps", "40"]
    assert _run([*argv, "--json", str(serial)])[0] == 0
    assert _run([*argv, "--jobs", "2", "--json", str(parallel)])[0] == 0
    records = _records(serial)
    assert [r["seed"] for r in records] == [3, 4, 5, 6, 7, 8]
    assert _records(parallel) == records


def test_a_video_of_the_reference_bicycle_is_a_clear_error(tmp_path):
    out = tmp_path / "x.mp4"
    with mock.patch("aipol_mj.render.render_episode", _fail):
        _refused(["video", "reference/bicycle", "balance", "--out", str(out)],
                 "reference/bicycle/balance", "no bodies to render", "video bicycle balance")
    assert not out.exists()


@pytest.mark.parametrize("bad", [["--set", "bogus=1"], ["--task-kwarg", "friction=abc"],
                                 ["--task-kwarg", "random=1"], ["--set", "u_gamma=-1"]])
def test_no_folder_is_made_for_bad_input(tmp_path, bad):
    with mock.patch.object(AIPoL, "fit", _fail):
        _refused(["train", "mountain_car", "--out", str(tmp_path / "a" / "b" / "agent.npz"),
                  *bad])
        _refused(["evaluate", "mountain_car", "--json", str(tmp_path / "c" / "d.json"), *bad])
    assert not list(tmp_path.iterdir())


def test_the_table_writes_whole_numbers_as_integers():
    stats = {"mean": 30000.0, "median": 30000.0, "min": 29990.0, "max": 30000.0}
    summary = {"runs": 2, "successes": 2, "criterion": "balance", "steps_balanced": stats,
               "decision_us": {"mean": 2512.25, "median": 0.4375, "min": 12345.6, "max": 7.0}}
    table = format_summary(summary)
    assert "e+" not in table
    assert "    30,000     30,000     29,990     30,000" in table
    assert "      2512     0.4375     12,346          7" in table
