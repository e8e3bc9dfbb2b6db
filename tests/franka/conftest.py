"""Shared fixtures of the Franka export tests: the shipped pick-and-place curriculum and its export."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coher_kit.curriculum.loader import load_curriculum
from coher_kit.franka.export import export_franka
from coher_kit.franka.mounting import DEFAULT_MOUNTING

ROOT = Path(__file__).resolve().parents[2]
PICK_AND_PLACE = ROOT / "curricula" / "pick_and_place.yaml"


@pytest.fixture(scope="session")
def pick_and_place():
    return load_curriculum(PICK_AND_PLACE)


@pytest.fixture(scope="session")
def stage4_export(tmp_path_factory):
    """Every artefact of the paper's pick-and-place stage 4 (index 3) with the authors' mounting."""
    out = tmp_path_factory.mktemp("stage4")
    return export_franka(PICK_AND_PLACE, 3, out, DEFAULT_MOUNTING), out  # paper stage 4, index 3


class ScriptedPick:
    """Fetch-frame pick and place from the observation: above the cube, down, close, to the goal
    (a policy whose success is known; `reset` starts an episode, as `rehearse` calls it)."""

    def __init__(self):
        self.reset()

    def reset(self):
        self.closing = 0

    def act(self, obs) -> np.ndarray:
        grip, cube, goal = obs["observation"][:3], obs["observation"][3:6], obs["desired_goal"]
        rel = cube - grip
        if self.closing == 0 and np.linalg.norm(rel[:2]) > 0.01:
            target, g = cube + (0, 0, 0.05), 1.0
        elif self.closing == 0 and abs(rel[2]) > 0.008:
            target, g = cube, 1.0
        else:
            self.closing += 1
            target, g = (goal if self.closing > 3 else grip), -1.0
        return np.array([*np.clip((target - grip) * 10, -1, 1), g])

    __call__ = act
