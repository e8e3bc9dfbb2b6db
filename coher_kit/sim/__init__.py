"""MuJoCo side of coher-kit: stage compiler, scene export, the Fetch-style goal environment.

Importing this package registers the gymnasium id `coher_kit/Stage-v0`
(kwargs: curriculum=<path or Curriculum>, stage=<index>); the heavy modules load on first use.
"""

from __future__ import annotations

import os

ENV_ID = "coher_kit/Stage-v0"

# Without a display, dm_control and gymnasium would try GLFW (and warn on every import); EGL
# renders headless here. An explicit MUJOCO_GL from the user always wins.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"


def _register() -> None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="coher_kit.sim.env:StageEnv")


_register()
