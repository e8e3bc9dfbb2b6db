"""Geometry checks with hand-computed answers: rotated boxes, margins, the gripper's keep-out."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from coher_kit.curriculum.checks import (EPS, _footprint_in_keep_out, _in_keep_out, _point_box_distance,
                                         _segment_distance, check_curriculum, covered_fraction, free_fraction,
                                         gripper_start_below_table)
from coher_kit.curriculum.models import Curriculum, Obstacle, Region
from coher_kit.curriculum.sampling import CONTACT_MARGIN_M, REACH_GOAL_CLEARANCE_M
from coher_kit.robots import FETCH_REACH_M, FETCH_SHOULDER_TABLE_M, Workspace

C = S = math.sqrt(0.5)  # cos and sin of 45 degrees
GRIP = (0.0, 0.0, 0.1)


def _push(obstacles):
    return _made(obstacles=obstacles)


def _wall_at(along: float, beside: float) -> dict:
    """A 0.30 x 0.02 x 0.20 m wall at 45 degrees placed so that the gripper start lies `along` metres
    along its long axis from its centre and `beside` metres off that axis."""
    cx = GRIP[0] - along * C + beside * S
    cy = GRIP[1] - along * S - beside * C
    return {"name": "wall", "size_m": [0.30, 0.02, 0.20], "pos_m": [cx, cy], "yaw_deg": 45.0}


def _overlaps(cur) -> list[str]:
    return [m for _, m, sev in check_curriculum(cur) if "overlaps the gripper start" in m and sev == "error"]


def test_a_gripper_start_on_the_axis_of_a_45_degree_wall_touches_it():
    wall = _wall_at(0.05, 0.0)
    assert _point_box_distance(Obstacle(**wall), GRIP) == pytest.approx(0.0, abs=1e-12)
    assert _overlaps(_push([wall])) == ["'wall' overlaps the gripper start [0.0, 0.0, 0.1] (keep 0.05 m clear)"]


def test_a_gripper_start_beside_a_45_degree_wall_is_its_distance_from_the_face():
    # 8 cm off the axis, the face is 1 cm from the axis: 7 cm away, outside the 5 cm keep-out
    wall = _wall_at(0.05, 0.08)
    assert _point_box_distance(Obstacle(**wall), GRIP) == pytest.approx(0.07)
    assert _overlaps(_push([wall])) == []
    # past the wall's end (0.15 m along): 3 cm beyond the end face and 4 cm off the axis: 5 cm
    end = _wall_at(0.18, 0.05)
    assert _point_box_distance(Obstacle(**end), GRIP) == pytest.approx(math.hypot(0.03, 0.04))


def test_free_fraction_is_decided_by_the_margin():
    # a 10 cm box at the origin; the region's points are 5 to 7 cm from its +x face
    box = Obstacle(name="b", size_m=(0.1, 0.1, 0.1), pos_m=(0.0, 0.0))
    region = Region(x_m=(0.10, 0.12), y_m=(-0.01, 0.01))
    assert free_fraction([box], region, margin_m=0.04, height_m=0.05) == 1.0
    assert free_fraction([box], region, margin_m=0.08, height_m=0.05) == 0.0
    # margin 0.06: the points closer than 6 cm (x < 0.11) are blocked, x = 0.11 and beyond are free
    assert free_fraction([box], region, margin_m=0.06, height_m=0.05) == pytest.approx(24 / 48)


def test_free_fraction_turns_with_the_box():
    # the same box turned 45 degrees: its corner reaches sqrt(2) x 5 cm = 7.07 cm along +x
    box = Obstacle(name="b", size_m=(0.1, 0.1, 0.1), pos_m=(0.0, 0.0), yaw_deg=45.0)
    region = Region(x_m=(0.065, 0.069), y_m=(-0.001, 0.001))
    assert free_fraction([box], region, margin_m=0.0, height_m=0.05) == 0.0
    assert free_fraction([box.model_copy(update={"yaw_deg": 0.0})], region, margin_m=0.0, height_m=0.05) == 1.0
    # a box standing on its own level: it blocks only cubes resting below its bottom
    high = Obstacle(name="h", size_m=(0.1, 0.1, 0.1), pos_m=(0.0, 0.0, 0.1))
    near = Region(x_m=(-0.01, 0.01), y_m=(-0.01, 0.01))
    assert free_fraction([high], near, margin_m=0.0, height_m=0.05) == 1.0
    assert free_fraction([high], near, margin_m=0.0, height_m=0.06) == 0.0


# --- the keep-out geometry on hand-made inputs -----------------------------------------------------


KEEP_OUT = Workspace("test", (0.0, 0.0, 0.0), 1.0, (0.5, -0.2), 0.1)
NO_KEEP_OUT = Workspace("test", (0.0, 0.0, 0.0), 1.0)


@pytest.mark.parametrize("p, a, b, want", [
    ((0.0, 1.0), (-1.0, 0.0), (1.0, 0.0), 1.0),  # foot of the perpendicular inside the segment
    ((0.5, -2.0), (-1.0, 0.0), (1.0, 0.0), 2.0),
    ((3.0, 4.0), (-1.0, 0.0), (0.0, 0.0), 5.0),  # beyond b: the distance to b
    ((-4.0, 3.0), (0.0, 0.0), (2.0, 0.0), 5.0),  # before a: the distance to a
    ((1.0, 2.0), (1.0, 0.0), (1.0, 0.0), 2.0),  # a degenerate segment is its point
    ((2.0, 2.0), (0.0, 0.0), (4.0, 4.0), 0.0),  # on it
    ((0.0, 2.0), (0.0, 0.0), (2.0, 2.0), math.sqrt(2.0)),  # a diagonal one
])
def test_segment_distance_by_hand(p, a, b, want):
    assert _segment_distance(np.array(p), np.array(a), np.array(b)) == pytest.approx(want, abs=1e-12)


def _rect(x0, x1, y0, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])  # counter-clockwise


def test_a_footprint_is_in_the_keep_out_when_it_covers_the_axis_or_an_edge_comes_near():
    assert _footprint_in_keep_out(KEEP_OUT, _rect(0.0, 1.0, -1.0, 1.0))  # covers the axis, every edge far from it
    assert _footprint_in_keep_out(KEEP_OUT, _rect(0.55, 0.8, -0.5, 0.5))  # an edge 5 cm from the axis
    assert not _footprint_in_keep_out(KEEP_OUT, _rect(0.65, 0.8, -0.5, 0.5))  # 15 cm
    assert _footprint_in_keep_out(KEEP_OUT, _rect(0.3, 0.45, -0.25, -0.15))  # its right edge 5 cm beside the axis
    assert not _footprint_in_keep_out(KEEP_OUT, _rect(0.0, 0.2, 0.0, 0.1) + [0.4, 0.0])  # 20 cm to the side of it
    # a corner 8 cm away diagonally (each axis 5.66 cm), and one 12 cm away
    d = 0.08 / math.sqrt(2)
    assert _footprint_in_keep_out(KEEP_OUT, _rect(0.5 + d, 0.9, -0.2 + d, 0.2))
    d = 0.12 / math.sqrt(2)
    assert not _footprint_in_keep_out(KEEP_OUT, _rect(0.5 + d, 0.9, -0.2 + d, 0.2))
    # a yawed square around the axis, counter-clockwise: inside by the edge test alone
    yaw = math.radians(30)
    rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    assert _footprint_in_keep_out(KEEP_OUT, _rect(-0.3, 0.3, -0.3, 0.3) @ rot.T + [0.5, -0.2])
    assert not _footprint_in_keep_out(NO_KEEP_OUT, _rect(0.0, 1.0, -1.0, 1.0))


def test_points_in_the_keep_out_cylinder():
    assert _in_keep_out(KEEP_OUT, np.array([[0.0, 0.0, 0.0], [0.55, -0.2, 0.3]]))  # the second: 5 cm from the axis
    assert not _in_keep_out(KEEP_OUT, np.array([[0.65, -0.2, 0.0], [0.5, -0.05, 0.0]]))  # 15 cm each
    assert not _in_keep_out(KEEP_OUT, np.array([[0.6, -0.2, 0.0]]))  # on the radius: not inside
    assert not _in_keep_out(NO_KEEP_OUT, np.array([[0.5, -0.2, 0.0]]))


def test_a_gripper_start_below_the_table_is_a_note_to_fetchs_depth_then_a_warning():
    from coher_kit.curriculum.checks import (FETCH_START_DEPTH_M, START_DEPTH_TOL_M, gripper_start_below_table)

    assert gripper_start_below_table(0.01) is None and gripper_start_below_table(-0.0005) is None
    assert gripper_start_below_table(-START_DEPTH_TOL_M) is None  # within the tolerance
    assert gripper_start_below_table(-0.02) == ("note", "the gripper start is 20.0 mm below the table top, as in "
                                                "Fetch's push set-up: a mocap target that the table stops (the simulated "
                                                "gripper settles on the table top); start the real gripper above the table")
    assert gripper_start_below_table(-0.0455)[0] == "note"
    assert gripper_start_below_table(-(FETCH_START_DEPTH_M + START_DEPTH_TOL_M))[0] == "note"  # the edge is a note
    assert gripper_start_below_table(-0.0625) == ("warning", "the gripper start is 62.5 mm below the table top, deeper "
                                                  "than Fetch's push set-up (45 mm): the table stops the gripper short of it")


def _push_regions(obj_x, goal_x, task="push"):
    return Curriculum.model_validate({
        "name": "t", "task": task, "episode_steps": 10,
        "object": {"region": {"x_m": list(obj_x), "y_m": [0.2, 0.3]}},
        "goal": {"region": {"x_m": list(goal_x), "y_m": [-0.3, -0.2]}},
        "gripper": {"start_m": list(GRIP)},
        "stages": [{"name": "s0", "delta": 0.5}],
    })


def _edge(cur):
    return [(p, m, sev) for p, m, sev in check_curriculum(cur) if "table edge" in m]


def test_regions_beyond_the_table_edge():
    # the default table is 0.5 x 0.7 m: x within +-0.25; the cube's half edge is 0.025
    assert _edge(_push_regions((-0.2, 0.2), (-0.2, 0.2))) == []
    assert _edge(_push_regions((-0.2, 0.3), (-0.2, 0.2))) == [
        ("object.region", "extends 0.050 m beyond the table edge", "error")]
    assert _edge(_push_regions((-0.2, 0.24), (-0.2, 0.2))) == [
        ("object.region", "a cube sampled at its edge hangs over the table edge", "warning")]
    assert _edge(_push_regions((-0.2, 0.2), (-0.27, 0.2))) == [
        ("goal.region", "extends 0.020 m beyond the table edge", "error")]


def _panda_open_table(**changes):
    import yaml

    d = yaml.safe_load((Path(__file__).resolve().parents[2] / "curricula" / "panda_pick_and_place.yaml").read_text())
    d["stages"] = d["stages"][:1]
    for key, value in changes.items():
        node = d
        *path, last = key.split(".")
        for k in path:
            node = node[k]
        node[last] = value
    return Curriculum.model_validate(d)


def test_lifted_goals_beyond_the_panda_reach_are_measured_from_its_shoulder():
    assert [c for c in check_curriculum(_panda_open_table()) if "reach" in c[1]] == []
    far = [c for c in check_curriculum(_panda_open_table(**{"goal.air_height_m": [0.0, 0.9]})) if "reach" in c[1]]
    # the farthest corner: x 0.2, y -0.35, lifted 0.9 above the resting 0.025; the shoulder at
    # (-0.40, 0, 0.333) in the table frame
    d = math.dist((0.2, -0.35, 0.025 + 0.9), (-0.40, 0.0, 0.333))
    assert far == [("goal.region", f"parts are {d:.3f} m from the Panda shoulder, beyond its 0.855 m reach", "warning")]
    assert f"{d:.3f}" == "0.913"
    # without air goals the same height law lifts nothing
    assert [c for c in check_curriculum(_panda_open_table(**{"goal.air_height_m": [0.0, 0.9],
                                                             "goal.air_probability": 0.0})) if "reach" in c[1]] == []


def test_a_region_near_the_panda_base_axis_is_a_warning():
    # the base axis is at (-0.40, 0) in the table frame: the region's corner (-0.3, 0) is 0.1 m from it
    cur = _panda_open_table(**{"table.size_m": [1.0, 0.7, 0.4], "object.region.x_m": [-0.3, 0.0],
                               "object.region.y_m": [0.0, 0.1]})
    assert ("object.region", "reaches within 0.15 m of the Panda base axis, where the arm itself stands",
            "warning") in check_curriculum(cur)
    clear = _panda_open_table(**{"table.size_m": [1.0, 0.7, 0.4], "object.region.x_m": [-0.2, 0.0],
                                 "object.region.y_m": [0.0, 0.1]})  # 0.2 m
    assert not [c for c in check_curriculum(clear) if "base axis" in c[1]]


def test_a_deep_gripper_start_is_a_warning_and_a_shallow_one_is_not():
    deep = [c for c in check_curriculum(_push_start(-0.0625)) if c[0] == "gripper.start_m"]
    assert deep == [("gripper.start_m", "the gripper start is 62.5 mm below the table top, deeper than Fetch's push "
                     "set-up (45 mm): the table stops the gripper short of it", "warning")]
    assert not [c for c in check_curriculum(_push_start(-0.02)) if c[0] == "gripper.start_m" and c[2] == "warning"]


def _push_start(z):
    cur = _push([])
    return cur.model_copy(update={"gripper": cur.gripper.model_copy(update={"start_m": (0.0, 0.0, z)})})


def test_task_settings_that_do_not_fit():
    reach = Curriculum.model_validate({
        "name": "t", "task": "reach", "episode_steps": 10,
        "goal": {"region": {"x_m": [-0.1, 0.1], "y_m": [-0.1, 0.1]}},
        "gripper": {"start_m": [0.0, 0.0, 0.1]}, "stages": [{"name": "s0", "delta": 0.5}]})
    assert ("goal.region", "a reach task needs z_m (goal height above the table)", "error") in check_curriculum(reach)
    with_z = reach.model_copy(update={"goal": reach.goal.model_copy(update={"region": Region(
        x_m=(-0.1, 0.1), y_m=(-0.1, 0.1), z_m=(0.1, 0.2))})})
    assert not [c for c in check_curriculum(with_z) if "needs z_m" in c[1]]
    air = ("goal.air_probability", "push keeps the gripper closed; goals in the air cannot be reached", "warning")
    push = _push([])
    assert air not in check_curriculum(push)
    lifted = push.model_copy(update={"goal": push.goal.model_copy(update={"air_probability": 0.3})})
    assert air in check_curriculum(lifted)
    assert not [c for c in check_curriculum(_panda_open_table()) if c[0] == "goal.air_probability"]


def _box_at(name, size, pos):
    return {"name": name, "size_m": list(size), "pos_m": list(pos)}


def test_obstacle_placement_errors_by_message():
    sunk = check_curriculum(_push([_box_at("b", (0.1, 0.1, 0.1), (0.0, -0.1, 0.02))]))
    assert sunk == [("stages[0].obstacles[0].pos_m", "bottom of 'b' is 0.030 m below the table top", "error")]
    whole = check_curriculum(_push([_box_at("big", (0.46, 0.14, 0.1), (0.0, 0.25))]))
    assert whole == [("stages[0].obstacles[0]", "'big' covers the whole object region", "error"),
                     ("stages[0]", "obstacles leave no free place in the object region", "error")]
    halves = check_curriculum(_push([_box_at("l", (0.24, 0.14, 0.1), (-0.11, 0.25)),
                                     _box_at("r", (0.24, 0.14, 0.1), (0.11, 0.25))]))
    assert halves == [("stages[0].obstacles[0]", "'l' covers 52% of the object region", "warning"),
                      ("stages[0].obstacles[1]", "'r' covers 52% of the object region", "warning"),
                      ("stages[0]", "obstacles leave no free place in the object region", "error")]
    at_base = _panda_open_table(**{"table.size_m": [1.0, 0.7, 0.4], "stages": [
        {"name": "s0", "delta": 0.7, "obstacles": [_box_at("b", (0.1, 0.1, 0.1), (-0.35, 0.0))]}]})
    assert ("stages[0].obstacles[0]", "'b' stands within 0.15 m of the Panda base axis, where the arm itself stands",
            "error") in check_curriculum(at_base)


# --- each side of every threshold, and the branches a one-region curriculum never takes -----------


UNIT = Region(x_m=(0.0, 1.0), y_m=(0.0, 1.0))
EXACT = Workspace("test", (0.0, 0.0, 0.0), 1.0, (0.0, 0.0), 0.5)  # axis at the origin: distances are exact


def _made(task="push", obstacles=(), changes=None):
    """A one-stage curriculum with _push's regions and gripper start (reach: goals 0.05 to 0.25 m
    above x [-0.1, 0.1], y [0.15, 0.25]), with the dotted keys of `changes` set."""
    d = {"name": "t", "task": task, "episode_steps": 10,
         "object": {"region": {"x_m": [-0.2, 0.2], "y_m": [0.2, 0.3]}},
         "goal": {"region": {"x_m": [-0.2, 0.2], "y_m": [-0.3, -0.2]}},
         "gripper": {"start_m": list(GRIP)},
         "stages": [{"name": "s0", "delta": 0.5, "obstacles": list(obstacles)}]}
    if task == "reach":
        del d["object"]
        d["goal"]["region"] = {"x_m": [-0.1, 0.1], "y_m": [0.15, 0.25], "z_m": [0.05, 0.25]}
    for key, value in (changes or {}).items():
        node = d
        *path, last = key.split(".")
        for k in path:
            node = node.setdefault(k, {})
        node[last] = value
    return Curriculum.model_validate(d)


def _at(cur, path):
    return [c for c in check_curriculum(cur) if c[0] == path]


def _covers(cur):
    return [(p, m, sev) for p, m, sev in check_curriculum(cur) if "covers" in m]


def _push_start_at(start):
    cur = _push([])
    return cur.model_copy(update={"gripper": cur.gripper.model_copy(update={"start_m": tuple(start)})})


def test_a_region_without_area_has_no_covered_fraction():
    """A line region is 0 % covered, under a box or not: the grid test reports that it has no free place."""
    line = Region(x_m=(0.1, 0.1), y_m=(0.0, 0.2))
    assert covered_fraction(Obstacle(name="b", size_m=(1.0, 1.0, 0.1), pos_m=(0.0, 0.0)), line) == 0.0
    assert covered_fraction(Obstacle(name="a", size_m=(0.1, 0.1, 0.1), pos_m=(3.0, 3.0)), line) == 0.0
    cur = _made(changes={"object.region.x_m": [0.1, 0.1]}, obstacles=[_box_at("b", (0.1, 0.2, 0.1), (0.1, 0.25))])
    assert _at(cur, "stages[0].obstacles[0]") == []
    assert _at(cur, "stages[0]") == [("stages[0]", "obstacles leave no free place in the object region", "error")]


def test_a_corner_clipped_off_by_the_region_is_a_triangle():
    """A 0.2 m square turned 45 degrees, centred 5 cm beyond the region's +x edge, pokes its corner
    0.1 * sqrt(2) - 0.05 m into the region: a right triangle of that height and twice that base."""
    corner = Obstacle(name="c", size_m=(0.2, 0.2, 0.1), pos_m=(1.05, 0.5), yaw_deg=45.0)
    poke = 0.1 * math.sqrt(2) - 0.05
    assert covered_fraction(corner, UNIT) == pytest.approx(poke**2, rel=1e-12)


def test_a_face_lying_on_the_regions_far_edge_covers_its_share():
    """Faces exactly on the region's +x and +y edges (the clip's upper bounds) cover a half, a quarter."""
    right = Obstacle(name="r", size_m=(0.5, 2.0, 0.1), pos_m=(0.75, 0.5))
    assert covered_fraction(right, UNIT) == 0.5
    top_right = Obstacle(name="t", size_m=(0.5, 0.5, 0.1), pos_m=(0.75, 0.75))
    assert covered_fraction(top_right, UNIT) == 0.25


def test_the_covered_fraction_is_capped_at_one():
    """The clipped region's area can round above the region's own (here by 2e-16): the fraction is 1.0."""
    region = Region(x_m=(-0.283, 0.03), y_m=(0.023, 0.152))
    assert covered_fraction(Obstacle(name="b", size_m=(1.0, 1.0, 0.1), pos_m=(0.0, 0.0)), region) == 1.0


def test_free_fraction_counts_48_grid_points_per_axis_ends_included():
    """A box's +x face at 0.05 and a margin of 0.0605 block the points with x < 0.1105; a 47 mm region has
    its 48 grid points 1 mm apart, so its first 11 columns (0.100 to 0.110) are blocked; the same along y."""
    box = Obstacle(name="b", size_m=(0.1, 0.1, 0.1), pos_m=(0.0, 0.0))
    along_x = Region(x_m=(0.10, 0.147), y_m=(-0.01, 0.01))
    assert free_fraction([box], along_x, margin_m=0.0605, height_m=0.05) == pytest.approx(37 / 48)
    along_y = Region(x_m=(-0.01, 0.01), y_m=(0.10, 0.147))
    assert free_fraction([box], along_y, margin_m=0.0605, height_m=0.05) == pytest.approx(37 / 48)


def test_free_fraction_a_point_exactly_at_the_margin_is_free():
    """A point exactly the margin from a face keeps the margin: half size 0.125 + margin 0.125 = 0.25, where
    the region's first column (then row) lies; a hair closer, that column is blocked."""
    box = Obstacle(name="b", size_m=(0.25, 0.25, 0.1), pos_m=(0.0, 0.0))
    assert free_fraction([box], Region(x_m=(0.25, 0.5), y_m=(-0.1, 0.1)), margin_m=0.125, height_m=0.05) == 1.0
    assert free_fraction([box], Region(x_m=(-0.1, 0.1), y_m=(0.25, 0.5)), margin_m=0.125, height_m=0.05) == 1.0
    assert free_fraction([box], Region(x_m=(0.2499, 0.5), y_m=(-0.1, 0.1)), margin_m=0.125,
                         height_m=0.05) == pytest.approx(47 / 48)


