"""Frozen pydantic models of a curriculum file: one model per YAML concept.

Every position is in the table frame (see coher_kit.frames): origin at the centre of the table
top, +x away from the robot, +y to the robot's left, +z up. Lengths in metres, angles in
degrees, box sizes are FULL extents (width along x, depth along y, height along z) as the
COHER paper states them.
"""

from __future__ import annotations

import re
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

# Strict numbers: YAML "0.9" (a string) or `true` is a type error, not silently coerced.
Number = Annotated[float, Field(strict=True)]
Positive = Annotated[float, Field(strict=True, gt=0)]
Unit = Annotated[float, Field(strict=True, ge=0, le=1)]
Count = Annotated[int, Field(strict=True, gt=0)]
NAME_PATTERN = r"^[A-Za-z_][A-Za-z0-9_.\-]*$"
Name = Annotated[str, Field(strict=True, pattern=NAME_PATTERN, max_length=64)]
Interval = Annotated[tuple[Number, Number], Field(description="[low, high], metres")]
Size3 = Annotated[tuple[Positive, Positive, Positive], Field(description="FULL extents [w, d, h], metres")]
NonNegative = Annotated[float, Field(strict=True, ge=0)]
# MuJoCo contact dimensionality: 1 frictionless, 3 sliding, 4 + torsional, 6 + rolling friction.
CONDIMS = (1, 3, 4, 6)


def _condim(v: int) -> int:
    if v not in CONDIMS:
        raise ValueError(f"condim must be one of {', '.join(map(str, CONDIMS))}, not {v}")
    return v


Condim = Annotated[int, Field(strict=True, json_schema_extra={"enum": list(CONDIMS)}), AfterValidator(_condim)]
Friction = Annotated[
    tuple[Positive, NonNegative, NonNegative],
    Field(description="MuJoCo geom friction [sliding, torsional (m), rolling (m)]; MuJoCo's default is "
          "[1, 0.005, 0.0001]"),
]

MAGENTA_RGBA = (1.0, 0.0, 1.0, 1.0)
TASKS = ("push", "pick_and_place", "reach")
ROBOTS = ("fetch", "panda")


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


def _ordered(v: tuple[float, float]) -> tuple[float, float]:
    if v[0] > v[1]:
        raise ValueError(f"low {v[0]} is above high {v[1]}")
    return v


class Region(_Model):
    """Axis-aligned sampling box in the table frame; samples are uniform inside it."""

    x_m: Interval = Field(description="x range [low, high], table frame, metres")
    y_m: Interval = Field(description="y range [low, high], table frame, metres")
    z_m: Interval | None = Field(
        default=None,
        description="height range above the table top, metres; omitted: the point rests on the "
        "table (the cube's centre height for object and goal)",
    )

    _check_order = field_validator("x_m", "y_m", "z_m")(lambda v: v if v is None else _ordered(v))

    @property
    def area_m2(self) -> float:
        return (self.x_m[1] - self.x_m[0]) * (self.y_m[1] - self.y_m[0])


class Table(_Model):
    """The table; its top centre is the origin of the table frame."""

    size_m: Size3 = Field(default=(0.5, 0.7, 0.4), description="FULL extents [w, d, h] of the table, metres")


class ObjectSpec(_Model):
    """The cube the robot moves, sampled at each reset from `region` resting on the table."""

    half_size_m: Positive = Field(default=0.025, description="half edge length of the cube, metres")
    mass_kg: Positive = Field(default=2.0, description="cube mass, kg (Fetch uses 2)")
    region: Region = Field(description="where the cube's centre is sampled, table frame")
    condim: Condim | None = Field(
        default=None,
        description="MuJoCo contact dimensionality of the cube (1, 3, 4 or 6); omitted: the Fetch "
        "scene's own (3). A contact uses the larger condim of its two geoms",
    )
    friction: Friction | None = Field(
        default=None, description="cube friction [sliding, torsional, rolling]; omitted: the Fetch scene's own"
    )


class GoalSpec(_Model):
    """Where the desired goal is sampled."""

    region: Region = Field(description="where the goal is sampled, table frame")
    air_probability: Unit = Field(
        default=0.0, description="probability that the goal is lifted into the air (pick-and-place)"
    )
    air_height_m: Interval = Field(
        default=(0.0, 0.45), description="uniform lift [low, high] above the resting goal, metres"
    )

    _check_order = field_validator("air_height_m")(_ordered)


