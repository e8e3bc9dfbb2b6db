"""Model semantics: stage inheritance, frozen models, geometry helpers with known answers."""

from __future__ import annotations

import pydantic
import pytest

from coher_kit.curriculum.checks import check_curriculum, covered_fraction, free_fraction
from coher_kit.curriculum.models import Curriculum, Obstacle, Region


def _cur(stages):
    return Curriculum.model_validate(
        {
            "name": "t",
            "task": "push",
            "episode_steps": 10,
            "object": {"region": {"x_m": [-0.1, 0.1], "y_m": [0.1, 0.2]}},
            "goal": {"region": {"x_m": [-0.1, 0.1], "y_m": [-0.2, -0.1]}},
            "gripper": {"start_m": [0, 0, 0.1]},
            "stages": stages,
        }
    )


def _box(name, x=0.0):
    return {"name": name, "size_m": [0.05, 0.02, 0.1], "pos_m": [x, 0.0]}


def test_add_remove_and_full_sets_resolve_in_order():
    cur = _cur(
        [
            {"name": "s0", "delta": 0.5, "add": [_box("a")]},
            {"name": "s1", "delta": 0.5, "add": [_box("b", 0.1)]},
            {"name": "s2", "delta": 0.5, "remove": ["a"]},
            {"name": "s3", "delta": 0.5, "obstacles": [_box("c")]},
        ]
    )
    assert [[o.name for o in s.obstacles] for s in cur.resolved_stages()] == [["a"], ["a", "b"], ["b"], ["c"]]
    assert cur.resolved_stages()[0].obstacles[0].center_m == (0.0, 0.0, 0.05)  # rests on the table


def test_stage_object_contacts_carry_forward_field_by_field():
    cur = _cur(
        [
            {"name": "s0", "delta": 0.5},
            {"name": "s1", "delta": 0.5, "object": {"condim": 6}},
            {"name": "s2", "delta": 0.5, "object": {"friction": [0.5, 0.01, 0.001]}},
            {"name": "s3", "delta": 0.5},
        ]
    )
    got = [(s.object_condim, s.object_friction) for s in cur.resolved_stages()]
    assert got == [(None, None), (6, None), (6, (0.5, 0.01, 0.001)), (6, (0.5, 0.01, 0.001))]
    # a stage that changes only the cube's contacts is not "identical to the previous stage"
    warnings = [(p, m) for p, m, level in check_curriculum(cur) if "identical" in m]
    assert warnings == [("stages[3]", "stage 's3' is identical to the previous stage")]


def test_python_construction_rejects_unknown_removal():
    with pytest.raises(pydantic.ValidationError, match=r"stages\[1\]\.remove\[0\]: unknown obstacle 'zz'"):
        _cur([{"name": "s0", "delta": 0.5, "add": [_box("a")]}, {"name": "s1", "delta": 0.5, "remove": ["zz"]}])


def test_models_are_frozen():
    cur = _cur([{"name": "s0", "delta": 0.5}])
    with pytest.raises(pydantic.ValidationError):
        cur.episode_steps = 5


def test_covered_fraction_known_values():
    region = Region(x_m=(0.0, 1.0), y_m=(0.0, 1.0))
    half = Obstacle(name="h", size_m=(0.5, 2.0, 0.1), pos_m=(0.25, 0.5))
    assert covered_fraction(half, region) == pytest.approx(0.5)
    # a unit square turned 45 degrees about the region's corner covers a quarter-diamond: 0.5 * 0.5
    diamond = Obstacle(name="d", size_m=(1.0, 1.0, 0.1), pos_m=(0.0, 0.0), yaw_deg=45.0)
    assert covered_fraction(diamond, region) == pytest.approx(0.25)
    away = Obstacle(name="a", size_m=(0.1, 0.1, 0.1), pos_m=(3.0, 3.0))
    assert covered_fraction(away, region) == 0.0


def test_free_fraction_ignores_obstacles_above_the_cube():
    region = Region(x_m=(0.0, 0.1), y_m=(0.0, 0.1))
    lid = Obstacle(name="lid", size_m=(1.0, 1.0, 0.1), pos_m=(0.0, 0.0, 0.5))
    assert free_fraction([lid], region, margin_m=0.025, height_m=0.05) == 1.0
    floor = Obstacle(name="floor", size_m=(1.0, 1.0, 0.01), pos_m=(0.0, 0.0))
    assert free_fraction([floor], region, margin_m=0.025, height_m=0.05) == 0.0


def test_an_interval_may_be_a_point_but_not_reversed():
    assert Region(x_m=(0.1, 0.1), y_m=(0.0, 0.2)).x_m == (0.1, 0.1)
    with pytest.raises(pydantic.ValidationError, match=r"low 0\.2 is above high 0\.1"):
        Region(x_m=(0.2, 0.1), y_m=(0.0, 0.2))