def test_free_fraction_checks_the_obstacles_after_one_above_the_cube():
    """An obstacle above the cube is skipped, not the ones listed after it."""
    high = Obstacle(name="h", size_m=(1.0, 1.0, 0.1), pos_m=(0.0, 0.0, 0.5))
    low = Obstacle(name="l", size_m=(1.0, 1.0, 0.1), pos_m=(0.0, 0.0))
    region = Region(x_m=(-0.1, 0.1), y_m=(-0.1, 0.1))
    assert free_fraction([high, low], region, margin_m=0.025, height_m=0.05) == 0.0


def test_reach_goals_are_measured_from_the_shoulder_at_their_heights():
    """Goals up to 1.2 m above the table: the far top corner (0.1, 0.25, 1.2) is beyond the Fetch's reach
    (at the table's height it would be 0.73 m from the shoulder)."""
    cur = _made("reach", changes={"goal.region.z_m": [0.05, 1.2]})
    d = math.dist((0.1, 0.25, 1.2), FETCH_SHOULDER_TABLE_M)
    assert f"{d:.3f}" == "1.018"
    assert _at(cur, "goal.region") == [
        ("goal.region", f"parts are {d:.3f} m from the Fetch shoulder, beyond its 0.998 m reach", "warning")]


def test_regions_beyond_the_table_edge_along_y():
    """The table is 0.7 m deep (y within +-0.35): a region whose low end is below -0.35 is beyond it."""
    assert _edge(_made(changes={"object.region.y_m": [-0.37, -0.3]})) == [
        ("object.region", "extends 0.020 m beyond the table edge", "error")]
    assert _edge(_made(changes={"goal.region.y_m": [-0.38, -0.2]})) == [
        ("goal.region", "extends 0.030 m beyond the table edge", "error")]
    assert _edge(_made(changes={"object.region.y_m": [-0.34, -0.3]})) == [
        ("object.region", "a cube sampled at its edge hangs over the table edge", "warning")]


