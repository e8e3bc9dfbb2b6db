"""The franky backend against the installed franky (PyPI franky-control): every call it makes exists
with that signature. Skipped where franky is absent.

Robot and Gripper connect to a robot when built, so the backend runs here over recorders standing
in for those two classes; every other franky object it uses (Affine, CartesianMotion,
ReferenceType) is the real one. Each recorded call is then bound to the real method's signature,
read from the pybind11 docstring (pybind11 exposes no `inspect` signature), overloads included.
Not covered without a robot: that the motions run, real-time behaviour, the TCP franky reports
(the Hand's configured end effector) matching the simulated grip site, grasp success.
"""

from __future__ import annotations

import inspect
import re
import types

import numpy as np
import pytest

from coher_kit.franka.adapter import Command
from coher_kit.franka.backends import DYNAMICS_FACTOR, FrankyBackend

franky = pytest.importorskip("franky")

HOST = "172.16.0.2"
CURRENT_XYZ = [0.40, 0.05, 0.30]
CURRENT_QUAT_XYZW = [1.0, 0.0, 0.0, 0.0]  # hand pointing down


def _signatures(func) -> list[inspect.Signature]:
    """Every overload of a pybind11 function, from its docstring lines `name(a: T, b: T = d) -> R`."""
    doc = func.__doc__ or ""
    out = []
    for line in doc.splitlines():
        m = re.match(rf"^(?:\d+\. )?{re.escape(func.__name__)}\((.*)\) -> ", line.strip())
        if not m:
            continue
        params = []
        # top-level commas only (types like Annotated[..., "[3, 1]"] contain commas)
        depth, cur, parts = 0, "", []
        for ch in m.group(1):
            depth += ch in "[(" and 1 or 0
            depth -= ch in "])" and 1 or 0
            if ch == "," and depth == 0:
                parts.append(cur)
                cur = ""
            else:
                cur += ch
        parts.append(cur)
        for part in parts:
            name, _, rest = part.strip().partition(":")
            default = inspect.Parameter.empty if "=" not in rest else rest.split("=", 1)[1].strip()
            params.append(inspect.Parameter(name.strip(), inspect.Parameter.POSITIONAL_OR_KEYWORD, default=default))
        out.append(inspect.Signature(params))
    assert out, f"no signature found in the docstring of {func.__name__}"
    return out


def _binds(func, args, kwargs) -> bool:
    return any(_try_bind(sig, args, kwargs) for sig in _signatures(func))


def _try_bind(sig, args, kwargs) -> bool:
    try:
        sig.bind(None, *args, **kwargs)  # None stands for self
        return True
    except TypeError:
        return False


class _Recorder:
    """Stands in for franky.Robot / franky.Gripper: records (method, args, kwargs)."""

    calls: list

    def __init__(self, *args, **kwargs):
        self.calls = [("__init__", args, kwargs)]

    def __getattr__(self, name):
        def record(*args, **kwargs):
            self.calls.append((name, args, kwargs))
            return None

        return record


class _Robot(_Recorder):
    def __setattr__(self, name, value):
        if name != "calls":
            self.calls.append((f"set {name}", (value,), {}))
        object.__setattr__(self, name, value)

    @property
    def current_cartesian_state(self):
        # a real CartesianState of franky's own types: the backend reads pose.end_effector_pose
        pose = franky.RobotPose(franky.Affine(CURRENT_XYZ, CURRENT_QUAT_XYZW))
        return franky.CartesianState(pose)


@pytest.fixture
def backend():
    fake = types.SimpleNamespace(
        Robot=_Robot, Gripper=_Recorder, Affine=franky.Affine, CartesianMotion=franky.CartesianMotion,
        ReferenceType=franky.ReferenceType,
    )
    return FrankyBackend(HOST, _franky=fake)


def _command(gripper, changed):
    target = np.array([0.45, 0.0, 0.25])
    return Command(target, target, False, gripper, changed)


def test_robot_and_gripper_are_built_and_tuned_as_franky_takes_them(backend):
    init = backend.robot.calls[0]
    assert _binds(franky.Robot.__init__, init[1], init[2])
    assert _binds(franky.Gripper.__init__, *backend.gripper.calls[0][1:])
    # relative_dynamics_factor is a writable property of the real Robot
    prop = inspect.getattr_static(franky.Robot, "relative_dynamics_factor")
    assert isinstance(prop, property) and prop.fset is not None
    assert ("set relative_dynamics_factor", (DYNAMICS_FACTOR,), {}) in backend.robot.calls


def test_the_pose_the_backend_reads_is_frankys_end_effector_pose(backend):
    assert isinstance(inspect.getattr_static(franky.Robot, "current_cartesian_state"), property)
    np.testing.assert_allclose(backend.gripper_position_m(), CURRENT_XYZ)


def test_every_motion_and_gripper_call_binds_to_frankys_signature(backend):
    backend.apply(_command("clamp", True))
    backend.apply(_command("release", True))
    backend.apply(_command("release", False))
    moves = [c for c in backend.robot.calls if c[0] == "move"]
    assert len(moves) == 3
    for _, args, kwargs in moves:
        assert isinstance(args[0], franky.CartesianMotion)  # built from real franky objects
        assert isinstance(args[0], franky.BaseCartesianPoseMotion)  # the overload of move it takes
        assert _binds(franky.Robot.move, args, kwargs)
    grip = [c for c in backend.gripper.calls if c[0] != "__init__"]
    assert [c[0] for c in grip] == ["grasp_async", "open_async"]
    for name, args, kwargs in grip:
        assert _binds(getattr(franky.Gripper, name), args, kwargs), (name, args, kwargs)


def test_the_signature_check_can_fail():
    assert not _binds(franky.Gripper.grasp_async, (0.0, 0.05), {"force_n": 20.0})
    assert not _binds(franky.Gripper.open_async, (), {})
