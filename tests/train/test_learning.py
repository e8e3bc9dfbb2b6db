"""A real learning test: COHER passes every stage of the demo curriculum within a fixed budget."""

import json
from pathlib import Path

import pytest

from coher_kit.train.api import evaluate_run, prepare_training
from coher_kit.train.runtime.kernels import onednn_available

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
@pytest.mark.parametrize(("precision", "n_step", "n_step_max", "share", "radius", "kernel"),
                         [("fp32", 1, False, 0.0, 1.0, "blas"), ("bf16", 1, False, 0.0, 1.0, "blas"),
                          ("fp32", 1, False, 0.0, 1.0, "onednn"), ("fp32", 3, False, 0.0, 1.0, "blas"),
                          ("fp32", 3, True, 0.0, 1.0, "blas"), ("fp32", 3, False, 0.5, 1.0, "blas"),
                          ("fp32", 3, False, 0.5, 0.8, "blas")])
def test_coher_passes_every_stage_of_reach_wall(tmp_path, precision, n_step, n_step_max, share, radius, kernel):
    # the fixture's settings, in fp32 or with bfloat16 products, in oneDNN's fp32 kernels, 1- or
    # 3-step targets, a current-stage share, a training reward radius of 0.8 of the success radius
    if kernel == "onednn" and not onednn_available():
        pytest.skip("this torch build has no oneDNN")
    config = tmp_path / "learn.yaml"
    config.write_text((Path(__file__).parent / "fixtures" / "learn.yaml").read_text()
                      + f"precision: {precision}\nn_step: {n_step}\nn_step_max: {str(n_step_max).lower()}\n"
                      + f"current_stage_share: {share}\nreward_threshold_scale: {radius}\ncpu_linear: {kernel}\n")
    trainer = prepare_training(ROOT / "curricula" / "reach_wall.yaml", run_dir=tmp_path / "run", config=config)
    try:
        result = trainer.run()
    finally:
        trainer.close()
    assert result.solved, result.metrics[-5:]
    assert [(s.from_stage, s.to_stage) for s in result.shifts] == [(0, 1), (1, None)]
    # the saved policy, played on 20 tasks the run's evaluations never drew (another seed), reaches
    # over the wall: an untrained policy succeeds on none; the run passed on 20 rollouts at >= 0.8
    assert evaluate_run(tmp_path / "run", stage=1, episodes=20, seed=777)["success"] >= 0.6
    events = [json.loads(x) for x in (tmp_path / "run" / "events.jsonl").read_text().splitlines()]
    assert [e["episodes"] for e in events] == [s.episodes for s in result.shifts]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["result"] == "passed" and summary["episodes"] == result.state.episodes