def test_a_region_or_a_footprint_touching_the_table_edge_is_on_it():
    """Regions out to the edge (for the cube, its half edge inside it) and a box whose corner is on the
    table's corner are on the table."""
    assert _edge(_made(changes={"goal.region.x_m": [-0.25, 0.25], "goal.region.y_m": [-0.35, -0.2]})) == []
    assert _edge(_made(changes={"object.region.x_m": [-0.225, 0.225], "object.region.y_m": [0.2, 0.325]})) == []
    assert _edge(_made(obstacles=[_box_at("b", (0.1, 0.1, 0.1), (0.2, -0.3))])) == []


def test_reach_goals_may_lie_beyond_the_table_edge():
    """Reach goals are in the air: a goal region past the table edge is no error."""
    assert _edge(_made("reach", changes={"goal.region.x_m": [0.2, 0.4]})) == []


def test_the_tolerances_at_the_table_edge_and_top_are_eps_inclusive():
    """A region or a footprint EPS (1e-9 m) beyond the table edge, or a bottom EPS below the table top, is on
    the table; 2 EPS is not. A difference of exactly EPS is a double only near zero (0.25 + EPS is none),
    so the edges are shown on a table 2**-30 m wide and with a cube 2**-31 m narrower than the table."""
    half = 2.0**-31
    at, past = half + EPS, half + 2 * EPS
    assert at - half == EPS and past - half == 2 * EPS
    tiny = {"table.size_m": [2 * half, 0.7, 0.4], "goal.region.x_m": [0.0, 0.0]}
    hangs = ("object.region", "a cube sampled at its edge hangs over the table edge", "warning")
    assert _edge(_made(changes={**tiny, "object.region.x_m": [0.0, at]})) == [hangs]
    assert _edge(_made(changes={**tiny, "object.region.x_m": [0.0, past]})) == [
        ("object.region", "extends 0.000 m beyond the table edge", "error")]
    on = _made(obstacles=[_box_at("b", (2 * at, 0.1, 0.1), (0.0, 0.0))],
               changes={**tiny, "goal.region.x_m": [0.0, at]})
    assert [c for c in _edge(on) if c[0] != "object.region"] == []
    off = _made(obstacles=[_box_at("b", (2 * past, 0.1, 0.1), (0.0, 0.0))],
                changes={**tiny, "goal.region.x_m": [0.0, past]})
    assert [c for c in _edge(off) if c[0] != "object.region"] == [
        ("goal.region", "extends 0.000 m beyond the table edge", "error"),
        ("stages[0].obstacles[0]", "footprint of 'b' extends 0.000 m beyond the table edge", "error")]
    # the cube's edge warning: the table's half width 0.25 m, the cube's half edge 0.25 - 2**-31 m
    big_cube = {"object.half_size_m": 0.25 - half, "object.region.y_m": [0.0, 0.0]}
    assert _edge(_made(changes={**big_cube, "object.region.x_m": [0.0, at]})) == []
    assert _edge(_made(changes={**big_cube, "object.region.x_m": [0.0, past]})) == [hangs]
    # a sheet centred on the table-top plane, 2 EPS thick (its bottom at -EPS), then 4 EPS thick
    sheet = [_box_at("s", (0.1, 0.1, 2 * EPS), (0.0, -0.1, 0.0))]
    assert [c for c in check_curriculum(_push(sheet)) if "below the table top" in c[1]] == []
    thicker = [_box_at("s", (0.1, 0.1, 4 * EPS), (0.0, -0.1, 0.0))]
    assert [c for c in check_curriculum(_push(thicker)) if "below the table top" in c[1]] == [
        ("stages[0].obstacles[0].pos_m", "bottom of 's' is 0.000 m below the table top", "error")]


