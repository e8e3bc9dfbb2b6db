"""benchmarks/bench_update_flops.py, run as a user runs it: the profiler's flop count equals the
layer shapes' (coher_kit.perf.update_flops), and it writes its JSON and summary line."""

import json
import subprocess
import sys
from pathlib import Path

from coher_kit.perf import update_flops

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "benchmarks" / "bench_update_flops.py"


def run(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True,
                          cwd=REPO, timeout=600)


def test_one_round_writes_the_json_and_the_summary_line(tmp_path):
    out = tmp_path / "f.json"
    done = run("--rounds", "1", "--out", out)
    assert done.returncode == 0, done.stderr
    saved = json.loads(out.read_text())
    assert saved["profiler_agrees"] is True
    assert saved["flops_per_update"] == update_flops(256, 25, 3, 4, (256, 256, 256)) == 705_953_792
    assert saved["two_threads_speedup"] > 0 and 0.0 < saved["medians"]["matmul_share"] <= 1.0
    assert len(saved["rounds"]["update_1thread_ms"]) == 1 and saved["medians"]["reference_gflops"] > 0
    assert "bench_update_flops: 706 Mflop per update" in done.stdout
    if "update_1thread_onednn_ms" in saved["rounds"]:  # torch with oneDNN: its kernels timed beside the default
        assert len(saved["rounds"]["update_1thread_onednn_ms"]) == 1 and saved["onednn_speedup_1thread"] > 0
        assert saved["medians"]["reference_onednn_gflops"] > 0 and saved["onednn_speedup_2threads"] > 0


def test_a_bad_round_count_is_a_usage_error_and_writes_nothing(tmp_path):
    done = run("--rounds", "0", "--out", tmp_path / "f.json")
    assert done.returncode == 2 and "--rounds must be at least 1" in done.stderr
    assert not (tmp_path / "f.json").exists()
