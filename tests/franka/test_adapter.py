"""The command adapter on its own: frames, workspace clamp, gripper hysteresis, franky call pattern."""

from __future__ import annotations

import types

import numpy as np
import pytest

from coher_kit.franka._io import select_stage
from coher_kit.franka.adapter import CommandAdapter, GripperLatch, Workspace
from coher_kit.franka.backends import FRANKY_HINT, FrankyBackend, import_franky
from coher_kit.franka.layout import build_layout
from coher_kit.franka.mounting import DEFAULT_MOUNTING, Mounting

BOX = Workspace(low_m=(0.15, -0.35, 0.01), high_m=(0.65, 0.35, 0.60))


class FakeBackend:
    """A gripper that reaches a fraction of the way to each target (a slow first-order controller)."""

    def __init__(self, start, gain=0.8):
        self.pos = np.asarray(start, dtype=float)
        self.gain = gain
        self.commands = []

    def gripper_position_m(self):
        return self.pos.copy()

    def apply(self, command):
        self.commands.append(command)
        self.pos = self.pos + self.gain * (command.target_m - self.pos)


def test_action_becomes_absolute_target_from_measured_position():
    ad = CommandAdapter(BOX)
    cmd = ad.command([1.0, -0.5, 0.2, 1.0], (0.40, 0.25, 0.16))
    np.testing.assert_allclose(cmd.target_m, (0.45, 0.225, 0.17))
    assert not cmd.clamped and cmd.gripper == "release" and not cmd.gripper_changed
    # Out-of-range actions are clipped like the env does: at most 5 cm per axis.
    np.testing.assert_allclose(ad.command([3.0, 0, 0, 0], (0.4, 0, 0.2)).target_m, (0.45, 0, 0.2))


def test_yawed_mounting_rotates_the_displacement():
    # Base turned +90 deg against the table: the policy's +x (away from the robot along the table)
    # is the base's -y.
    ad = CommandAdapter(Workspace((-1, -1, -1), (1, 1, 1), reach_m=None), Mounting(0, 0, 0, 90.0))
    np.testing.assert_allclose(ad.command([1, 0, 0, 0], (0, 0, 0)).target_m, (0, -0.05, 0), atol=1e-12)
    p_base = np.array([0.3, 0.1, 0.2])
    np.testing.assert_allclose(ad.policy_to_base(ad.base_to_policy(p_base)), p_base, atol=1e-12)


def test_default_mounting_policy_frame_is_the_fetch_world():
    ad = CommandAdapter(BOX)
    # Table centre: Fetch world (1.30, 0.75, 0.40), Franka base (0.40, 0, 0).
    np.testing.assert_allclose(ad.base_to_policy((0.40, 0.0, 0.0)), (1.30, 0.75, 0.40))


def test_workspace_clamp_box_and_reach():
    ad = CommandAdapter(BOX)
    cmd = ad.command([0, 0, -1, 0], (0.40, 0.0, 0.03))
    assert cmd.clamped
    np.testing.assert_allclose(cmd.target_m, (0.40, 0.0, 0.01))
    np.testing.assert_allclose(cmd.requested_m, (0.40, 0.0, -0.02))
    # A box corner far from the shoulder is pulled back inside the reach sphere (0.805 m).
    far = Workspace((0, -1, 0), (1, 1, 1))
    q, moved = far.clamp((0.9, 0.5, 0.8))
    assert moved and np.linalg.norm(q - np.array([0, 0, 0.333])) == pytest.approx(0.805)
    assert far.clamp((0.3, 0.0, 0.3)) == (pytest.approx(np.array([0.3, 0.0, 0.3])), False)


def test_workspace_over_table(pick_and_place):
    doc = build_layout(pick_and_place, select_stage(pick_and_place, 3), DEFAULT_MOUNTING, "p", "0" * 64)
    ws = Workspace.over_table(doc)
    np.testing.assert_allclose(ws.low_m, (0.15, -0.35, 0.01))
    np.testing.assert_allclose(ws.high_m, (0.65, 0.35, 0.60))
    ad = CommandAdapter.from_layout(doc)
    assert ad.mount == DEFAULT_MOUNTING


def test_gripper_hysteresis():
    latch = GripperLatch(close_below=-0.25, open_above=0.25)
    seq = [0.0, -0.2, -0.3, -0.1, 0.2, 0.24, 0.3, 0.1, -0.26]
    states = [latch.update(g)[0] for g in seq]
    assert states == ["release", "release", "clamp", "clamp", "clamp", "clamp", "release", "release", "clamp"]
    with pytest.raises(ValueError, match="must be below"):
        GripperLatch(0.3, 0.1)


