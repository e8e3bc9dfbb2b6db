"""Where the wall time goes: the part clock, and timing.json of a real run (kept over a resume)."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import pytest
from typer.testing import CliRunner

from coher_kit.cli import app
from coher_kit.train.timing import PARTS, PartClock, wall_by_stage

ROOT = Path(__file__).resolve().parents[2]
TINY = Path(__file__).parent / "fixtures" / "tiny.yaml"


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_spans_add_up_per_stage_and_part_and_nested_ones_count_once():
    fake = FakeClock()
    clock = PartClock(clock=fake)
    with clock.part(0, "acting"):
        fake.t += 2.0
        with clock.part(0, "updates"):  # inside acting (the process collector): acting's time
            fake.t += 1.0
    with clock.part(0, "updates"):
        fake.t += 0.5
    with clock.part(1, "evaluation"):
        fake.t += 4.0
    assert clock.seconds == {0: {"acting": 3.0, "updates": 0.5}, 1: {"evaluation": 4.0}}
    table = clock.table(["open", "wall"], {0: 4.0, 1: 4.0})
    assert table["stages"][0]["parts"]["other"] == 0.5 and table["stages"][1]["parts"]["other"] == 0.0
    assert table["total"]["seconds"] == 8.0 and table["total"]["share"]["evaluation"] == 0.5
    assert set(table["stages"][0]["parts"]) == {*PARTS, "other"}
    with pytest.raises(ValueError, match="unknown part 'sleeping'"):
        with clock.part(0, "sleeping"):
            pass


def test_another_threads_spans_are_not_counted():
    fake = FakeClock()
    clock = PartClock(clock=fake)

    def learner():
        with clock.part(0, "updates"):
            fake.t += 1.0

    t = threading.Thread(target=learner)
    t.start()
    t.join()
    assert clock.seconds == {}
    restored = PartClock(json.loads(json.dumps(PartClock({0: {"acting": 1.5}}).state_dict())))
    assert restored.seconds == {0: {"acting": 1.5}}


def test_wall_by_stage_takes_each_evaluations_interval():
    rows = [{"stage": 0, "wall_s": 10.0}, {"stage": 0, "wall_s": 25.0}, {"stage": 1, "wall_s": 40.0}]
    assert wall_by_stage(rows) == {0: 25.0, 1: 15.0}


def test_a_run_writes_where_its_time_went_and_a_resume_goes_on_counting(tmp_path):
    run = tmp_path / "run"
    args = ["train", str(ROOT / "curricula" / "reach_wall.yaml"), "--config", str(TINY), "--no-progress",
            "--run-dir", str(run)]
    assert CliRunner().invoke(app, [*args, "--max-episodes", "8"]).exit_code == 0
    first = json.loads((run / "timing.json").read_text())
    summary = json.loads((run / "summary.json").read_text())
    parts = first["total"]["parts"]
    assert parts["acting"] > 0 and parts["updates"] > 0 and parts["evaluation"] > 0 and parts["checkpoints"] > 0
    assert parts["hgg"] > 0  # the fast recipe (the default): HGG selects the first stage's goals
    metrics_wall = float((run / "metrics.csv").read_text().splitlines()[-1].split(",")[11])
    assert first["total"]["seconds"] == pytest.approx(metrics_wall, rel=0.02, abs=0.05)
    assert summary["episodes"] == 8
    r = CliRunner().invoke(app, [*args, "--max-episodes", "16", "--resume"])
    assert r.exit_code == 0, r.output
    second = json.loads((run / "timing.json").read_text())
    for p in ("acting", "updates", "evaluation"):
        assert second["total"]["parts"][p] > first["total"]["parts"][p]
