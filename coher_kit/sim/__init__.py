"""MuJoCo side of coher-kit: stage compiler, scene export, the Fetch-style goal environment.

Importing `coher_kit.sim.env` (or calling `register()`) registers the gymnasium id
`coher_kit/Stage-v0` (kwargs: curriculum=<path or Curriculum>, stage=<index>); `gymnasium.make(
"coher_kit.sim.env:coher_kit/Stage-v0")` imports it on the way. The package itself imports neither
gymnasium nor MuJoCo, so the command line (`coher-kit validate` above all) starts without them.
"""

from __future__ import annotations

import os

ENV_ID = "coher_kit/Stage-v0"

# Without a display, dm_control and gymnasium would try GLFW (and warn on every import); EGL
# renders headless here. An explicit MUJOCO_GL from the user always wins.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"


def register() -> None:
    """Register `ENV_ID` with gymnasium (once; later calls do nothing)."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="coher_kit.sim.env:StageEnv")
