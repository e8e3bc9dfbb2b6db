"""Frame transform of the Franka mounting: the authors' default, round trips, the --mount syntax."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coher_kit.frames import FRANKA_BASE_FROM_TABLE_M
from coher_kit.franka.mounting import (
    DEFAULT_MOUNTING,
    ERR_MOUNT_KEY,
    MountError,
    Mounting,
    curriculum_mounting,
    parse_mount,
    wrap_deg,
)

coord = st.floats(-2.0, 2.0, allow_nan=False)
angle = st.floats(-720.0, 720.0, allow_nan=False)


def test_default_is_the_authors_setup():
    # paper-facts: Franka base = table frame + (0.40, 0, 0); the table centre is 0.40 m in front.
    np.testing.assert_allclose(DEFAULT_MOUNTING.point_to_base((0, 0, 0)), FRANKA_BASE_FROM_TABLE_M)
    np.testing.assert_allclose(DEFAULT_MOUNTING.point_to_base((0.15, -0.10, 0.45)), (0.55, -0.10, 0.45))
    assert DEFAULT_MOUNTING.table_top_z_base_m == 0.0


def test_yaw_turns_the_table_axes_the_other_way_in_the_base_frame():
    # Base turned +90 deg against the table: the table's +x is the base's -y.
    m = Mounting(0.0, 0.0, 0.0, 90.0)
    np.testing.assert_allclose(m.point_to_base((1.0, 0.0, 0.0)), (0.0, -1.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(m.vector_to_base((0.0, 1.0, 0.0)), (1.0, 0.0, 0.0), atol=1e-12)
    assert m.yaw_to_base(0.0) == -90.0


@settings(max_examples=60, deadline=None)
@given(x=coord, y=coord, z=coord, yaw=angle, p=st.tuples(coord, coord, coord), box_yaw=angle)
def test_round_trips(x, y, z, yaw, p, box_yaw):
    m = Mounting(x, y, z, wrap_deg(yaw))
    np.testing.assert_allclose(m.point_to_table(m.point_to_base(p)), p, atol=1e-9)
    np.testing.assert_allclose(m.table_to_base @ m.base_to_table, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(m.vector_to_table(m.vector_to_base(p)), p, atol=1e-9)
    back = m.yaw_to_table(m.yaw_to_base(box_yaw))
    assert math.isclose(wrap_deg(back - box_yaw), 0.0, abs_tol=1e-9)
    # The mounting can be recovered from where the table top centre and table yaw are seen.
    top = m.point_to_base((0.0, 0.0, 0.0))
    r = Mounting.from_table_pose_in_base(top, m.yaw_to_base(0.0))
    np.testing.assert_allclose((r.x_m, r.y_m, r.z_m), (m.x_m, m.y_m, m.z_m), atol=1e-9)
    assert math.isclose(wrap_deg(r.yaw_deg - m.yaw_deg), 0.0, abs_tol=1e-9)


def test_parse_mount_keeps_defaults_for_missing_keys():
    assert parse_mount(None) == DEFAULT_MOUNTING
    assert parse_mount("yaw=30, y=0.1") == Mounting(-0.40, 0.1, 0.0, 30.0)
    assert parse_mount("x=-0.5,y=0,z=-0.02,yaw=370") == Mounting(-0.5, 0.0, -0.02, 10.0)
    assert parse_mount(DEFAULT_MOUNTING.as_mount_string()) == DEFAULT_MOUNTING
    assert parse_mount("x=-0.5") == Mounting(-0.5, 0.0, 0.0, 0.0)  # y and yaw at their defaults
    assert parse_mount(" z=0.1 ,, x=-0.3 ,") == Mounting(-0.3, 0.0, 0.1, 0.0)  # an empty item is skipped


def test_wrap_deg_at_its_edges():
    # (-180, 180]: -180 is 180, 180 stays, just past either edge goes to the other side
    cases = {-180.0: 180.0, 180.0: 180.0, 540.0: 180.0, -540.0: 180.0, 181.0: -179.0, 180.5: -179.5,
             -180.5: 179.5, -181.0: 179.0, 270.0: -90.0, -270.0: 90.0, 1.0: 1.0, -1.0: -1.0, 359.0: -1.0}
    assert {a: wrap_deg(a) for a in cases} == cases
    for zero in (0.0, -0.0, 360.0, -360.0, 720.0):
        assert wrap_deg(zero) == 0.0 and math.copysign(1.0, wrap_deg(zero)) == 1.0  # never -0.0 in files


def test_the_mount_string_has_no_negative_zero_and_six_decimals():
    assert Mounting(-0.0, -0.0, -0.0, -0.0).as_mount_string() == "x=0,y=0,z=0,yaw=0"
    # rounded to 6 decimals first: 1e-7 is 0 (not 1e-07), -2.5e-7 is 0 (not -0)
    assert Mounting(-0.4, 1e-7, -2.5e-7, 12.3456789).as_mount_string() == "x=-0.4,y=0,z=0,yaw=12.3457"


def test_a_panda_curriculum_mounts_its_base_where_the_scene_has_it():
    m = curriculum_mounting("panda")
    assert m == Mounting(-0.40, 0.0, 0.0, 0.0)
    assert all(math.copysign(1.0, v) == 1.0 for v in (m.y_m, m.z_m, m.yaw_deg))  # +0.0, as the files write it
    np.testing.assert_allclose(m.point_to_base((0.0, 0.25, 0.16)), (0.40, 0.25, 0.16))  # the authors' start
    assert curriculum_mounting("fetch") is None


@pytest.mark.parametrize("offset", [(0.5, 0.1, 0.02), (0.0, -0.2, -0.05)])
def test_the_curriculum_mounting_inverts_the_scene_offset(monkeypatch, offset):
    # the Panda's scene offset is (0.40, 0, 0) today; the mounting is its inverse for any offset
    import coher_kit.frames as frames

    monkeypatch.setitem(frames.WORLD_FROM_TABLE_M, "panda", offset)
    m = curriculum_mounting("panda")
    assert (m.x_m, m.y_m, m.z_m, m.yaw_deg) == tuple(-v + 0.0 for v in offset) + (0.0,)
    assert all(math.copysign(1.0, v) == 1.0 for v in (m.x_m, m.y_m, m.z_m, m.yaw_deg) if v == 0.0)
    np.testing.assert_allclose(m.point_to_base((0.0, 0.0, 0.0)), offset)


@pytest.mark.parametrize(
    "text, message",
    [
        ("roll=3", ERR_MOUNT_KEY.format(key="roll")),
        ("x", "--mount: 'x' is not KEY=NUMBER (keys: x, y, z, yaw)"),
        ("x=abc", "--mount: x='abc' is not a finite number"),
        ("yaw=inf", "--mount: yaw='inf' is not a finite number"),
        ("x=1,x=2", "--mount: key 'x' given twice"),
        ("x==1", "--mount: x='=1' is not a finite number"),  # the key ends at the first '='
    ],
)
def test_parse_mount_errors(text, message):
    with pytest.raises(MountError) as e:
        parse_mount(text)
    assert str(e.value) == message
