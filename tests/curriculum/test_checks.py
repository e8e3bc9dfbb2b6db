"""Geometry checks with hand-computed answers: rotated boxes, margins, the gripper's keep-out."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from coher_kit.curriculum.checks import _point_box_distance, check_curriculum, free_fraction
from coher_kit.curriculum.models import Curriculum, Obstacle, Region

C = S = math.sqrt(0.5)  # cos and sin of 45 degrees
GRIP = (0.0, 0.0, 0.1)


def _push(obstacles):
    return Curriculum.model_validate({
        "name": "t", "task": "push", "episode_steps": 10,
        "object": {"region": {"x_m": [-0.2, 0.2], "y_m": [0.2, 0.3]}},
        "goal": {"region": {"x_m": [-0.2, 0.2], "y_m": [-0.3, -0.2]}},
        "gripper": {"start_m": list(GRIP)},
        "stages": [{"name": "s0", "delta": 0.5, "obstacles": obstacles}],
    })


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

import numpy as np  # noqa: E402

from coher_kit.curriculum.checks import _footprint_in_keep_out, _in_keep_out, _segment_distance  # noqa: E402
from coher_kit.robots import Workspace  # noqa: E402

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