def test_noisy_gripper_value_does_not_chatter():
    ad = CommandAdapter(BOX)
    rng = np.random.default_rng(0)
    backend = FakeBackend((0.4, 0.0, 0.2))
    g = np.concatenate([np.full(20, -0.9), rng.uniform(-0.2, 0.2, 50), np.full(20, 0.9)])
    cmds = [ad.step(backend, [0, 0, 0, gi]) for gi in g]
    assert sum(c.gripper_changed for c in cmds) == 2  # one clamp, one release
    assert [c.gripper for c in cmds[20:70]] == ["clamp"] * 50
    ad.reset()
    assert ad.latch.state == "release"


def test_fake_backend_follows_a_policy_into_the_goal():
    # A proportional policy in the Fetch frame reaches a base-frame goal through the adapter.
    ad = CommandAdapter(BOX)
    backend = FakeBackend((0.40, 0.25, 0.16))
    goal_base = np.array([0.55, -0.20, 0.30])
    goal_fetch = ad.base_to_policy(goal_base)
    for _ in range(40):
        grip_fetch = ad.base_to_policy(backend.gripper_position_m())
        ad.step(backend, [*np.clip((goal_fetch - grip_fetch) * 10, -1, 1), -1.0])
    np.testing.assert_allclose(backend.pos, goal_base, atol=1e-3)
    assert all(np.abs(c.target_m - c.requested_m).max() == 0 for c in backend.commands)


def test_bad_action():
    with pytest.raises(ValueError, match="4 finite numbers"):
        CommandAdapter(BOX).command([0, 0, np.nan, 0], (0, 0, 0))
    with pytest.raises(ValueError, match="got shape"):
        CommandAdapter(BOX).command([0, 0, 0], (0, 0, 0))


def _fake_franky():
    """A stand-in with franky's API surface (Robot, Gripper, Affine, CartesianMotion, ReferenceType)."""
    calls = []

    class Affine:
        def __init__(self, translation, quaternion=(0, 0, 0, 1)):
            self.translation, self.quaternion = list(translation), list(quaternion)

    class Robot:
        def __init__(self, host):
            calls.append(("Robot", host))
            self.current_cartesian_state = types.SimpleNamespace(
                pose=types.SimpleNamespace(end_effector_pose=Affine([0.40, 0.25, 0.16], [1, 0, 0, 0]))
            )

        def move(self, motion, asynchronous=False):
            calls.append(("move", motion.target.translation, motion.target.quaternion, motion.ref, asynchronous))

    class Gripper:
        def __init__(self, host):
            calls.append(("Gripper", host))

        def grasp_async(self, width, speed, force, epsilon_outer=0.005):
            calls.append(("grasp", width, epsilon_outer))

        def open_async(self, speed):
            calls.append(("open",))

    class CartesianMotion:
        def __init__(self, target, ref):
            self.target, self.ref = target, ref

    mod = types.SimpleNamespace(
        Robot=Robot, Gripper=Gripper, Affine=Affine, CartesianMotion=CartesianMotion,
        ReferenceType=types.SimpleNamespace(Absolute="Absolute", Relative="Relative"),
    )  # fmt: skip
    return mod, calls


def test_franky_backend_sends_absolute_targets_and_gripper_changes_only():
    mod, calls = _fake_franky()
    backend = FrankyBackend("172.16.0.2", _franky=mod)
    assert backend.robot.relative_dynamics_factor == 0.05
    ad = CommandAdapter(BOX)
    ad.step(backend, [1, 0, 0, -1])  # move +x, clamp
    ad.step(backend, [0, 0, 1, -1])  # still clamped: no second grasp
    ad.step(backend, [0, 0, 0, 1])  # release
    moves = [c for c in calls if c[0] == "move"]
    assert moves[0][1] == pytest.approx([0.45, 0.25, 0.16])
    assert moves[0][2] == [1, 0, 0, 0]  # current orientation kept
    assert all(m[3] == "Absolute" and m[4] is True for m in moves)
    assert [c[0] for c in calls if c[0] in ("grasp", "open")] == ["grasp", "open"]
    assert ("grasp", 0.0, 1.0) in calls


def test_franky_is_never_required(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "franky", None)  # import franky -> ImportError
    with pytest.raises(ImportError, match="pip install franky-control"):
        import_franky()
    with pytest.raises(ImportError) as e:
        FrankyBackend("172.16.0.2")
    assert str(e.value) == FRANKY_HINT
