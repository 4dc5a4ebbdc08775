"""aipol_mj: Anti Imitation-based Policy Learning on a MuJoCo suite.

``aipol_mj.suite`` holds the environments (dm_control style), ``aipol_mj.model`` their exact
transition model; importing the package registers the gymnasium ids of ``aipol_mj.gym``.
"""

import os

# A machine without a display has no GLFW context; EGL renders off-screen there (Mesa's
# software EGL on a CPU-only machine). dm_control reads this when it is first imported.
_HAS_DISPLAY = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
if "MUJOCO_GL" not in os.environ and not _HAS_DISPLAY:
    os.environ["MUJOCO_GL"] = "egl"

from aipol_mj import gym as _gym  # noqa: E402

_gym.register_all()

__version__ = "0.1.0"
