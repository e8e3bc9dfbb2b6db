"""`coher-kit curriculum generate`: the segment-box test, the blocked shares, the strategies, the file."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from coher_kit.cli import app
from coher_kit.curriculum.blocking import blocked_fractions, segments_hit_box
from coher_kit.curriculum.generate import add_order, generate
from coher_kit.curriculum.loader import check_file, load_curriculum
from coher_kit.curriculum.models import Obstacle
from coher_kit.curriculum.scaling import grown

ROOT = Path(__file__).resolve().parents[2]
SCHEMA_LINE = "# yaml-language-server: $schema=../schemas/curriculum.schema.json\n"


def final_of(shipped: str, folder: Path) -> Path:
    """A one-stage curriculum file: the shipped curriculum's last stage, resolved, as its only stage."""
    src = ROOT / "curricula" / f"{shipped}.yaml"
    raw = yaml.safe_load(src.read_text())
    last = load_curriculum(src).resolved_stages()[-1]
    stage = {"name": last.name, "delta": last.delta}
    if last.object_condim is not None and last.object_condim != (raw.get("object") or {}).get("condim"):
        stage["object"] = {"condim": last.object_condim}
    stage["obstacles"] = [o.model_dump(mode="json", exclude_defaults=True) for o in last.obstacles]
    raw["stages"] = [stage]
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{shipped}_final.yaml"
    path.write_text(SCHEMA_LINE + yaml.safe_dump(raw, sort_keys=False, default_flow_style=None))
    return path


def invoke(*args) -> object:
    return CliRunner().invoke(app, ["curriculum", "generate", *map(str, args)])


# --- the slab test ------------------------------------------------------------------------------


def test_segment_box_cases_by_hand():
    centre, half = np.zeros(3), np.array([0.1, 0.02, 0.05])
    seg = np.array
    cases = [  # (p0, p1, hits)
        (seg([-1, 0, 0]), seg([1, 0, 0]), True),  # straight through the middle
        (seg([0, -1, 0]), seg([0, 1, 0]), True),  # across the thin side
        (seg([0, -1, 0.06]), seg([0, 1, 0.06]), False),  # above the top
        (seg([0, -1, 0.05]), seg([0, 1, 0.05]), True),  # grazes the top face (closed box)
        (seg([-1, 0.03, 0]), seg([1, 0.03, 0]), False),  # parallel to the long side, outside
        (seg([-1, 0.01, 0]), seg([1, 0.01, 0]), True),  # parallel to it, inside
        (seg([0, -1, 0]), seg([0, -0.03, 0]), False),  # ends short of the box
        (seg([0, 0, 0]), seg([0.01, 0.01, 0]), True),  # wholly inside
        (seg([0.2, -1, 0]), seg([0.2, 1, 0]), False),  # beside the end
        (seg([0.09, -1, 0]), seg([0.11, 1, 0]), True),  # slanted, crosses y = 0 at x = 0.1: the end face
        (seg([-0.3, -0.5, 0]), seg([0.3, 0.5, 0]), True),  # diagonal in the plane
    ]
    p0 = np.stack([c[0] for c in cases]).astype(float)
    p1 = np.stack([c[1] for c in cases]).astype(float)
    assert segments_hit_box(p0, p1, centre, half).tolist() == [c[2] for c in cases]
    # reversed segments: the same answers
    assert segments_hit_box(p1, p0, centre, half).tolist() == [c[2] for c in cases]


def test_segment_box_yaw_turns_the_box():
    # a 0.2 x 0.02 bar turned by 90 degrees lies along y: a segment along x at y = 0.08 meets it
    # only when turned, one at x = 0.08 along y only when not
    centre, half = np.array([1.0, 2.0, 0.5]), np.array([0.1, 0.01, 0.05])
    along_x = (np.array([[0.5, 2.08, 0.5]]), np.array([[1.5, 2.08, 0.5]]))
    along_y = (np.array([[1.08, 1.5, 0.5]]), np.array([[1.08, 2.5, 0.5]]))
    assert not segments_hit_box(*along_x, centre, half, 0.0)[0]
    assert segments_hit_box(*along_y, centre, half, 0.0)[0]
    assert segments_hit_box(*along_x, centre, half, math.pi / 2)[0]
    assert not segments_hit_box(*along_y, centre, half, math.pi / 2)[0]


