import os

# Offscreen MuJoCo rendering on headless machines (must be set before mujoco is imported).
os.environ.setdefault("MUJOCO_GL", "egl")
