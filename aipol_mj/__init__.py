"""aipol_mj: Anti Imitation-based Policy Learning on a MuJoCo suite.

Subpackages, along the way data flows: ``suite`` (the environments, dm_control style) and
``model`` (their exact transition model) -> ``ranking`` (RankSVM, knows nothing of MuJoCo) ->
``aipol`` (the agent) -> ``experiments`` (the paper's experiments, sweeps) -> ``reports``
(figures, results.md, videos); ``baselines`` holds SARSA(lambda), ``gym`` the gymnasium
environments (registered through gymnasium's plugin entry point), ``cli`` the ``aipol-mj``
command (also ``python -m aipol_mj``), ``catalog`` the names and facts of every task that it
reads without loading physics.

Importing the package has two effects, both here and nowhere else, and loads nothing heavy
(``import aipol_mj.ranking`` stays free of mujoco, dm_control and gymnasium):

- On a machine without a display, and with MUJOCO_GL unset, dm_control's renderer becomes
  EGL, chosen at the first render and not before (GLFW needs a display; EGL renders
  off-screen, through Mesa's software EGL on a CPU-only machine). Choosing it at import
  would load Mesa's LLVM into every process that never renders, and a later import of a
  library with its own LLVM (PyPI torch's triton) then crashes. MUJOCO_GL is left unset.
- It registers the gymnasium ids of ``aipol_mj.gym`` as soon as gymnasium is imported: at
  once if it already is, else when it is (an import hook that waits for gymnasium and then
  removes itself), so that ``gymnasium.make("aipol_mj:aipol_mj/MountainCar-v0")`` and
  ``gymnasium.make("aipol_mj/MountainCar-v0")`` after ``import aipol_mj`` both work without
  ``import aipol_mj`` itself loading gymnasium. (gymnasium 1.x has no plugin entry points.)
"""

import importlib.abc
import importlib.machinery
import importlib.metadata
import os
import sys


def _headless() -> bool:
    """No display and no backend chosen: the case where the first render picks EGL."""
    return "MUJOCO_GL" not in os.environ and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    )


def _egl_at_first_render(render) -> None:
    """Makes ``dm_control._render`` create an EGL context at its first use, importing the
    EGL backend (which loads libEGL, Mesa and its LLVM) only then."""

    def first_renderer(*args, **kwargs):
        from dm_control._render.pyopengl.egl_renderer import EGLContext

        render.Renderer = EGLContext
        return EGLContext(*args, **kwargs)

    render.Renderer = first_renderer
    render.BACKEND = "egl"
    render.USING_GPU = True


class _DeferGLOnDmControlImport(importlib.abc.MetaPathFinder):
    """Imports ``dm_control._render`` without letting it load a backend, then defers EGL."""

    def find_spec(self, name, path=None, target=None):
        if name != "dm_control._render":
            return None
        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or spec.loader is None or not _headless():
            return spec
        execute = spec.loader.exec_module

        def execute_without_backend(module) -> None:
            # dm_control reads MUJOCO_GL once, here: 'disable' loads no backend.
            os.environ["MUJOCO_GL"] = "disable"
            try:
                execute(module)
            finally:
                del os.environ["MUJOCO_GL"]
            _egl_at_first_render(module)

        spec.loader.exec_module = execute_without_backend
        return spec


if _headless():
    if "dm_control._render" in sys.modules:  # imported first: it chose GLFW, which would fail
        if sys.modules["dm_control._render"].BACKEND == "glfw":
            _egl_at_first_render(sys.modules["dm_control._render"])
    elif not any(isinstance(f, _DeferGLOnDmControlImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _DeferGLOnDmControlImport())

try:
    __version__ = importlib.metadata.version("aipol_mj")
except importlib.metadata.PackageNotFoundError:  # a source tree that is not installed
    __version__ = "0+unknown"


class _RegisterOnGymnasiumImport(importlib.abc.MetaPathFinder):
    """Finds gymnasium as usual, and registers aipol_mj's ids once it has been executed."""

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or spec.loader is None:
            return spec
        execute = spec.loader.exec_module

        def execute_and_register(module) -> None:
            execute(module)
            _register_gymnasium_ids()

        spec.loader.exec_module = execute_and_register
        return spec


def _register_gymnasium_ids() -> None:
    from aipol_mj import gym  # noqa: F401  (importing it registers the ids)


if "gymnasium" in sys.modules:
    _register_gymnasium_ids()
elif not any(isinstance(finder, _RegisterOnGymnasiumImport) for finder in sys.meta_path):
    sys.meta_path.insert(0, _RegisterOnGymnasiumImport())