# --- blocked shares -----------------------------------------------------------------------------


def _middle_block_share_on_a_grid(points: int = 36) -> float:
    """The share for push's obstacle2 computed another way: a midpoint grid over cube (x, y) and
    goal (x, y), hit when the segment's x-range inside the widened wall's y-band meets its x-band.
    The band: y = -0.10 +- (0.01 + 0.025), x = 0 +- (0.10 + 0.025); every push segment crosses
    the whole band (cubes at y >= 0.15, goals at y <= -0.15), and both rest at the cube's height."""
    mid = lambda lo, hi: lo + (np.arange(points) + 0.5) * (hi - lo) / points  # noqa: E731
    cx, cy, gx, gy = np.meshgrid(mid(-0.15, 0.15), mid(0.15, 0.35), mid(-0.20, 0.20), mid(-0.35, -0.15), indexing="ij")
    x_at = lambda y: cx + (gx - cx) * (cy - y) / (cy - gy)  # noqa: E731
    a, b = x_at(-0.065), x_at(-0.135)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    return float(((hi >= -0.125) & (lo <= 0.125)).mean())


def test_push_blocked_shares_and_the_add_order_they_give(tmp_path):
    final = final_of("push", tmp_path)
    cur = load_curriculum(final)
    shares = blocked_fractions(cur, cur.resolved_stages()[0])
    # the middle block, hand-checked: the Monte Carlo estimate (standard error 0.0015) agrees with
    # an independent grid computation to well within 0.01
    assert shares["obstacle2"] == pytest.approx(_middle_block_share_on_a_grid(), abs=0.01)
    assert shares["obstacle2"] == pytest.approx(0.88, abs=0.01)
    # the two walls at y = +0.10 are mirror images: the same share, about 43%
    assert shares["obstacle0"] == pytest.approx(0.43, abs=0.01)
    assert shares["obstacle1"] == pytest.approx(shares["obstacle0"], abs=0.01)
    out = tmp_path / "push_add.yaml"
    generate(final, out, "add")
    text = out.read_text()
    comments = re.findall(r"^  # (.*)$", text, re.M)
    added = [re.search(r"(obstacle\d) added: blocks ([\d.]+)%", c) for c in comments[1:]]
    names = [m.group(1) for m in added]
    # least blocking first; the tied walls in the file's order; the middle block last, as the paper's Fig. 2
    assert names == ["obstacle0", "obstacle1", "obstacle2"]
    assert [float(m.group(2)) for m in added] == [round(100 * shares[n], 1) for n in names]
    stages = load_curriculum(out).resolved_stages()
    assert [[o.name for o in s.obstacles] for s in stages] == [[], ["obstacle0"], ["obstacle0", "obstacle1"],
                                                               ["obstacle0", "obstacle1", "obstacle2"]]


def test_add_order_least_first_with_ties_in_file_order():
    assert add_order(["a", "b", "c"], [0.5, 0.2, 0.3]) == [1, 2, 0]
    assert add_order(["a", "b", "c"], [0.305, 0.3, 0.9]) == [0, 1, 2]  # a and b tied (within 0.01)
    assert add_order(["a", "b"], [0.32, 0.3]) == [1, 0]


# --- the growth rule ----------------------------------------------------------------------------


def test_grown_low_obstacles_lengthen_about_their_centre_and_tall_ones_rise_from_their_bottom():
    low = Obstacle(name="w", size_m=(0.02, 0.20, 0.10), pos_m=(0.1, 0.0))
    g = grown(low, 0.25, 0.025)
    assert g.size_m == pytest.approx((0.02, 0.05, 0.10)) and g.pos_m == (0.1, 0.0)
    tall = Obstacle(name="t", size_m=(0.2, 0.02, 0.9), pos_m=(0.15, -0.1, 0.45))
    g = grown(tall, 0.5, 0.025)
    assert g.size_m == pytest.approx((0.2, 0.02, 0.45)) and g.pos_m == pytest.approx((0.15, -0.1))  # rests on the table
    shelf = Obstacle(name="s", size_m=(0.2, 0.02, 0.2), pos_m=(0.0, 0.0, 0.3))  # bottom 0.2 m above the table
    g = grown(shelf, 0.5, 0.025)
    assert g.center_m[2] - g.size_m[2] / 2 == pytest.approx(0.2) and g.size_m[2] == pytest.approx(0.1)
    assert grown(tall, 0.0, 0.025) is None and grown(tall, 1.0, 0.025) is tall
    with pytest.raises(ValueError, match=r"in \[0, 1\]"):
        grown(tall, 1.5, 0.025)