def test_every_resolution_problem_is_reported_with_its_path():
    with pytest.raises(pydantic.ValidationError) as e:
        _cur([{"name": "s0", "delta": 0.5, "add": [_box("a")]},
              {"name": "s1", "delta": 0.5, "remove": ["zz"]},
              {"name": "s2", "delta": 0.5, "obstacles": [_box("c"), _box("c", 0.1)]}])
    text = str(e.value)
    assert ("stages[1].remove[0]: unknown obstacle 'zz' (present: a); "
            "stages[2].obstacles[1].name: duplicate obstacle name 'c'") in text
    with pytest.raises(pydantic.ValidationError, match=r"stages\[0\]\.remove\[0\]: unknown obstacle 'x' \(present: none\)"):
        _cur([{"name": "s0", "delta": 0.5, "remove": ["x"]}])
    with pytest.raises(pydantic.ValidationError, match=r"unknown obstacle 'x' \(present: a, b\)"):
        _cur([{"name": "s0", "delta": 0.5, "add": [_box("b"), _box("a", 0.1)]}, {"name": "s1", "delta": 0.5, "remove": ["x"]}])


def test_the_stages_start_from_the_cubes_own_contacts():
    from coher_kit.curriculum.models import ObjectSpec, Stage, resolve_stage_problems

    obj = ObjectSpec.model_validate({"region": {"x_m": [-0.1, 0.1], "y_m": [0.1, 0.2]}, "condim": 4,
                                     "friction": [0.9, 0.01, 0.001]})
    stages = (Stage.model_validate({"name": "s0", "delta": 0.5}),
              Stage.model_validate({"name": "s1", "delta": 0.5, "object": {"condim": 6}}))
    resolved, problems = resolve_stage_problems(stages, obj)
    assert problems == []
    assert [(s.object_condim, s.object_friction) for s in resolved] == [(4, (0.9, 0.01, 0.001)), (6, (0.9, 0.01, 0.001))]
    none, _ = resolve_stage_problems(stages[:1], None)
    assert (none[0].object_condim, none[0].object_friction) == (None, None)


def test_a_stage_sets_the_cubes_contacts_and_later_stages_keep_them():
    cur = _cur([{"name": "s0", "delta": 0.5},
                {"name": "s1", "delta": 0.5, "object": {"friction": [0.5, 0.005, 0.0001]}},
                {"name": "s2", "delta": 0.5, "object": {"condim": 6}},
                {"name": "s3", "delta": 0.5}])
    got = [(s.object_condim, s.object_friction) for s in cur.resolved_stages()]
    base = (cur.object.condim, cur.object.friction)
    assert got == [base, (base[0], (0.5, 0.005, 0.0001)), (6, (0.5, 0.005, 0.0001)), (6, (0.5, 0.005, 0.0001))]


def test_stage_index_takes_numbers_names_and_numeric_text():
    from coher_kit.curriculum.models import StageLookupError

    cur = _cur([{"name": "open", "delta": 0.5}, {"name": "wall", "delta": 0.5}, {"name": "s7", "delta": 0.5}])
    assert [cur.stage_index(x) for x in (0, 1, 2, "open", " wall ", "1", "+1", "s7")] == [0, 1, 2, 0, 1, 1, 1, 2]
    for bad, shown in ((3, "3"), (-1, "-1"), ("9", "9"), ("nope", "nope"), (True, "True")):
        with pytest.raises(StageLookupError) as e:
            cur.stage_index(bad)
        assert str(e.value) == f"no stage '{shown}' in curriculum 't' (stages: 0 open, 1 wall, 2 s7)"


def test_slug_keeps_file_name_characters_and_joins_the_rest():
    from coher_kit.curriculum.models import slug

    assert slug("Push-v1.2_a") == "Push-v1.2_a"
    assert slug("my stage / 2") == "my_stage_2"
    assert slug("é") == "_"


def test_a_curriculum_whose_checks_were_deferred_names_its_problems_when_its_stages_are_asked_for():
    """The loader builds the model with `defer_checks` (it reports the problems with file lines);
    asking such a model for its resolved stages raises them all, each with its path."""
    d = {"name": "t", "task": "push", "episode_steps": 10,
         "object": {"region": {"x_m": [-0.1, 0.1], "y_m": [0.1, 0.2]}},
         "goal": {"region": {"x_m": [-0.1, 0.1], "y_m": [-0.2, -0.1]}},
         "gripper": {"start_m": [0, 0, 0.1]},
         "stages": [{"name": "s0", "delta": 0.5, "remove": ["zz"]},
                    {"name": "s1", "delta": 0.5, "obstacles": [_box("c"), _box("c", 0.1)]}]}
    cur = Curriculum.model_validate(d, context={"defer_checks": True})
    with pytest.raises(ValueError) as e:
        cur.resolved_stages()
    assert str(e.value) == ("stages[0].remove[0]: unknown obstacle 'zz' (present: none); "
                            "stages[1].obstacles[1].name: duplicate obstacle name 'c'")
