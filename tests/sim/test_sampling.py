"""Overlap test of the sampler against yawed boxes, the bounded rejection loop, and one sampler
builder for the env and `validate`."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from coher_kit.curriculum.models import Obstacle, Region, ResolvedStage
from coher_kit.curriculum.loader import load_curriculum
from coher_kit.frames import FETCH_WORLD_FROM_TABLE_M
from coher_kit.sim.env import StageEnv
from coher_kit.sim.sampling import (
    BATCH, CONTACT_MARGIN_M, MAX_BATCHES, Boxes, PointSampler, SamplingError, stage_samplers,
)

CURRICULA = Path(__file__).resolve().parents[2] / "curricula"


def _boxes(**ob):
    return Boxes.of_stage(ResolvedStage(index=0, name="s", delta=0.9, obstacles=(Obstacle(name="b", **ob),)))


def test_yawed_box_uses_its_own_axes():
    # 0.2 x 0.02 wall turned 45 deg at the table centre (world (1.3, 0.75, 0.4) + half height)
    b = _boxes(size_m=(0.2, 0.02, 0.1), pos_m=(0.0, 0.0), yaw_deg=45.0)
    centre = np.array([1.30, 0.75, 0.425])
    h = 0.025
    along = np.array([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0])
    across = np.array([-along[1], along[0], 0.0])
    assert b.overlaps(centre + 0.09 * along, h)[0]  # on the wall's long axis
    # beside the wall: inside its axis-aligned bounding box, yet clear of the wall itself
    assert not b.overlaps(centre + (0.01 + h * math.sqrt(2) + 0.005) * across, h)[0]
    # a gap smaller than the contact margin counts as touching
    assert b.overlaps(centre + (0.01 + h * math.sqrt(2) + CONTACT_MARGIN_M / 2) * across, h)[0]


def test_height_decides_for_floating_boxes():
    b = _boxes(size_m=(0.2, 0.2, 0.1), pos_m=(0.0, 0.0, 0.3))  # a shelf 0.25..0.35 above the table
    assert not b.overlaps([1.3, 0.75, 0.425], 0.025)[0]
    assert b.overlaps([1.3, 0.75, 0.70], 0.025)[0]


def test_rejection_is_bounded():
    b = _boxes(size_m=(0.4, 0.4, 0.1), pos_m=(0.0, 0.0))
    sampler = PointSampler(Region(x_m=(-0.1, 0.1), y_m=(-0.1, 0.1)), 0.425, 0.025, b,
                           dict(index=2, stage="walled", what="goal", region="goal.region x=[-0.1, 0.1]"))
    with pytest.raises(SamplingError, match=f"stage 2 'walled': could not place the goal .* after {MAX_BATCHES * BATCH} random tries"):
        sampler.sample(np.random.default_rng(0))


@pytest.mark.parametrize("name", ["push", "pick_and_place", "reach_wall"])
def test_validate_probes_the_samplers_the_env_draws_from(name):
    # validate runs stage_samplers without a simulation (nominal resting height); the env builds
    # them after settling the cube. Everything but the resting height must be the same.
    cur = load_curriculum(CURRICULA / f"{name}.yaml")
    env = StageEnv(cur)
    nominal = FETCH_WORLD_FROM_TABLE_M[2] + (cur.object.half_size_m if cur.object else 0.0)
    for i, stage in enumerate(cur.resolved_stages()):
        sim = env._sims[i]
        cube, goal = stage_samplers(cur, Boxes.of_stage(stage), {"index": i, "stage": stage.name})
        for probed, drawn in ((cube, sim.object_sampler), (goal, sim.goal_sampler)):
            assert (probed is None) == (drawn is None)
            if probed is None:
                continue
            if cur.task != "reach":
                assert probed.base_z_m == nominal
                assert abs(drawn.base_z_m - nominal) < 1e-3  # the env's settled cube is within 1 mm of it
            for field in dataclasses.fields(PointSampler):
                a, b = getattr(probed, field.name), getattr(drawn, field.name)
                if field.name == "boxes":
                    assert a.names == b.names
                    assert all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("centre", "half", "cos", "sin"))
                elif field.name != "base_z_m" or cur.task == "reach":
                    assert a == b, field.name
