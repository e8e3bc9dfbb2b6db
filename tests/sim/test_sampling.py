"""Overlap test of the sampler against yawed boxes, and the bounded rejection loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coher_kit.curriculum.models import Obstacle, Region, ResolvedStage
from coher_kit.sim.sampling import BATCH, CONTACT_MARGIN_M, MAX_BATCHES, Boxes, PointSampler, SamplingError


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