def test_panda_scene_names_are_reserved_on_the_panda_only():
    """'panda_stand' is the Panda scene's (not Fetch's); 'object0' is the Panda's except in its reach
    scene, which has no cube."""
    stand = [_box_at("panda_stand", (0.05, 0.05, 0.05), (0.15, -0.1))]
    assert ("stages[0].obstacles[0].name", "obstacle name 'panda_stand' is used by the Panda scene; pick another",
            "error") in check_curriculum(_made(obstacles=stand, changes={"robot": "panda"}))
    assert not [c for c in check_curriculum(_made(obstacles=stand)) if "is used by" in c[1]]
    cube = [_box_at("object0", (0.05, 0.05, 0.05), (0.15, -0.1))]
    assert ("stages[0].obstacles[0].name", "obstacle name 'object0' is used by the Panda scene; pick another",
            "error") in check_curriculum(_made(obstacles=cube, changes={"robot": "panda"}))
    assert not [c for c in check_curriculum(_made("reach", cube, {"robot": "panda"})) if "is used by" in c[1]]


@pytest.mark.parametrize("robot", ["fetch", "panda"])
def test_an_obstacle_named_like_a_robot_part_is_refused_on_either_robot(robot):
    """The env, the preview and the analysis scripts take panda0_* (and robot0:*, which the name
    pattern already refuses: no colon) for the robot."""
    box = [_box_at("panda0_box", (0.05, 0.05, 0.05), (0.15, -0.1))]
    assert ("stages[0].obstacles[0].name", "obstacle name 'panda0_box' starts with 'panda0_', which names the "
            "robot's parts; pick another", "error") in check_curriculum(_made(obstacles=box, changes={"robot": robot}))
    free = [_box_at("panda_shelf", (0.05, 0.05, 0.05), (0.15, -0.1))]
    assert not [c for c in check_curriculum(_made(obstacles=free)) if c[0].endswith(".name")]


