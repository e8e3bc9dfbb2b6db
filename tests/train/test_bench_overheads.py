"""benchmarks/bench_overheads.py, run as a user runs it: each pair it times computes the same
numbers (checked before timing), and it writes its medians and ratios as JSON."""

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "benchmarks" / "bench_overheads.py"


def test_one_round_checks_every_pair_and_writes_the_medians(tmp_path):
    out = tmp_path / "bo.json"
    done = subprocess.run([sys.executable, str(SCRIPT), "--rounds", "1", "--out", str(out)], capture_output=True,
                          text=True, cwd=REPO, timeout=600)
    assert done.returncode == 0, done.stderr
    res = json.loads(out.read_text())
    assert res["same_numbers"] == {"adam": True, "linear": True, "env_copies": True}
    assert set(res["speedup_old_over_new"]) == {"adam", "linear_act", "linear_update", "env_copies"}
    assert all(v > 0 for v in res["speedup_old_over_new"].values())
    assert all(v > 0 for v in res["medians"].values()) and len(res["rounds"]["adam_new_ms"]) == 1
    assert "bench_overheads: old/new" in done.stdout
