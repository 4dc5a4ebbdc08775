"""The package's layering promises: a cheap ranker import, one meaning of "neutral"."""

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import aipol_mj
from aipol_mj import render, suite
from aipol_mj.aipol.cd.counterdemo import make_controller
from aipol_mj.suite.environment import neutral_action


def _python(code: str) -> str:
    """The stdout of ``code`` run by a fresh interpreter."""
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    return result.stdout.strip()


def test_importing_the_ranker_loads_no_physics_or_gymnasium():
    code = (
        "import sys, aipol_mj.ranking\n"
        "heavy = sorted({m.split('.')[0] for m in sys.modules} & "
        "{'mujoco', 'dm_control', 'gymnasium', 'dm_env'})\n"
        "print(','.join(heavy))"
    )
    assert _python(code) == ""


def test_gymnasium_ids_registered_through_the_module_prefix():
    code = (
        "import gymnasium\n"
        "env = gymnasium.make('aipol_mj:aipol_mj/Pendulum-v0')\n"
        "print(env.unwrapped.spec.id)"
    )
    assert _python(code) == "aipol_mj/Pendulum-v0"


@pytest.mark.parametrize("domain, task", suite.ALL_TASKS)
def test_neutral_is_the_all_zero_action_everywhere(domain, task):
    env = suite.load(domain, task, task_kwargs={"random": 0})
    actions = env.task.actions
    index = neutral_action(actions)
    assert np.all(actions[index] == 0.0)
    # The renderer's 'neutral' policy and the CDs' neutral controller take that same row.
    time_step = env.reset()
    np.testing.assert_array_equal(render.named_policy(env, "neutral")(time_step), actions[index])
    assert make_controller("neutral", actions, np.random.default_rng(0))() == index


def test_the_bicycle_neutral_action_does_not_lean():
    env = suite.load("bicycle", "balance", task_kwargs={"random": 0})
    names = list(env.task.ACTION_NAMES)
    assert names[neutral_action(env.task.actions)] != "lean_left"
    assert names[len(names) // 2] == "lean_left"  # the middle row, which 'neutral' once took


def test_gymnasium_ids_registered_when_gymnasium_comes_after_the_package():
    code = (
        "import aipol_mj, sys\n"
        "assert 'gymnasium' not in sys.modules\n"
        "import gymnasium\n"
        "env = gymnasium.make('aipol_mj/MountainCar-v0')\n"
        "print(env.unwrapped.spec.id)"
    )
    assert _python(code) == "aipol_mj/MountainCar-v0"


# Sizes and duck typing ------------------------------------------------------------------------

PACKAGE = Path(aipol_mj.__file__).parent
MAX_CLASS_LINES = 300
MAX_FUNCTION_LINES = 60
#: Functions allowed over MAX_FUNCTION_LINES, each with its reason: ("module path:name", why).
LONG_FUNCTIONS: tuple[tuple[str, str], ...] = ()
MAX_DUCK_TYPING_LINES = 10


def _trees():
    for path in sorted(PACKAGE.rglob("*.py")):
        yield path.relative_to(PACKAGE.parent).as_posix(), ast.parse(path.read_text())


def _lines(node: ast.AST) -> int:
    return node.end_lineno - node.lineno + 1


def test_no_class_over_300_lines_and_no_function_over_60_but_the_named_ones():
    allowed = {name for name, _ in LONG_FUNCTIONS}
    too_long, found = [], set()
    for path, tree in _trees():
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef) and _lines(node) > MAX_CLASS_LINES:
                too_long.append(f"class {path}:{node.name} ({_lines(node)} lines)")
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and (
                    _lines(node) > MAX_FUNCTION_LINES):
                name = f"{path}:{node.name}"
                found.add(name)
                if name not in allowed:
                    too_long.append(f"function {name} ({_lines(node)} lines)")
    assert not too_long, too_long
    assert allowed <= found, f"exceptions no longer needed: {sorted(allowed - found)}"


def _duck_typing(call: ast.Call) -> bool:
    """A probe: ``hasattr(x, ...)``, ``getattr`` with a default (it asks whether ``x`` has
    the member), or ``getattr`` of a literal name. A two-argument ``getattr`` of a computed
    name reads a member that must be there (a dataclass field, a registry's entry, a
    forwarded attribute, by its name): it raises if absent, and is not counted."""
    if not isinstance(call.func, ast.Name) or call.func.id not in ("getattr", "hasattr"):
        return False
    if call.func.id == "hasattr" or len(call.args) > 2:
        return True
    return len(call.args) == 2 and isinstance(call.args[1], ast.Constant)


def _duck_typing_lines() -> list[str]:
    lines = set()
    for path, tree in _trees():
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and _duck_typing(node):
                lines.add(f"{path}:{node.lineno}")
    return sorted(lines)


def test_at_most_ten_duck_typing_lines_and_the_task_protocol_probes_in_one():
    lines = _duck_typing_lines()
    assert len(lines) <= MAX_DUCK_TYPING_LINES, lines
    protocol = [line for line in lines if line.startswith("aipol_mj/suite/protocol.py:")]
    assert len(protocol) == 1, protocol


def test_the_duck_typing_rule_counts_probes_and_not_reads_by_name():
    def counted(code: str) -> bool:
        return _duck_typing(ast.parse(code).body[0].value)

    assert counted("hasattr(task, 'up')")
    assert counted("getattr(task, 'up', None)")
    assert counted("getattr(task, name, None)")
    assert counted("getattr(task, 'up')")
    assert not counted("getattr(self, field.name)")
    assert not counted("len(x)")
