"""benchmarks/bench_train.py: the CPU time behind the two-core ceiling it reports."""

import importlib.util
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_train.py"
spec = importlib.util.spec_from_file_location("bench_train", SCRIPT)
bench_train = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench_train)

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")


def spin(cpu_seconds: float) -> None:
    """Busy until this process has used `cpu_seconds` more CPU (whatever else the machine runs)."""
    end = time.process_time() + cpu_seconds
    while time.process_time() < end:
        pass


def test_cpu_seconds_counts_this_process_busy_but_not_asleep():
    before = bench_train.cpu_seconds(os.getpid())
    used = bench_train.cpu_meter([os.getpid()])
    spin(0.4)
    busy = bench_train.cpu_seconds(os.getpid()) - before
    busy_meter = used()
    time.sleep(0.4)
    asleep = bench_train.cpu_seconds(os.getpid()) - before - busy
    assert 0.38 <= busy <= 0.6
    assert 0.38 <= busy_meter <= 0.6
    assert asleep < 0.05


def test_cpu_seconds_of_another_process_and_of_a_missing_one():
    code = ("import time\nend = time.process_time() + 0.5\nwhile time.process_time() < end: pass\n"
            "print('spun', flush=True)\ninput()")
    child = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline() == "spun\n"  # 0.5 s of CPU used; now it waits on its stdin
        used = bench_train.cpu_seconds(child.pid)
        assert 0.48 <= used <= 2.0  # the loop plus the interpreter's start-up
        assert bench_train._cpu_total([os.getpid(), child.pid]) >= used
    finally:
        child.communicate("\n", timeout=10)
    assert bench_train.cpu_seconds(child.pid) is None  # reaped: no /proc entry
    assert bench_train._cpu_total([os.getpid(), child.pid]) is None


def test_cpu_meter_gives_none_when_a_process_is_missing():
    assert bench_train.cpu_meter([os.getpid(), 2**22 + 12345])() is None


def test_floor_is_the_products_at_the_reference_rate_plus_the_episodes_over_the_cores():
    run = {"updates": 800, "flops_per_update": 705_953_792, "collector_cpu_s": 2.0}
    # 800 x 0.706 Gflop at 100 Gflop/s = 5.648 s of products, + 2 s of episodes, on 2 cores
    assert bench_train.floor_s(run, 100.0, 2) == pytest.approx((5.6476303 + 2.0) / 2)
    assert bench_train.floor_s(run, 200.0, 2) < bench_train.floor_s(run, 100.0, 2)
    assert bench_train.floor_s(run, 100.0, 4) == pytest.approx(bench_train.floor_s(run, 100.0, 2) / 2)


def test_update_flops_are_the_shape_count_of_bench_update_flops():
    assert bench_train.update_flops(256, 25, 3, 4, (256, 256, 256)) == 705_953_792
    assert bench_train.update_flops(32, 10, 2, 3, (64, 48)) < bench_train.update_flops(64, 10, 2, 3, (64, 48))


def test_a_short_process_collector_run_reports_the_collector_share_and_the_update_flops():
    curriculum = SCRIPT.parents[1] / "curricula" / "push.yaml"
    run = bench_train.run_ours(curriculum, episodes=2, warmup=50, batches=2, num_envs=1, overlap=True,
                               collector="process")
    assert run["updates"] == 4 and run["env_steps"] == 3 * 100  # push: 100 steps, one of them warm-up
    assert run["flops_per_update"] == 705_953_792  # push: observation 25, goal 3, action 4; 3 x 256, batch 256
    # the collector played 300 steps (and the test round): some CPU, and part of the whole run's
    assert 0.0 < run["collector_cpu_s"] <= run["cpu_s"]
    thread = bench_train.run_ours(curriculum, episodes=2, warmup=50, batches=2, num_envs=1, overlap=True)
    assert "collector_cpu_s" not in thread and "flops_per_update" not in thread