def test_points_and_footprints_at_the_keep_out_radius():
    """The radius itself, and anything within EPS inside it, is outside the keep-out; 2 EPS inside is in.
    With the axis at the origin, the point (d, 0) and the edge x = d are exactly d from it."""
    just = 0.5 - EPS
    assert not _in_keep_out(EXACT, np.array([[just, 0.0, 0.0]]))
    assert _in_keep_out(EXACT, np.array([[0.5 - 2 * EPS, 0.0, 0.0]]))
    assert not _footprint_in_keep_out(EXACT, _rect(0.5, 1.0, -1.0, 1.0))
    assert not _footprint_in_keep_out(EXACT, _rect(just, 1.0, -1.0, 1.0))
    assert _footprint_in_keep_out(EXACT, _rect(0.5 - 2 * EPS, 1.0, -1.0, 1.0))


def test_a_footprint_around_the_axis_is_in_the_keep_out_however_far_its_edges():
    """Rectangles around the axis (0.5, -0.2) with every edge at least 0.2 m from it (radius 0.1): in the
    keep-out by the edge test alone; the same rectangle beside the axis is not."""
    assert _footprint_in_keep_out(KEEP_OUT, _rect(0.3, 0.8, -0.5, 0.0))
    assert _footprint_in_keep_out(KEEP_OUT, _rect(0.2, 0.7, -0.4, 0.1))
    assert not _footprint_in_keep_out(KEEP_OUT, _rect(0.7, 1.2, -0.5, 0.0))