class GripperSpec(_Model):
    """Gripper (mocap target) position at reset, before the settling steps."""

    start_m: tuple[Number, Number, Number] = Field(description="[x, y, z], table frame, metres")


class Evaluation(_Model):
    """How the stage scheduler measures test success."""

    test_rollouts: Count = Field(default=100, description="deterministic test rollouts per evaluation")
    every_episodes: Count = Field(default=50, description="training episodes between evaluations")


class Obstacle(_Model):
    """A static box fixed to the table."""

    name: Name = Field(description="unique name; becomes the MuJoCo geom/body name")
    size_m: Size3 = Field(description="FULL extents [width (x), depth (y), height (z)], metres")
    pos_m: tuple[Number, ...] = Field(
        min_length=2,
        max_length=3,
        description="centre [x, y] or [x, y, z], table frame, metres; without z the box rests on the table",
    )
    yaw_deg: Number = Field(default=0.0, description="rotation about +z, degrees")
    rgba: tuple[Unit, Unit, Unit, Unit] = Field(default=MAGENTA_RGBA, description="colour, floats in [0, 1]")
    condim: Condim | None = Field(
        default=None, description="MuJoCo contact dimensionality (1, 3, 4 or 6); omitted: MuJoCo's default (3)"
    )
    friction: Friction | None = Field(
        default=None, description="friction [sliding, torsional, rolling]; omitted: MuJoCo's default"
    )

    @property
    def center_m(self) -> tuple[float, float, float]:
        """Box centre (x, y, z) in the table frame, metres."""
        z = self.pos_m[2] if len(self.pos_m) == 3 else self.size_m[2] / 2.0
        return (float(self.pos_m[0]), float(self.pos_m[1]), float(z))


class StageObject(_Model):
    """Changes to the cube's contact settings from one stage on (the authors' push scenes give the
    cube condim 3 on the open table and 6 once obstacles stand on it)."""

    condim: Condim | None = Field(
        default=None, description="the cube's MuJoCo contact dimensionality from this stage on; omitted: unchanged"
    )
    friction: Friction | None = Field(default=None, description="the cube's friction from this stage on; omitted: unchanged")


class Stage(_Model):
    """One environment of the curriculum.

    Either `obstacles` (the complete set) or `add`/`remove` (changes to the previous stage's set).
    `object` changes the cube's contact settings for this stage and the later ones.
    """

    name: Name
    delta: float = Field(
        strict=True, gt=0, le=1, description="promotion threshold: test success >= delta moves on"
    )
    obstacles: tuple[Obstacle, ...] | None = Field(default=None, description="complete obstacle set")
    add: tuple[Obstacle, ...] = Field(default=(), description="obstacles added to the previous stage's set")
    remove: tuple[Name, ...] = Field(default=(), description="names removed from the previous stage's set")
    object: StageObject | None = Field(
        default=None, description="the cube's contact settings from this stage on (until a later stage changes them)"
    )

    @model_validator(mode="after")
    def _exclusive(self) -> Stage:
        if self.obstacles is not None and (self.add or self.remove):
            raise ValueError("give either 'obstacles' or 'add'/'remove', not both")
        return self


class ResolvedStage(_Model):
    """A stage with its explicit, complete obstacle list and the cube's contact settings in it."""

    index: int
    name: str
    delta: float
    obstacles: tuple[Obstacle, ...]
    object_condim: int | None = None
    object_friction: tuple[float, float, float] | None = None


