"""coher_kit.perf: processes' CPU time, one update's flops from the layer shapes, the products' floor."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from coher_kit import perf

needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")


def spin(cpu_seconds: float) -> None:
    """Busy until this process has used `cpu_seconds` more CPU (whatever else the machine runs)."""
    end = time.process_time() + cpu_seconds
    while time.process_time() < end:
        pass


@needs_proc
def test_cpu_seconds_counts_this_process_busy_but_not_asleep():
    before = perf.cpu_seconds(os.getpid())
    used = perf.cpu_meter([os.getpid()])
    spin(0.4)
    busy = perf.cpu_seconds(os.getpid()) - before
    busy_meter = used()
    time.sleep(0.4)
    asleep = perf.cpu_seconds(os.getpid()) - before - busy
    assert 0.38 <= busy <= 0.6
    assert 0.38 <= busy_meter <= 0.6
    assert asleep < 0.05


@needs_proc
def test_cpu_seconds_of_another_process_and_of_a_missing_one():
    code = ("import time\nend = time.process_time() + 0.5\nwhile time.process_time() < end: pass\n"
            "print('spun', flush=True)\ninput()")
    child = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline() == "spun\n"  # 0.5 s of CPU used; now it waits on its stdin
        used = perf.cpu_seconds(child.pid)
        assert 0.48 <= used <= 2.0  # the loop plus the interpreter's start-up
        assert perf.cpu_total([os.getpid(), child.pid]) >= used
    finally:
        child.communicate("\n", timeout=10)
    assert perf.cpu_seconds(child.pid) is None  # reaped: no /proc entry
    assert perf.cpu_total([os.getpid(), child.pid]) is None


@needs_proc
def test_cpu_meter_gives_none_when_a_process_is_missing():
    assert perf.cpu_meter([os.getpid(), 2**22 + 12345])() is None


def test_floor_is_the_products_at_the_reference_rate_plus_the_episodes_over_the_cores():
    # 800 x 0.706 Gflop at 100 Gflop/s = 5.648 s of products, + 2 s of episodes, on 2 cores
    assert perf.products_floor_s(800, 705_953_792, 2.0, 100.0, 2) == pytest.approx((5.6476303 + 2.0) / 2)
    assert perf.products_floor_s(800, 705_953_792, 2.0, 200.0, 2) < perf.products_floor_s(800, 705_953_792, 2.0, 100.0, 2)
    assert perf.products_floor_s(800, 705_953_792, 2.0, 100.0, 4) == pytest.approx(
        perf.products_floor_s(800, 705_953_792, 2.0, 100.0, 2) / 2)


def test_update_flops_are_the_count_by_hand_for_any_sizes():
    assert perf.update_flops(256, 25, 3, 4, (256, 256, 256)) == 705_953_792  # push's networks
    assert perf.update_flops(32, 10, 2, 3, (64, 48)) == 2 * 32 * (  # by hand: actor 12-64-48-3, critic 15-64-48-1
        2 * (12 * 64 + 64 * 48 + 48 * 3) + 3 * (15 * 64 + 64 * 48 + 48 * 1)  # forward
        + (15 * 64 + 64 * 48 + 48 * 1) + (64 * 48 + 48 * 1)  # critic loss
        + (15 * 64 + 64 * 48 + 48 * 1) + (12 * 64 + 64 * 48 + 48 * 3) + (64 * 48 + 48 * 3))  # actor loss
    assert perf.update_flops(32, 10, 2, 3, (64, 48)) < perf.update_flops(64, 10, 2, 3, (64, 48))


def test_a_random_batch_is_a_one_step_batch_the_agent_updates_on():
    import numpy as np
    import torch

    from coher_kit.train.config import TrainConfig
    from coher_kit.train.ddpg import DDPGAgent

    b = perf.random_batch(np.random.default_rng(0), 16, 5, 2, 3, gamma=0.9)
    assert b.o.shape == (16, 5) and b.g.shape == (16, 2) and b.a.shape == (16, 3) and b.o2.shape == (16, 5)
    assert (b.o_next == b.o2).all() and (b.discount == np.float32(0.9)).all() and (b.steps == 1).all()
    assert (b.r == -1).all() and (np.abs(b.a) <= 1).all()
    torch.manual_seed(0)
    agent = DDPGAgent(5, 2, 3, TrainConfig(hidden_sizes=(8,), batch_size=16), torch.device("cpu"))
    try:
        agent.update_normalizer(b)
        losses = agent.update(b)
    finally:
        agent.close()
    assert all(np.isfinite(v) for v in losses.values())