def test_with_no_radius_a_footprint_whose_edge_runs_through_the_axis_stands_on_it():
    """A keep-out of radius 0 is its axis: a footprint with the axis on an edge or a corner stands on it."""
    axis_only = Workspace("test", (0.0, 0.0, 0.0), 1.0, (0.5, -0.2))
    assert _footprint_in_keep_out(axis_only, _rect(0.5, 0.8, -0.5, 0.5))
    assert _footprint_in_keep_out(axis_only, _rect(0.5, 0.8, -0.2, 0.5))
    assert not _footprint_in_keep_out(axis_only, _rect(0.501, 0.8, -0.5, 0.5))


def test_the_panda_probe_puts_the_obstacles_in_the_panda_world():
    """A shelf 0.5 mm above the resting cube, inside the 1 mm contact margin: the grid (resting heights)
    lets the cube pass under it, the env's sampler in the Panda base frame does not."""
    shelf = _box_at("shelf", (0.3, 0.2, 0.05), (0.0, 0.25, 0.0755))
    cur = _panda_open_table(stages=[{"name": "s0", "delta": 0.7, "obstacles": [shelf]}])
    assert _at(cur, "stages[0]") == [
        ("stages[0]", "the env finds no place for the cube in the object region clear of the obstacles (shelf; "
         "4096 random tries, 1 mm clearance); enlarge the region or move the obstacles", "error")]


def test_the_probe_is_the_envs_own_seeded_draw():
    """A wall leaves the cube free only in the top micrometre (1e-5) of the object region's y range. The
    env, when built, probes each region with default_rng(0): validate comes to its verdict, every time."""
    from coher_kit.curriculum.sampling import Boxes, SamplingError, stage_samplers
    from coher_kit.frames import world_from_table_m

    face = 0.3 - 1e-6 - (0.025 + CONTACT_MARGIN_M)  # the wall's +y face
    cur = _push([{"name": "wall", "size_m": [0.5, face - 0.15, 0.1], "pos_m": [0.0, (face + 0.15) / 2]}])
    boxes = Boxes.of_stage(cur.resolved_stages()[0], world_from_table_m("fetch"))
    cube, _ = stage_samplers(cur, boxes, {"index": 0, "stage": "s0"})
    cube.sample(np.random.default_rng(0))  # the env's probe finds a place
    with pytest.raises(SamplingError):  # the premise: another seed does not (1 in 25 seeds does)
        cube.sample(np.random.default_rng(1))
    for _ in range(3):
        assert check_curriculum(cur) == [("stages[0].obstacles[0]", "'wall' covers 74% of the object region",
                                          "warning")]