def resolve_stage_problems(
    stages: tuple[Stage, ...], obj: ObjectSpec | None = None
) -> tuple[list[ResolvedStage], list[tuple[str, str]]]:
    """Apply add/remove and the stages' `object` changes in order, starting from the cube `obj`.
    Returns the resolved stages and (yaml path, message) errors."""
    problems: list[tuple[str, str]] = []
    resolved: list[ResolvedStage] = []
    current: dict[str, Obstacle] = {}
    condim, friction = (obj.condim, obj.friction) if obj is not None else (None, None)
    first_with_name: dict[str, int] = {}
    for i, st in enumerate(stages):
        # stages are picked by name too (--stage NAME): one name, one stage
        if st.name in first_with_name:
            problems.append((f"stages[{i}].name", f"duplicate stage name '{st.name}' (also stages[{first_with_name[st.name]}])"))
        first_with_name.setdefault(st.name, i)
        if st.object is not None:
            if obj is None:
                problems.append((f"stages[{i}].object", "this curriculum has no object (cube) to set contacts for"))
            condim = st.object.condim if st.object.condim is not None else condim
            friction = st.object.friction if st.object.friction is not None else friction
        if st.obstacles is not None:
            current = {}
            items, key = st.obstacles, "obstacles"
        else:
            for j, name in enumerate(st.remove):
                if name in current:
                    del current[name]
                else:
                    known = ", ".join(sorted(current)) or "none"
                    problems.append((f"stages[{i}].remove[{j}]", f"unknown obstacle '{name}' (present: {known})"))
            items, key = st.add, "add"
        for j, ob in enumerate(items):
            if ob.name in current:
                problems.append((f"stages[{i}].{key}[{j}].name", f"duplicate obstacle name '{ob.name}'"))
            current[ob.name] = ob
        resolved.append(ResolvedStage(
            index=i, name=st.name, delta=st.delta, obstacles=tuple(current.values()),
            object_condim=condim, object_friction=friction,
        ))
    return resolved, problems


class Curriculum(_Model):
    """A COHER environment curriculum: ordered stages of increasing obstacle difficulty."""

    name: Name
    description: str = ""
    task: Literal["push", "pick_and_place", "reach"]
    robot: Literal["fetch", "panda"] = Field(
        default="fetch",
        description="fetch: gymnasium-robotics' Fetch (scene world = table frame + (1.30, 0.75, 0.40)); "
        "panda: a Franka Panda whose base is the scene world, 0.40 m behind the table centre on the "
        "table-top plane (the COHER authors' set-up)",
    )
    episode_steps: Count = Field(description="steps per episode (T); 0.04 s of simulated time each")
    distance_threshold_m: Positive = Field(
        default=0.05, description="success when |achieved - desired| < this, metres"
    )
    table: Table = Table()
    object: ObjectSpec | None = Field(default=None, description="the cube; required unless task is reach")
    goal: GoalSpec
    gripper: GripperSpec
    evaluation: Evaluation = Evaluation()
    stages: tuple[Stage, ...] = Field(min_length=1, description="ordered, easiest first")

    @model_validator(mode="after")
    def _consistent(self, info: ValidationInfo) -> Curriculum:
        if self.task != "reach" and self.object is None:
            raise ValueError(f"task '{self.task}' needs an 'object'")
        if info.context and info.context.get("defer_checks"):
            return self  # the loader reports these with file lines
        _, problems = resolve_stage_problems(self.stages, self.object)
        if problems:
            raise ValueError("; ".join(f"{p}: {m}" for p, m in problems))
        return self

    def resolved_stages(self) -> tuple[ResolvedStage, ...]:
        """Every stage with its complete obstacle list (add/remove applied)."""
        resolved, problems = resolve_stage_problems(self.stages, self.object)
        if problems:
            raise ValueError("; ".join(f"{p}: {m}" for p, m in problems))
        return tuple(resolved)

    def stage_index(self, spec: int | str) -> int:
        """The 0-based index of the stage given by its index (an int or a numeric string, as
        `--stage 2`) or its name (`--stage open_table`); StageLookupError naming the stages
        otherwise. Stages are numbered from 0 everywhere: options, messages, metrics, reports."""
        if isinstance(spec, bool):
            raise StageLookupError(self._stage_range(spec))
        if isinstance(spec, int):
            if 0 <= spec < len(self.stages):
                return spec
            raise StageLookupError(self._stage_range(spec))
        text = str(spec).strip()
        for i, st in enumerate(self.stages):
            if st.name == text:
                return i
        if re.fullmatch(r"[+-]?\d+", text):
            return self.stage_index(int(text))
        raise StageLookupError(self._stage_range(text))

    def stage_label(self, index: int) -> str:
        """How every message and figure names a stage: `stage 0 'open_table'`."""
        return f"stage {index} '{self.stages[index].name}'"

    def _stage_range(self, spec) -> str:
        names = ", ".join(f"{i} {st.name}" for i, st in enumerate(self.stages))
        return ERR_STAGE_LOOKUP.format(spec=spec, name=self.name, names=names)


ERR_STAGE_LOOKUP = "no stage '{spec}' in curriculum '{name}' (stages: {names})"


class StageLookupError(ValueError):
    """A stage number or name that the curriculum does not have (the message lists its stages)."""


def slug(text: str) -> str:
    """File-system friendly form of a name."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)