# --- generated files ----------------------------------------------------------------------------


@pytest.mark.parametrize("shipped", ["push", "pick_and_place", "reach_wall", "panda_push"])
@pytest.mark.parametrize("strategy", ["add", "grow", "ramp"])
def test_generated_files_validate_end_on_the_input_stage_and_say_how_each_stage_was_made(tmp_path, shipped, strategy):
    final = final_of(shipped, tmp_path)
    out = tmp_path / "out" / f"{strategy}.yaml"
    generate(final, out, strategy)
    cur, problems = check_file(out)  # the project's own validator
    assert cur is not None, [p.format() for p in problems]
    given = load_curriculum(final).resolved_stages()[0]
    stages = cur.resolved_stages()
    assert stages[-1].model_copy(update={"index": 0}) == given
    assert stages[0].obstacles == () and len(stages) >= 2
    assert {s.delta for s in stages} == {given.delta}
    assert all(s.object_condim == given.object_condim for s in stages)  # the final cube's contacts throughout
    text = out.read_text()
    assert text.count("\n  # ") == len(stages)  # one comment per stage, right before it
    assert all(line.startswith("  - name:") for line in re.findall(r"(?<=  # ).*\n(.*)", text))
    assert text.startswith("# yaml-language-server: $schema=../../schemas/curriculum.schema.json\n")
    raw_in, raw_out = yaml.safe_load(final.read_text()), yaml.safe_load(text)
    assert raw_out["name"] == f"{raw_in['name']}_{strategy}"
    assert {k: v for k, v in raw_out.items() if k not in ("name", "stages")} == \
        {k: v for k, v in raw_in.items() if k not in ("name", "stages")}
    assert raw_out["stages"][-1] == raw_in["stages"][0]


def test_grow_and_ramp_stage_sizes(tmp_path):
    final = final_of("pick_and_place", tmp_path)
    generate(final, tmp_path / "grow.yaml", "grow", n_stages=5)
    stages = load_curriculum(tmp_path / "grow.yaml").resolved_stages()
    heights = [[o.size_m[2] for o in s.obstacles] for s in stages]
    assert heights[0] == [] and heights[-1] == [0.5, 0.3, 0.9]
    for i in (1, 2, 3):
        assert heights[i] == pytest.approx([0.5 * i / 4, 0.3 * i / 4, 0.9 * i / 4], abs=1e-6)
    generate(final, tmp_path / "ramp.yaml", "ramp")
    ramp = load_curriculum(tmp_path / "ramp.yaml").resolved_stages()
    # add's order (obstacle0, obstacle2, obstacle1): each enters at half height, full at the next stage
    assert [{o.name: round(o.size_m[2], 6) for o in s.obstacles} for s in ramp] == [
        {}, {"obstacle0": 0.25}, {"obstacle0": 0.5, "obstacle2": 0.45},
        {"obstacle0": 0.5, "obstacle1": 0.15, "obstacle2": 0.9}, {"obstacle0": 0.5, "obstacle1": 0.3, "obstacle2": 0.9}]


def test_generation_is_deterministic_and_the_seed_is_an_option(tmp_path):
    final = final_of("push", tmp_path)
    for strategy in ("add", "grow", "ramp"):
        a, b = tmp_path / "a" / "g.yaml", tmp_path / "b" / "g.yaml"
        generate(final, a, strategy)
        generate(final, b, strategy)
        assert a.read_bytes() == b.read_bytes()
    generate(final, tmp_path / "c" / "g.yaml", "grow", seed=1)
    assert (tmp_path / "c" / "g.yaml").read_bytes() != (tmp_path / "a" / "g.yaml").read_bytes()


