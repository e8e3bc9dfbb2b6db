"""`train --difficulty auto` in the trainer: s reaches the env copies, the events, the metrics and
the checkpoints; a short real run from the command line."""

import csv
import json
from pathlib import Path

from typer.testing import CliRunner

from coher_kit.cli import app
from coher_kit.train.api import prepare_training
from coher_kit.train.trainer import EvalOutcome

ROOT = Path(__file__).resolve().parents[2]
CURRICULUM = ROOT / "curricula" / "reach_wall.yaml"
TINY = Path(__file__).parent / "fixtures" / "tiny.yaml"


def _scripted(trainer, successes: list[float]):
    """Replace the test rollouts by the given success rates, one per evaluation (the training
    episodes, updates, envs and scheduler are the real ones)."""
    todo = list(successes)

    def rollouts(stage, n, decide=None, seed=None):
        success = todo.pop(0)
        return EvalOutcome(success, n, round(success * n), n)

    trainer._test_rollouts = rollouts


def _events(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]


def _difficulties(run: Path) -> list[float]:
    with open(run / "metrics.csv", newline="") as f:
        return [float(r["difficulty"]) for r in csv.DictReader(f)]


def test_s_moves_with_the_evaluations_and_survives_a_resume(tmp_path):
    run = tmp_path / "run"
    trainer = prepare_training(CURRICULUM, run_dir=run, config=TINY, max_episodes=8, difficulty="auto")
    try:
        _scripted(trainer, [1.0, 1.0, 0.0, 1.0])  # evaluations at 2, 4, 6, 8 episodes
        result = trainer.run()
        assert result.state.stage == 1 and result.state.reason == "budget"
        assert (result.state.s, result.state.step) == (0.375, 0.125)
        assert list(trainer.rollouts.vec.call("difficulty")) == [0.375, 0.375]  # both worker copies
    finally:
        trainer.close()
    changes = [(e["episodes"], e["reason"], e["s_from"], e["s"]) for e in _events(run) if e["event"] == "difficulty"]
    assert changes == [(2, "raised", 0.0, 0.25), (4, "raised", 0.25, 0.5), (6, "collapsed", 0.5, 0.25),
                       (8, "raised", 0.25, 0.375)]
    assert _difficulties(run) == [0.0, 0.25, 0.5, 0.25]  # the s each evaluation measured

    again = prepare_training(CURRICULUM, run_dir=run, max_episodes=12, resume=True)
    try:
        assert again.cfg.difficulty == "auto" and (again.state.s, again.state.step) == (0.375, 0.125)
        _scripted(again, [1.0, 0.9])
        result = again.run()
        assert list(again.rollouts.vec.call("difficulty")) == [0.625, 0.625]
    finally:
        again.close()
    assert _difficulties(run) == [0.0, 0.25, 0.5, 0.25, 0.375, 0.5]
    assert result.state.s == 0.625 and result.state.passed_s == 0.5


def test_short_training_run_from_the_command_line(tmp_path):
    # tens of episodes on reach_wall's last stage, learning nothing yet: the run starts on the open
    # table (s = 0) and stays there below delta
    run = tmp_path / "run"
    r = CliRunner().invoke(app, ["train", str(CURRICULUM), "--difficulty", "auto", "--config", str(TINY),
                                 "--max-episodes", "10", "--run-dir", str(run), "--no-progress"])
    assert r.exit_code == 0, r.output
    assert "stopped at the budget on stage 1 'wall' at difficulty s = 0" in r.output
    assert _difficulties(run) == [0.0] * 5
    assert json.loads((run / "summary.json").read_text())["difficulty"] == 0.0


def test_bad_difficulty_values_and_methods_are_refused(tmp_path):
    r = CliRunner().invoke(app, ["train", str(CURRICULUM), "--difficulty", "fast", "--run-dir", str(tmp_path / "r")])
    assert r.exit_code == 2 and "'--difficulty'" in r.output and "'fast'" in r.output, r.output
    r = CliRunner().invoke(app, ["train", str(CURRICULUM), "--difficulty", "auto", "--method", "her",
                                 "--run-dir", str(tmp_path / "r"), "--no-progress"])
    assert r.exit_code == 1 and "difficulty: auto is for method coher (this run's method is her)" in r.output
    assert not (tmp_path / "r").exists()
