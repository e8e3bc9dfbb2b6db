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


@pytest.mark.parametrize(
    "text, message",
    [
        ("roll=3", ERR_MOUNT_KEY.format(key="roll")),
        ("x", "--mount: 'x' is not KEY=NUMBER (keys: x, y, z, yaw)"),
        ("x=abc", "--mount: x='abc' is not a finite number"),
        ("yaw=inf", "--mount: yaw='inf' is not a finite number"),
        ("x=1,x=2", "--mount: key 'x' given twice"),
    ],
)
def test_parse_mount_errors(text, message):
    with pytest.raises(MountError) as e:
        parse_mount(text)
    assert str(e.value) == message
