"""benchmarks/bench_update_flops.py: its flop count from the layer shapes is the profiler's, and it writes its JSON."""

import importlib.util
import json
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_update_flops.py"
spec = importlib.util.spec_from_file_location("bench_update_flops", SCRIPT)
bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)


def test_the_shape_count_is_what_the_profiler_counts_for_other_sizes_too(monkeypatch):
    # the count is derived, not a constant: other layer sizes, batch and dimensions agree as well
    sizes = dict(OBS=10, GOAL=2, ACT=3, BATCH=32, HIDDEN=(64, 48))
    for k, v in sizes.items():
        monkeypatch.setattr(bench, k, v)
    agent = bench._agent(False)
    try:
        agent.update_normalizer(bench._batch())
        prof = bench.profiled(agent, bench._batch(), 2)
    finally:
        agent.close()
    shapes = bench.counted_flops(32, 10, 2, 3, (64, 48))
    assert prof["flops_per_update"] == shapes
    assert shapes == 2 * 32 * (  # by hand: actor 12-64-48-3, critic 15-64-48-1
        2 * (12 * 64 + 64 * 48 + 48 * 3) + 3 * (15 * 64 + 64 * 48 + 48 * 1)  # forward
        + (15 * 64 + 64 * 48 + 48 * 1) + (64 * 48 + 48 * 1)  # critic loss
        + (15 * 64 + 64 * 48 + 48 * 1) + (12 * 64 + 64 * 48 + 48 * 3) + (64 * 48 + 48 * 3))  # actor loss
    assert 0.0 < prof["matmul_share"] <= 1.0


def test_one_round_writes_the_json_and_the_summary_line(tmp_path, capsys):
    out = tmp_path / "f.json"
    res = bench.main(["--rounds", "1", "--out", str(out)])
    assert res["profiler_agrees"] and res["flops_per_update"] == bench.counted_flops() == 705_953_792
    saved = json.loads(out.read_text())
    assert saved["two_threads_speedup"] == res["two_threads_speedup"] > 0
    assert len(saved["rounds"]["update_1thread_ms"]) == 1 and saved["medians"]["reference_gflops"] > 0
    assert "bench_update_flops: 706 Mflop per update" in capsys.readouterr().out
    from coher_kit.train.runtime.kernels import onednn_available

    if onednn_available():  # the oneDNN kernels timed beside the default ones, round by round
        assert len(saved["rounds"]["update_1thread_onednn_ms"]) == 1 and saved["onednn_speedup_1thread"] > 0
        assert saved["medians"]["reference_onednn_gflops"] > 0 and saved["onednn_speedup_2threads"] > 0


def test_a_count_that_disagrees_stops_before_timing(monkeypatch, tmp_path):
    monkeypatch.setattr(bench, "counted_flops", lambda: 1)
    with pytest.raises(SystemExit, match="the profiler counts 705953792 flops per update, the layer shapes 1"):
        bench.main(["--rounds", "1", "--out", str(tmp_path / "f.json")])
    assert not (tmp_path / "f.json").exists()