def test_a_gripper_start_ten_reaches_from_the_shoulder_is_the_farthest_near_one():
    """Fetch reaches 0.998 m: a start 9.98 m from its shoulder (ten reaches exactly, along x) is a warning,
    one 10 m away is not a place by the table."""
    sx, sy, sz = FETCH_SHOULDER_TABLE_M
    ten = 9.5215
    assert ten - sx == 10 * FETCH_REACH_M  # exactly, in binary
    assert _at(_push_start_at((ten, sy, sz)), "gripper.start_m") == [
        ("gripper.start_m", "is 9.980 m from the Fetch shoulder, beyond its 0.998 m reach (the arm stops short of it)",
         "warning")]
    assert _at(_push_start_at((10.0 + sx, sy, sz)), "gripper.start_m") == [
        ("gripper.start_m", "is 10 m from the Fetch shoulder: not a place by the table", "error")]


def test_a_far_gripper_start_below_the_table_is_one_error():
    """A start 20 m below the table is no place by it: that error alone, no depth warning besides."""
    d = math.dist((0.0, 0.0, -20.0), FETCH_SHOULDER_TABLE_M)
    assert _at(_push_start_at((0.0, 0.0, -20.0)), "gripper.start_m") == [
        ("gripper.start_m", f"is {d:.3g} m from the Fetch shoulder: not a place by the table", "error")]


def test_a_goal_and_a_gripper_start_exactly_at_the_reach_are_within_it():
    """A reach goal and a gripper start 0.998 m from the Fetch shoulder (exactly, along x) are within its
    reach; 0.5 mm farther, both are beyond it."""
    sx, sy, sz = FETCH_SHOULDER_TABLE_M
    x = 0.5395
    assert x - sx == FETCH_REACH_M  # exactly, in binary
    cur = _made("reach", changes={"goal.region": {"x_m": [x, x], "y_m": [sy, sy], "z_m": [sz, sz]},
                                  "gripper.start_m": [x, sy, sz]})
    assert [c for c in check_curriculum(cur) if "reach" in c[1]] == []
    beyond = _made("reach", changes={"goal.region": {"x_m": [0.54, 0.54], "y_m": [sy, sy], "z_m": [sz, sz]},
                                     "gripper.start_m": [0.54, sy, sz]})
    assert [c[0] for c in check_curriculum(beyond) if "reach" in c[1]] == ["goal.region", "gripper.start_m"]


def test_the_note_gives_the_depth_to_a_tenth_of_a_millimetre():
    """30.03 mm below the table prints as 30.0 mm, 30.06 mm as 30.1 mm."""
    assert gripper_start_below_table(-0.03003)[1].startswith("the gripper start is 30.0 mm below the table top")
    assert gripper_start_below_table(-0.03006)[1].startswith("the gripper start is 30.1 mm below the table top")


def test_a_gripper_start_exactly_at_the_clearance_is_clear():
    """A 10 cm box centred 10 cm beside the start has its face 5 cm away, the clearance exactly: no overlap;
    0.1 mm nearer, an overlap."""
    assert _point_box_distance(Obstacle(**_box_at("b", (0.1, 0.1, 0.2), (-0.1, 0.0))), GRIP) == 0.05
    assert _overlaps(_push([_box_at("b", (0.1, 0.1, 0.2), (-0.1, 0.0))])) == []
    assert _overlaps(_push([_box_at("b", (0.1, 0.1, 0.2), (-0.0999, 0.0))])) == [
        "'b' overlaps the gripper start [0.0, 0.0, 0.1] (keep 0.05 m clear)"]


def test_reach_goal_heights_meet_a_box_that_comes_within_the_goal_clearance():
    """Goals 0.05 to 0.25 m above the table keep 0.025 m clear: a box whose bottom is that much above the
    band, or whose top is that much below it, covers none of them; nearer, it covers some."""
    post = ("stages[0].obstacles[0]", "'p' covers 10% of the goal region at some of its heights", "warning")
    b = 0.25 + REACH_GOAL_CLEARANCE_M
    assert _covers(_made("reach", [_box_at("p", (0.04, 0.05, 2 * b), (0.0, 0.2, 2 * b))])) == []  # bottom at b
    assert _covers(_made("reach", [_box_at("p", (0.04, 0.05, 0.1), (0.0, 0.2, 0.3))])) == [post]  # bottom at 0.25
    assert _covers(_made("reach", [_box_at("p", (0.04, 0.05, 0.05 - REACH_GOAL_CLEARANCE_M), (0.0, 0.2))])) == []
    assert _covers(_made("reach", [_box_at("p", (0.04, 0.05, 0.026), (0.0, 0.2))])) == [post]


def test_a_box_reaching_the_clearance_past_both_ends_of_the_band_covers_every_height():
    """A box from 0.05 to 0.15 m over the whole goal footprint, the band exactly the clearance inside it at
    both ends: it covers every goal height; with the band reaching farther up or down, only some."""
    bottom, top = 0.1 - 0.1 / 2, 0.1 + 0.1 / 2
    band = [bottom - REACH_GOAL_CLEARANCE_M, top + REACH_GOAL_CLEARANCE_M]
    box = [_box_at("b", (0.3, 0.2, 0.1), (0.0, 0.2, 0.1))]
    some = [("stages[0].obstacles[0]", "'b' covers 100% of the goal region at some of its heights", "warning")]
    assert _covers(_made("reach", box, {"goal.region.z_m": band})) == [
        ("stages[0].obstacles[0]", "'b' covers the whole goal region", "error")]
    assert _covers(_made("reach", box, {"goal.region.z_m": [band[0], 0.18]})) == some
    assert _covers(_made("reach", box, {"goal.region.z_m": [0.02, band[1]]})) == some


