"""benchmarks/bench_overheads.py: each pair it times computes the same numbers, and it writes its JSON."""

import importlib.util
import json
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_overheads.py"
spec = importlib.util.spec_from_file_location("bench_overheads", SCRIPT)
bench_overheads = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench_overheads)


def test_one_round_checks_every_pair_and_writes_the_medians(tmp_path, capsys):
    out = tmp_path / "bo.json"
    res = bench_overheads.main(["--rounds", "1", "--out", str(out)])
    assert res["same_numbers"] == {"adam": True, "linear": True, "env_copies": True}
    assert json.loads(out.read_text())["speedup_old_over_new"] == res["speedup_old_over_new"]
    assert set(res["speedup_old_over_new"]) == {"adam", "linear_act", "linear_update", "env_copies"}
    assert all(v > 0 for v in res["medians"].values()) and len(res["rounds"]["adam_new_ms"]) == 1
    assert "bench_overheads: old/new" in capsys.readouterr().out


def test_timing_the_old_forward_puts_the_library_forward_back():
    from coher_kit.train import networks

    library_forward = networks.MLP.forward
    with bench_overheads.module_call_forwards():
        assert networks.MLP.forward is bench_overheads.module_call_forward
    assert networks.MLP.forward is library_forward
    bench_overheads.run(1, updates=1, acts=2, steps=2)
    assert networks.MLP.forward is library_forward


def test_a_pair_that_differs_is_caught_before_timing(monkeypatch):
    real = bench_overheads.module_call_forward
    monkeypatch.setattr(bench_overheads, "module_call_forward", lambda self, x: real(self, x) * (1 + 1e-6))
    assert bench_overheads.same_numbers()["linear"] is False