def test_a_generated_file_compiles(tmp_path):
    from coher_kit.sim.compiler import compile_all
    from coher_kit.sim.export import model_from_root

    final = final_of("push", tmp_path)
    generate(final, tmp_path / "ramp.yaml", "ramp")
    cur = load_curriculum(tmp_path / "ramp.yaml")
    models = [model_from_root(root) for root in compile_all(cur)]
    assert [sum(m.geom(i).name.startswith("obstacle") for i in range(m.ngeom)) for m in models] == [0, 1, 2, 3, 3]


# --- the command line ---------------------------------------------------------------------------


def test_command_writes_the_file_and_refuses_bad_options_with_exit_2(tmp_path):
    final = final_of("push", tmp_path)
    before = final.read_bytes()
    out = tmp_path / "g.yaml"
    r = invoke(final, "--out", out, "--strategy", "grow", "--stages", "3")
    assert r.exit_code == 0 and f"wrote {out}" in r.output
    assert len(load_curriculum(out).stages) == 3
    for args, message in [
        (["--strategy", "shrink"], "--strategy: unknown strategy 'shrink' (choose add, grow, ramp)"),
        (["--stages", "1"], "--stages: a generated curriculum has at least 2 stages"),
        (["--stages", "5"], "--stages: add makes 2 to 4 stages for 3 obstacle(s)"),
        (["--strategy", "ramp", "--stages", "4"], "--stages: ramp makes 5 stages for 3 obstacle(s)"),
        (["--seed", "-1"], "--seed: must be 0 or more, got -1"),
    ]:
        r = invoke(final, "--out", tmp_path / "x.yaml", *args)
        assert r.exit_code == 2 and message in r.output and len(r.output.strip().splitlines()) == 1, r.output
    assert not (tmp_path / "x.yaml").exists()
    r = invoke(final, "--out", final)
    assert r.exit_code == 2 and "is the input file" in r.output
    assert final.read_bytes() == before


def test_command_refuses_a_curriculum_that_is_not_one_final_stage(tmp_path):
    r = invoke(ROOT / "curricula/push.yaml", "--out", tmp_path / "g.yaml")
    assert r.exit_code == 1 and "stages: has 4 stages; generate takes a curriculum with exactly one stage" in r.output
    assert len(r.output.strip().splitlines()) == 1
    raw = yaml.safe_load((ROOT / "curricula/push.yaml").read_text())
    for stages, message in [([], "stages: has 0 stages"), ([{"name": "open", "delta": 0.9, "obstacles": []}],
                                                            "the final stage has no obstacles")]:
        path = tmp_path / "one.yaml"
        path.write_text(yaml.safe_dump({**raw, "stages": stages}))
        r = invoke(path, "--out", tmp_path / "g.yaml")
        assert r.exit_code == 1 and message in r.output and len(r.output.strip().splitlines()) == 1, r.output
    bad = tmp_path / "bad.yaml"
    bad.write_text(final_of("push", tmp_path).read_text().replace("delta: 0.9", "delta: 1.9"))
    r = invoke(bad, "--out", tmp_path / "g.yaml")
    assert r.exit_code == 1 and re.search(rf"{re.escape(str(bad))}:\d+: stages\[0\]\.delta: ", r.output), r.output
    assert not (tmp_path / "g.yaml").exists()


@pytest.mark.parametrize("task", ["push", "pick_and_place"])
def test_the_final_files_are_the_shipped_last_stages(task):
    given = load_curriculum(ROOT / "curricula" / f"{task}.yaml").resolved_stages()[-1]
    assert load_curriculum(ROOT / "curricula/final" / f"{task}.yaml").resolved_stages() == (given.model_copy(update={"index": 0}),)


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "curricula/generated").glob("*.yaml")))
def test_committed_generated_curricula_are_current(tmp_path, name):
    task, strategy = name.removesuffix(".yaml").rsplit("_", 1)
    (tmp_path / "final").mkdir()
    (tmp_path / "final" / f"{task}.yaml").write_bytes((ROOT / "curricula/final" / f"{task}.yaml").read_bytes())
    out = tmp_path / "generated" / name
    generate(tmp_path / "final" / f"{task}.yaml", out, strategy)
    assert out.read_bytes() == (ROOT / "curricula/generated" / name).read_bytes(), \
        "curricula/generated/ is stale: refresh it with `bash scripts/generate_curricula.sh`"