def test_a_box_below_a_lifted_object_region_is_still_checked_against_the_goal_region():
    """With the object region at heights 0.3 to 0.4 m, a low box is below it, yet over a quarter of the
    (resting) goal region."""
    cur = _made(obstacles=[_box_at("b", (0.1, 0.1, 0.1), (0.0, -0.25))], changes={"object.region.z_m": [0.3, 0.4]})
    assert _covers(cur) == [("stages[0].obstacles[0]", "'b' covers 25% of the goal region", "warning")]


def test_a_box_whose_bottom_is_the_cubes_top_lets_the_cube_pass_under_it():
    """The resting cube's top is at 0.05 m: a box from 0.05 m up covers nothing, one from 0.049 m up does."""
    assert _covers(_push([_box_at("b", (0.1, 0.1, 0.1), (0.0, 0.25, 0.1))])) == []
    assert _covers(_push([_box_at("b", (0.1, 0.1, 0.1), (0.0, 0.25, 0.099))])) == [
        ("stages[0].obstacles[0]", "'b' covers 25% of the object region", "warning")]


def test_a_box_over_all_but_a_billionth_of_a_region_covers_it_whole():
    """Over y from 0 to 1 - 1e-9 of the unit object region (the tolerance exactly) a box covers it whole;
    over 1 - 2e-9 of it, 100 % but not whole."""
    def cover(depth):
        return _covers(_made(obstacles=[_box_at("b", (1.0, 2 * depth, 0.1), (0.5, 0.0))], changes={
            "table.size_m": [4.0, 4.0, 0.4], "object.region": {"x_m": [0.0, 1.0], "y_m": [0.0, 1.0]},
            "goal.region": {"x_m": [-1.0, -0.5], "y_m": [-1.0, -0.5]}, "gripper.start_m": [-0.5, 0.5, 0.1]}))
    assert cover(1 - 1e-9) == [("stages[0].obstacles[0]", "'b' covers the whole object region", "error")]
    assert cover(1 - 2e-9) == [("stages[0].obstacles[0]", "'b' covers 100% of the object region", "warning")]


def test_a_whole_goal_region_is_said_once_whatever_follows_it():
    """A box over every reach goal height is the one error, also with another obstacle after it in the
    stage: the env's sampler, which finds no place either, does not say it again."""
    block = _box_at("block", (0.3, 0.2, 0.4), (0.0, 0.2))
    post = _box_at("post", (0.05, 0.05, 0.05), (-0.15, -0.2))
    assert [c for c in check_curriculum(_made("reach", [block, post])) if c[2] == "error"] == [
        ("stages[0].obstacles[0]", "'block' covers the whole goal region", "error")]


def test_resting_goals_are_checked_by_the_grid_and_lifted_ones_are_not():
    """Two boxes, each over 52% of the goal region, leave no resting place for the goal: an error for push;
    with every goal lifted by U(0, 0.45) m (pick and place, air probability 1) most pass over the boxes."""
    halves = [_box_at("l", (0.24, 0.14, 0.1), (-0.11, -0.25)), _box_at("r", (0.24, 0.14, 0.1), (0.11, -0.25))]
    warnings = [("stages[0].obstacles[0]", "'l' covers 52% of the goal region", "warning"),
                ("stages[0].obstacles[1]", "'r' covers 52% of the goal region", "warning")]
    assert check_curriculum(_push(halves)) == [
        *warnings, ("stages[0]", "obstacles leave no free place in the goal region", "error")]
    assert check_curriculum(_made("pick_and_place", halves, {"goal.air_probability": 1.0})) == warnings


def test_a_stage_may_set_the_cubes_contacts_and_starts_from_them():
    """A stage's `object` sets the cube's contacts, without a problem; a later stage that repeats the
    cube's own condim changes nothing (identical to the previous stage)."""
    cur = _made(changes={"stages": [{"name": "s0", "delta": 0.5, "object": {"condim": 6}}], "object.condim": 4})
    assert check_curriculum(cur) == []
    same = _made(changes={"object.condim": 4, "stages": [
        {"name": "s0", "delta": 0.5}, {"name": "s1", "delta": 0.5, "object": {"condim": 4}}]})
    assert check_curriculum(same) == [("stages[1]", "stage 's1' is identical to the previous stage", "warning")]


def test_validate_probes_each_stage_as_the_env_does(monkeypatch):
    """The env, when built, draws a place for the cube and then for the goal of each stage from one
    generator of seed 0; validate's probe draws them the same way (not each from a fresh generator),
    so a nearly blocked goal region gets the env's verdict."""
    from coher_kit.curriculum import sampling
    from coher_kit.curriculum.loader import load_curriculum
    from coher_kit.sim.env import StageEnv

    seen, real = [], sampling.PointSampler.sample

    def spy(self, rng, *args, **kwargs):
        seen.append((id(rng), rng.bit_generator.state["state"]["state"]))
        return real(self, rng, *args, **kwargs)

    monkeypatch.setattr(sampling.PointSampler, "sample", spy)
    push = Path(__file__).resolve().parents[2] / "curricula" / "push.yaml"
    cur = load_curriculum(push)
    seen.clear()
    assert [c for c in check_curriculum(cur) if c[2] == "error"] == []
    probe = list(seen)
    assert len(probe) == 6  # the three walled stages, cube and goal each
    seen.clear()
    StageEnv(push, stage=3).close()  # validates the file (the same 6 draws), then builds every stage
    assert seen[:6] == [(i, s) for (_, s), (i, _) in zip(probe, seen[:6])]
    built = seen[-6:]  # the walled stages' samplers as the env builds them
    for k in range(0, 6, 2):
        assert built[k][0] == built[k + 1][0] and built[k][1] != built[k + 1][1]  # one generator
    assert [s for _, s in built] == [s for _, s in probe]
    assert [a == b for (a, _), (b, _) in zip(probe[::2], probe[1::2])] == [True] * 3
