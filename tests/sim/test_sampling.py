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


# --- the sampler's parts on hand-made inputs ------------------------------------------------------

from scipy.optimize import linprog  # noqa: E402

from coher_kit.curriculum.sampling import describe  # noqa: E402


def _lp_overlap(centre, half, yaw, p, r):
    """Reference: the largest slack s with a point inside both the yawed box's rectangle and the
    cube's square (half r), in xy (a linear program), and the z intervals' overlap."""
    c, s = math.cos(yaw), math.sin(yaw)
    u, v = np.array([c, s]), np.array([-s, c])
    a_ub = [np.r_[u, 1], np.r_[-u, 1], np.r_[v, 1], np.r_[-v, 1], [1, 0, 1], [-1, 0, 1], [0, 1, 1], [0, -1, 1]]
    b_ub = [u @ centre[:2] + half[0], -(u @ centre[:2]) + half[0], v @ centre[:2] + half[1], -(v @ centre[:2]) + half[1],
            p[0] + r, -p[0] + r, p[1] + r, -p[1] + r]
    res = linprog([0, 0, -1], A_ub=a_ub, b_ub=b_ub, bounds=[(None, None), (None, None), (None, 1.0)])
    return -res.fun, half[2] + r - abs(p[2] - centre[2])


def test_overlaps_agrees_with_a_linear_program_on_random_boxes():
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(400):
        centre = rng.uniform(-0.2, 0.2, 3)
        half = rng.uniform(0.005, 0.2, 3)
        yaw = rng.uniform(-math.pi, math.pi)
        h = rng.uniform(0.0, 0.05)
        p = centre + rng.uniform(-0.35, 0.35, 3)
        slack_xy, slack_z = _lp_overlap(centre, half, yaw, p, h + CONTACT_MARGIN_M)
        if min(abs(slack_xy), abs(slack_z)) < 1e-7:
            continue  # on the boundary to rounding: either answer is right
        boxes = Boxes(centre[None], half[None], np.array([math.cos(yaw)]), np.array([math.sin(yaw)]), ("b",))
        assert boxes.overlaps(p, h)[0] == (slack_xy > 0 and slack_z > 0), (centre, half, yaw, p, h)
        checked += 1
    assert checked > 380


def test_overlaps_is_true_if_any_box_is_touched_and_false_without_boxes():
    two = Boxes(np.array([[0.0, 0, 0], [1.0, 0, 0]]), np.full((2, 3), 0.1), np.ones(2), np.zeros(2), ("a", "b"))
    hits = two.overlaps(np.array([[0.0, 0, 0], [1.0, 0, 0], [0.5, 0, 0], [1.0, 0.5, 0]]), 0.01)
    assert hits.tolist() == [True, True, False, False]
    none = Boxes.of_stage(ResolvedStage(index=0, name="s", delta=0.9, obstacles=()))
    out = none.overlaps(np.zeros((3, 3)), 0.1)
    assert out.dtype == bool and out.tolist() == [False] * 3
    assert none.centre.shape == (0, 3) and none.cos.shape == (0,) and none.names == ()


def test_boxes_of_a_stage_are_moved_by_the_origin_and_halved():
    b = Boxes.of_stage(ResolvedStage(index=0, name="s", delta=0.9, obstacles=(
        Obstacle(name="w", size_m=(0.2, 0.02, 0.5), pos_m=(0.15, 0.05, 0.25), yaw_deg=30.0),)), origin=(0.4, 0.0, 0.0))
    np.testing.assert_allclose(b.centre, [[0.55, 0.05, 0.25]])
    np.testing.assert_allclose(b.half, [[0.1, 0.01, 0.25]])
    np.testing.assert_allclose([b.cos[0], b.sin[0]], [math.cos(math.pi / 6), math.sin(math.pi / 6)])


def test_describe_names_the_region_in_the_table_frame():
    assert describe(Region(x_m=(-0.15, 0.15), y_m=(0.15, 0.35)), "object.region") == \
        "object.region x=[-0.15, 0.15] y=[0.15, 0.35] (table frame)"
    assert describe(Region(x_m=(-0.1, 0.2), y_m=(0.0, 0.3), z_m=(0.05, 0.25)), "goal.region") == \
        "goal.region x=[-0.1, 0.2] y=[0, 0.3] z=[0.05, 0.25] (table frame)"


