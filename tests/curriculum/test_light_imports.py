"""`coher-kit validate` starts without the simulator and learning stacks: its code path (the command
line with every command registered, loading, schema and geometry checks, the sampler probe)
imports none of mujoco, gymnasium, dm_control or torch."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
HEAVY = ("mujoco", "gymnasium", "dm_control", "torch")

PROBE = """
import json, sys
from coher_kit.cli import main
try:
    main(["validate", *sys.argv[1:]])
except SystemExit as e:
    code = e.code
print(json.dumps({"code": code, "heavy": [m for m in %r if m in sys.modules]}))
""" % (HEAVY,)


def _validate_in_a_fresh_interpreter(*files: str) -> dict:
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    done = subprocess.run([sys.executable, "-c", PROBE, *files], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=120)
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_validate_imports_no_simulator_or_learner():
    files = sorted(str(p) for p in (REPO / "curricula").glob("*.yaml"))  # the Panda ones too
    result = _validate_in_a_fresh_interpreter(*files)
    assert result["code"] == 0
    assert result["heavy"] == []


def test_the_probe_sees_a_heavy_import():
    # the same probe after importing the env: it must report gymnasium and mujoco, or the test above
    # could pass with a probe that never looks
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    code = PROBE.replace("from coher_kit.cli import main", "import coher_kit.sim.env\nfrom coher_kit.cli import main")
    done = subprocess.run([sys.executable, "-c", code, str(REPO / "curricula" / "reach_wall.yaml")], cwd=REPO,
                          env=env, capture_output=True, text=True, timeout=120)
    heavy = json.loads(done.stdout.strip().splitlines()[-1])["heavy"]
    assert {"gymnasium", "mujoco"} <= set(heavy)
