"""Shared fixtures of the Franka export tests: the shipped pick-and-place curriculum and its export."""

from __future__ import annotations

from pathlib import Path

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