def _sampler(region, boxes=None, **kw):
    boxes = boxes or Boxes.of_stage(ResolvedStage(index=0, name="s", delta=0.9, obstacles=()))
    return PointSampler(region, 0.425, 0.025, boxes, dict(index=1, stage="s", what="goal", region="R"), **kw)


def test_draws_are_uniform_over_the_region_moved_by_the_origin():
    region = Region(x_m=(-0.2, 0.1), y_m=(0.15, 0.35), z_m=(0.05, 0.25))
    pts = _sampler(region, origin=(1.3, 0.75, 0.4))._draw(np.random.default_rng(0), 4000)
    for axis, (lo, hi), o in zip(range(3), (region.x_m, region.y_m, region.z_m), (1.3, 0.75, 0.4)):
        assert lo + o <= pts[:, axis].min() < lo + o + 0.01 and hi + o - 0.01 < pts[:, axis].max() <= hi + o
    # the same numbers as numpy's uniform draws in this order: x, y, then z
    rng = np.random.default_rng(1)
    want = np.stack([rng.uniform(1.1, 1.4, 5), rng.uniform(0.9, 1.1, 5), rng.uniform(0.45, 0.65, 5)], axis=1)
    np.testing.assert_allclose(_sampler(region, origin=(1.3, 0.75, 0.4))._draw(np.random.default_rng(1), 5), want)
    flat = _sampler(Region(x_m=(0.0, 0.1), y_m=(0.0, 0.1)))._draw(np.random.default_rng(2), 50)
    assert np.all(flat[:, 2] == 0.425)  # no z range: the resting height


def test_air_goals_are_lifted_by_their_height_law_and_the_rest_stay_on_the_table():
    s = _sampler(Region(x_m=(0.0, 0.1), y_m=(0.0, 0.1)), air_probability=0.5, air_height_m=(0.1, 0.45))
    z = s._draw(np.random.default_rng(3), 4000)[:, 2] - 0.425
    lifted = z > 0
    assert abs(lifted.mean() - 0.5) < 3 * math.sqrt(0.25 / 4000)
    assert np.all(z[~lifted] == 0.0) and z[lifted].min() >= 0.1 and z[lifted].max() <= 0.45
    assert abs(z[lifted].mean() - 0.275) < 0.01
    # without air goals no extra number is drawn: two draws are the generator's x, y, x, y
    rng = np.random.default_rng(4)
    want = [np.stack([rng.uniform(1.3, 1.4, 3), rng.uniform(0.75, 0.85, 3), np.full(3, 0.425)], axis=1)
            for _ in range(2)]
    flat, rng = _sampler(Region(x_m=(0.0, 0.1), y_m=(0.0, 0.1))), np.random.default_rng(4)
    for w in want:
        np.testing.assert_allclose(flat._draw(rng, 3), w, rtol=1e-15)


def _half_blocked():
    # a box over the region's left half (x < 0 in the table frame)
    return _boxes(size_m=(0.3, 0.4, 0.1), pos_m=(-0.15, 0.0))


def test_sample_takes_the_first_free_candidate_and_sample_many_the_free_ones_in_order():
    region = Region(x_m=(-0.2, 0.2), y_m=(-0.1, 0.1))
    free = _sampler(region)
    np.testing.assert_array_equal(free.sample(np.random.default_rng(5)), free._draw(np.random.default_rng(5), 1)[0])
    np.testing.assert_array_equal(free.sample_many(np.random.default_rng(5), 10),
                                  free._draw(np.random.default_rng(5), BATCH)[:10])
    s = _sampler(region, _half_blocked())
    cand = s._draw(np.random.default_rng(6), BATCH)
    ok = ~s.boxes.overlaps(cand, s.clearance_m)
    assert 1 < ok.sum() < BATCH  # some blocked, at least two free
    np.testing.assert_array_equal(s.sample(np.random.default_rng(6)), cand[np.flatnonzero(ok)[0]])
    # more than one batch: the free candidates of each batch of max(n, BATCH), in order, up to n
    rng, want = np.random.default_rng(7), []
    while len(want) < 100:
        c = s._draw(rng, 100)
        want.extend(c[~s.boxes.overlaps(c, s.clearance_m)])
    got = s.sample_many(np.random.default_rng(7), 100)
    np.testing.assert_array_equal(got, np.array(want[:100]))
    assert not s.boxes.overlaps(got, s.clearance_m).any()


