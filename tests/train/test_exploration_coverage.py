"""benchmarks/exploration_coverage.py: pink noise carries a still policy's gripper farther."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

from exploration_coverage import coverage  # noqa: E402


def test_pink_noise_takes_the_gripper_farther_than_white_noise():
    res = coverage(ROOT / "curricula" / "push.yaml", 20, [0.0, 1.0])
    white, pink = res["0.0"], res["1.0"]
    assert white["episodes"] == pink["episodes"] == 20
    # seeded, computed once (2026-12-24): white noise never reaches the cube, pink moves it in 1 of 20
    assert (white["cube_moved_share"], pink["cube_moved_share"]) == (0.0, 0.05)
    # N(0, 0.2) per step averages out over an episode; the same spread as 1/f noise drifts
    assert pink["gripper_excursion_median_m"] > 1.2 * white["gripper_excursion_median_m"]
    assert coverage(ROOT / "curricula" / "push.yaml", 20, [1.0])["1.0"] == pink  # seeded: the same again