def test_a_region_under_an_obstacle_fails_with_its_names_in_sample_and_sample_many():
    boxes = Boxes(np.array([[1.3, 0.75, 0.425], [1.3, 0.75, 0.425]]), np.array([[0.5, 0.5, 0.5]] * 2), np.ones(2),
                  np.zeros(2), ("wall_a", "wall_b"))
    s = _sampler(Region(x_m=(-0.1, 0.1), y_m=(-0.1, 0.1)), boxes)
    for call in (lambda: s.sample(np.random.default_rng(0)), lambda: s.sample_many(np.random.default_rng(0), 5)):
        with pytest.raises(SamplingError, match=r"^stage 1 's': could not place the goal in R clear of the obstacles "
                                                r"\(wall_a, wall_b\) after 4096 random tries"):
            call()


def test_blocked_uses_the_samplers_clearance():
    b = _boxes(size_m=(0.2, 0.2, 0.1), pos_m=(0.0, 0.0))  # x from 1.2 to 1.4 in the world
    near = [1.42, 0.75, 0.425]  # 2 cm from the face
    assert _sampler(Region(x_m=(0, 0.1), y_m=(0, 0.1)), b).blocked(near)  # a cube of half 2.5 cm touches
    small = dataclasses.replace(_sampler(Region(x_m=(0, 0.1), y_m=(0, 0.1)), b), clearance_m=0.01)
    assert not small.blocked(near) and small.blocked([1.30, 0.75, 0.425])


def test_stage_samplers_give_each_sampler_its_height_clearance_origin_and_message():
    pick = load_curriculum(CURRICULA / "panda_pick_and_place.yaml")
    stage = pick.resolved_stages()[1]
    boxes = Boxes.of_stage(stage, origin=(0.4, 0.0, 0.0))
    cube, goal = stage_samplers(pick, boxes, {"index": 1, "stage": stage.name}, rest_z_m=0.0251)
    assert cube.base_z_m == 0.0251 and goal.base_z_m == 0.0251  # the settled cube's height for both
    assert cube.clearance_m == goal.clearance_m == pick.object.half_size_m
    assert cube.origin == goal.origin == (0.4, 0.0, 0.0)  # the Panda's base frame
    assert (goal.air_probability, goal.air_height_m) == (0.5, (0.0, 0.45)) and cube.air_probability == 0.0
    assert cube.error_context == {"index": 1, "stage": stage.name, "what": "object",
                                  "region": describe(pick.object.region, "object.region")}
    assert goal.error_context == {"index": 1, "stage": stage.name, "what": "goal",
                                  "region": describe(pick.goal.region, "goal.region")}
    reach = load_curriculum(CURRICULA / "reach_wall.yaml")
    none, reach_goal = stage_samplers(reach, Boxes.of_stage(reach.resolved_stages()[0]), {"index": 0, "stage": "s"})
    assert none is None and reach_goal.clearance_m == 0.025
    assert reach_goal.base_z_m == pytest.approx(0.4 + 0.025)  # the Fetch table top plus the clearance


@pytest.mark.parametrize("yaw_deg", [20.0, 35.0, 60.0, 110.0, -50.0])
def test_a_cube_beside_a_yawed_box_corner_is_decided_by_the_world_axes(yaw_deg):
    # Just past the box's outermost corner along world x (or y), the box's own axes still overlap
    # the cube's square: only the world-axis test separates them (the random boxes rarely land there).
    a, b, h = 0.12, 0.03, 0.02
    r = h + CONTACT_MARGIN_M
    yaw = math.radians(yaw_deg)
    c, s = math.cos(yaw), math.sin(yaw)
    boxes = Boxes(np.zeros((1, 3)), np.array([[a, b, 0.1]]), np.array([c]), np.array([s]), ("b",))
    corners = np.array([[su * a * c - sv * b * s, su * a * s + sv * b * c] for su in (-1, 1) for sv in (-1, 1)])
    for axis in (0, 1):
        corner = corners[np.argmax(corners[:, axis])]
        for gap, touching in ((0.002, False), (-0.002, True)):
            p = np.zeros(3)
            p[:2] = corner
            p[axis] = corner[axis] + r + gap
            slack_xy, _ = _lp_overlap(np.zeros(3), np.array([a, b, 0.1]), yaw, p, r)
            assert (slack_xy > 0) == touching  # the reference agrees with the intent
            assert boxes.overlaps(p, h)[0] == touching, (axis, gap)
