"""Mutation score of the core modules: how many planted one-line bugs their own tests catch.

Each core module is mutated on its own (mutmut 3 changes one operator, constant, argument or
name at a time) and only the test files that cover it are run against each mutant. A mutant is
*killed* when a test fails, *survived* when all pass (also when no test reaches it), *timed out*
when its tests run past mutmut's limit of CPU time (2 x the target's `timeout_multiplier` x their
clean time plus a second; 30x by default, 8x for env, whose tests take half a minute and whose
mutants may loop for ever). mutmut's timeouts are not reliable under load (a mutant whose tests
pass can be reported as one), so every timed-out or unclassified mutant is checked again: applied
to the scratch copy's source (mutmut's own `apply_mutant`, which replaces the whole function) and
all the target's test files run once in a fresh pytest under a wall-clock limit (5 x their clean
time, at least a minute). That run's verdict replaces mutmut's: failing tests or a collection error
(pytest's exit 1 or 2) kill it, passing tests make it a survivor, the limit a timeout (apart, not in
the score); any other exit (a crash, a kill) and a mutant that cannot be applied are 'other', with
the reason, not scored. Each rechecked row keeps mutmut's verdict and the first failing test.
Score = killed / (killed + survived), with the mutants listed in ``EQUIVALENT`` (a change that no
caller can observe, each with its reason) left out of both.

Why mutmut 3 (3.8.1 here): it is maintained, installs from PyPI with pure-Python dependencies, and
it runs each mutant in a process forked from one that has already imported torch, MuJoCo and the
tests (mutation switching through trampolines), so a mutant costs its covering tests' run time
and not a fresh pytest start-up (about 3 s here with torch and MuJoCo): a module of ~400 mutants
takes minutes on one core. It also selects, per mutated function, only the tests that call it.
cosmic-ray starts a new test process per mutant (too slow for an hour here); pytest-gremlins is a
younger project with the same switching design. mutmut copies the package and the tests into a
scratch folder and mutates the copy, so the checkout is never modified.

The package is taken from where ``coher_kit`` is installed (an editable install or a checkout
with the package on the path); its ``tests/`` and data folders must sit beside it.

Run (``pip install -e '.[bench]'``; one core, minutes per module on an idle machine, an hour
under load; ``--modules`` takes the short names below):
    nice -n 19 python benchmarks/bench_mutation.py [--modules replay,checks] [--out FILE]
Results merge into ``benchmarks/results/bench_mutation.json`` (modules not rerun keep theirs).
After adding tests, ``--survivors`` reruns only the mutants a module's results left alive (valid
while its source file is unchanged, checked by hash): a whole module under load takes an hour here.
"""

from __future__ import annotations

import argparse
import ast
import datetime as _dt
import fnmatch
import hashlib
import importlib.metadata
import importlib.util
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results" / "bench_mutation.json"
DATA_DIRS = ("curricula", "scenes", "schemas")


@dataclass(frozen=True)
class Target:
    """One module to mutate, the tests that cover it, and (for large modules) which functions."""

    name: str
    path: str  # inside the package, e.g. "train/replay.py"
    tests: tuple[str, ...]
    functions: tuple[str, ...] = ()  # qualified names ("Class.method", "func"); empty: all
    note: str = ""
    # mutmut stops a mutant's tests after (their clean time + 1 s) x this x 2 of CPU time (its
    # default 15); lower where the tests take many seconds and some mutants loop for ever
    timeout_multiplier: float = 15.0


# In order of importance: a run that has to stop early measures the first ones.
TARGETS: tuple[Target, ...] = (
    Target("replay", "train/replay.py", ("tests/train/test_replay.py",),
           note="the buffer's own tests; the trainer tests that also use it cost seconds per mutant"),
    Target("checks", "curriculum/checks.py", ("tests/curriculum/test_checks.py", "tests/curriculum/test_models.py",
                                               "tests/curriculum/test_bad_inputs.py")),
    Target("scheduler", "train/scheduler.py", ("tests/train/test_scheduler.py",)),
    Target("env", "sim/env.py", ("tests/sim/test_env.py", "tests/sim/test_fidelity.py",
                                 "tests/sim/test_grasp_start.py"),
           ("StageEnv.compute_reward", "StageEnv.compute_terminated", "StageEnv.step",
            "StageEnv.reset", "StageEnv._parse_options"),
           "reward, success and reset only (the rest is scene plumbing covered by golden tests)",
           timeout_multiplier=4.0),
    Target("ddpg", "train/ddpg.py", ("tests/train/test_ddpg.py",),
           ("DDPGAgent.update", "DDPGAgent._critic_grads", "DDPGAgent._target",
            "DDPGAgent._actor_grads", "DDPGAgent.update_targets"),
           "targets and losses only (kernels and precision switches are benchmarked elsewhere)"),
    Target("hgg", "methods/hgg.py", ("tests/methods/test_hgg.py",)),
    Target("cher", "methods/cher.py", ("tests/methods/test_cher.py",)),
    Target("stats", "sweep/stats.py", ("tests/sweep/test_stats.py", "tests/sweep/test_survival.py"),
           note="the statistics' own tests on hand-made records; the report tests (seconds each) build on them"),
    Target("mounting", "franka/mounting.py", ("tests/franka/test_mounting.py",)),
    Target("models", "curriculum/models.py", ("tests/curriculum/test_models.py",
                                               "tests/curriculum/test_bad_inputs.py")),
    Target("sampling", "curriculum/sampling.py", ("tests/sim/test_sampling.py",)),
)

# Mutants that change no behaviour a caller can observe: (module, mutated line as mutmut writes
# it, stripped) -> why. They are listed in the results and left out of the score.
EQUIVALENT: dict[tuple[str, str], str] = {
    ("sim/env.py", "d.ctrl[:] = np.where(s.ctrl_relative, d.qpos[s.ctrl_qadr], None) + g"):
        "the value for actuators without bias (plain motors) is never taken: every actuator of both "
        "robots is a position actuator (tests/sim/test_env.py::test_every_actuator_is_a_position_actuator)",
    ("sim/env.py", "d.ctrl[:] = np.where(s.ctrl_relative, d.qpos[s.ctrl_qadr], 1.0) + g"):
        "the value for actuators without bias (plain motors) is never taken: every actuator of both "
        "robots is a position actuator (tests/sim/test_env.py::test_every_actuator_is_a_position_actuator)",
    ("sim/env.py", "self._needs_reset = None"):
        "the flag is only read for its truth (step: `if self._needs_reset`), and None is false as False is",
    ("train/replay.py", "ag = np.asarray(ag, dtype=None)"):
        "positions are float arrays and the division by dt that follows gives float64 either way",
    ("train/replay.py", "ag = np.asarray(ag, )"):
        "as dtype=None: the division by dt gives float64 either way",
    ("train/replay.py", "d_energy = np.concatenate([energy[..., :1], np.diff(energy, )], axis=-1)"):
        "np.diff's default axis is -1, the one written",
    ("train/replay.py", "self.energy = np.zeros(capacity, None)"):
        "np.zeros' default dtype is float64, the one written",
    ("train/replay.py", "self.energy = np.zeros(capacity, )"):
        "np.zeros' default dtype is float64, the one written",
    ("train/replay.py", "self._current_slots: np.ndarray | None = \"\"  # slots of the current stage (cache; None: stale)"):
        "the cache is only read after an add or a load, both of which reset it to None",
    ("train/replay.py", "if self.current_share >= 0:"):
        "with a share of 0 the current-stage part draws 0 episodes, and numpy's generators consume "
        "nothing for an empty draw: the same episodes as the plain path",
    ("train/replay.py", "if 0 <= cur.size < self.size:  # otherwise both parts are the whole buffer"):
        "cur holds the newest episode's slot, so it is never empty once an episode is stored",
    ("train/replay.py", "if 0 < cur.size <= self.size:  # otherwise both parts are the whole buffer"):
        "when one stage holds everything, cur is arange(size) and two draws of k and n - k from the "
        "same generator equal one draw of n (checked by the whole-buffer test)",
    ("train/replay.py", "return rng.integers(size, size=n)"):
        "integers(high) draws from [0, high), as integers(0, high)",
    ("train/replay.py", "t = rng.integers(self.T, size=n)"):
        "integers(high) draws from [0, high), as integers(0, high)",
    ("train/replay.py", "her = rng.random(n) <= self.her_ratio"):
        "random() returns a float of 53 random bits: equality with the ratio has probability 2^-53",
    ("train/replay.py", "ret = reward.astype(None)"):
        "astype(None) is float64, the dtype written",
    ("train/replay.py", "if scale == 2.0:"):
        "a scale of 1.0 then goes through d + (a - d) / 1.0, the same distance up to rounding",
    ("train/replay.py", "return reward_fn(desired - (np.asarray(achieved) - desired) / scale, desired, info)"):
        "the point mirrored through the goal is at the same distance from it, and the reward is a "
        "function of that distance",
    ("train/replay.py", "ret[live] += self.gamma**i * np.asarray(r_i, dtype=None).reshape(live.size)"):
        "ret is float64 and += casts into it whatever dtype the rewards have",
    ("train/replay.py", "ret[live] += self.gamma**i * np.asarray(r_i, ).reshape(live.size)"):
        "ret is float64 and += casts into it whatever dtype the rewards have",
    ("train/replay.py", "elif stages is not None and size >= 0:"):
        "with size 0 the callable is asked for no episodes and nothing is assigned",
    ("train/scheduler.py", "return state.episodes // self.eval_every > state.evaluated_at / self.eval_every"):
        "an integer floor(e / k) exceeds a / k exactly when it exceeds floor(a / k)",
    ("franka/mounting.py", "return np.asarray(p_table_m, dtype=None) @ m[:3, :3].T + m[:3, 3]"):
        "integer coordinates become floats in the product with the float rotation matrix; floats stay floats",
    ("franka/mounting.py", "return np.asarray(p_base_m, dtype=None) @ m[:3, :3].T + m[:3, 3]"):
        "integer coordinates become floats in the product with the float rotation matrix; floats stay floats",
    ("franka/mounting.py", "return np.asarray(v_table, dtype=None) @ _rot_z(self.yaw_deg)"):
        "integer coordinates become floats in the product with the float rotation matrix; floats stay floats",
    ("franka/mounting.py", "return np.asarray(v_base, dtype=None) @ _rot_z(self.yaw_deg).T"):
        "integer coordinates become floats in the product with the float rotation matrix; floats stay floats",
    ("franka/mounting.py", "p = -(_rot_z(yaw) @ np.asarray(top_centre_base_m, dtype=None))"):
        "integer coordinates become floats in the product with the float rotation matrix; floats stay floats",
    ("franka/mounting.py", "return np.asarray(p_table_m, ) @ m[:3, :3].T + m[:3, 3]"):
        "integer coordinates become floats in the product with the float rotation matrix; floats stay floats",
    ("franka/mounting.py", "return np.asarray(p_base_m, ) @ m[:3, :3].T + m[:3, 3]"):
        "integer coordinates become floats in the product with the float rotation matrix; floats stay floats",
    ("franka/mounting.py", "return np.asarray(v_table, ) @ _rot_z(self.yaw_deg)"):
        "integer coordinates become floats in the product with the float rotation matrix; floats stay floats",
    ("franka/mounting.py", "return np.asarray(v_base, ) @ _rot_z(self.yaw_deg).T"):
        "integer coordinates become floats in the product with the float rotation matrix; floats stay floats",
    ("franka/mounting.py", "p = -(_rot_z(yaw) @ np.asarray(top_centre_base_m, ))"):
        "integer coordinates become floats in the product with the float rotation matrix; floats stay floats",
    ("franka/mounting.py", "return Mounting(-x + 0.0, -y + 0.0, -z + 0.0, )"):
        "Mounting's yaw_deg defaults to 0.0, the value written",
    ("methods/cher.py", "goals = np.asarray(goals, dtype=None)"):
        "integer input gives the same float64 distances: cKDTree and the norm convert to float64",
    ("methods/cher.py", "goals = np.asarray(goals, )"):
        "integer input gives the same float64 distances: cKDTree and the norm convert to float64",
    ("methods/cher.py", "d, idx = cKDTree(goals).query(goals, k=3)"):
        "only the first two neighbours are read; a third column is never used",
    ("methods/cher.py", "d, nn = np.where(second, d[:, 1], d[:, 1]), np.where(second, idx[:, 1], idx[:, 0])"):
        "the else branch is taken only where the point itself came second among exact duplicates: both of the first two distances are then 0",
    ("methods/cher.py", "goals, achieved = np.asarray(goals, dtype=None), np.asarray(achieved, dtype=np.float64)"):
        "integer input gives the same float64 distances: cKDTree and the norm convert to float64",
    ("methods/cher.py", "goals, achieved = np.asarray(goals, ), np.asarray(achieved, dtype=np.float64)"):
        "integer input gives the same float64 distances: cKDTree and the norm convert to float64",
    ("methods/cher.py", "goals, achieved = np.asarray(goals, dtype=np.float64), np.asarray(achieved, dtype=None)"):
        "integer input gives the same float64 distances: cKDTree and the norm convert to float64",
    ("methods/cher.py", "goals, achieved = np.asarray(goals, dtype=np.float64), np.asarray(achieved, )"):
        "integer input gives the same float64 distances: cKDTree and the norm convert to float64",
    ("methods/cher.py", "sub = rng.choice(len(remaining), size=min(sub_size, len(remaining)), replace=None)"):
        "None is falsy: numpy draws without replacement, as with False",
    ("methods/cher.py", "gain = (gain_cov + covered).sum() - lam * proximity[k]"):
        "within one greedy step `covered` is the same for every candidate examined: the gains differ from the written ones by the same 2 * covered.sum(), so the choice is the same (the gains are not returned)",
    ("methods/hgg.py", "init = np.asarray(initial_goals, dtype=None)"):
        "integer goals give the same float64 costs: the subtraction from the float64 trajectories and the norm are float64",
    ("methods/hgg.py", "init = np.asarray(initial_goals, )"):
        "integer goals give the same float64 costs: the subtraction from the float64 trajectories and the norm are float64",
    ("methods/hgg.py", "des = np.asarray(desired_goals, dtype=None)"):
        "integer goals give the same float64 costs: the subtraction from the float64 trajectories and the norm are float64",
    ("methods/hgg.py", "des = np.asarray(desired_goals, )"):
        "integer goals give the same float64 costs: the subtraction from the float64 trajectories and the norm are float64",
    ("methods/hgg.py", "v = np.clip(np.asarray(v, dtype=None), -1.0 / (1.0 - gamma), 0.0)"):
        "the critic's values are float32 either way: dividing them by the scale in float32 instead of float64 changes a cost by less than float32 rounding (1e-7 relative) before the float64 subtraction",
    ("methods/hgg.py", "v = np.clip(np.asarray(v, ), -1.0 / (1.0 - gamma), 0.0)"):
        "the critic's values are float32 either way: dividing them by the scale in float32 instead of float64 changes a cost by less than float32 rounding (1e-7 relative) before the float64 subtraction",
    ("curriculum/sampling.py", "yaw = np.radians([o.yaw_deg for o in obs]) if (obs) or True else np.zeros(0)"):
        "np.radians of an empty list is the same empty float array as np.zeros(0)",
    ("curriculum/sampling.py", "centre=np.array([o.center_m for o in obs], dtype=None).reshape(-1, 3) + np.asarray(origin),"):
        "an obstacle's centre and size always hold floats (the z centre is a half height), so the array is float either way",
    ("curriculum/sampling.py", "centre=np.array([o.center_m for o in obs], ).reshape(-1, 3) + np.asarray(origin),"):
        "an obstacle's centre and size always hold floats (the z centre is a half height), so the array is float either way",
    ("curriculum/sampling.py", "centre=np.array([o.center_m for o in obs], dtype=float).reshape(-2, 3) + np.asarray(origin),"):
        "numpy reads any negative size as the unknown one, as -1",
    ("curriculum/sampling.py", "half=np.array([o.size_m for o in obs], dtype=None).reshape(-1, 3) / 2.0,"):
        "an obstacle's centre and size always hold floats (the z centre is a half height), so the array is float either way",
    ("curriculum/sampling.py", "half=np.array([o.size_m for o in obs], ).reshape(-1, 3) / 2.0,"):
        "an obstacle's centre and size always hold floats (the z centre is a half height), so the array is float either way",
    ("curriculum/sampling.py", "half=np.array([o.size_m for o in obs], dtype=float).reshape(-2, 3) / 2.0,"):
        "numpy reads any negative size as the unknown one, as -1",
    ("curriculum/sampling.py", "sep_x = np.abs(t[..., 0]) > a * c + b * s + r"):
        "differs only where a distance equals its bound to the last bit; for a box on the world axes the u/v tests repeat the x/y tests with the same floats, and for a yawed one the bound is a sum of products that a sampled float hits with probability 0",
    ("curriculum/sampling.py", "sep_y = np.abs(t[..., 1]) > a * s + b * c + r"):
        "differs only where a distance equals its bound to the last bit; for a box on the world axes the u/v tests repeat the x/y tests with the same floats, and for a yawed one the bound is a sum of products that a sampled float hits with probability 0",
    ("curriculum/sampling.py", "sep_u = np.abs(tu) > a + square"):
        "differs only where a distance equals its bound to the last bit; for a box on the world axes the u/v tests repeat the x/y tests with the same floats, and for a yawed one the bound is a sum of products that a sampled float hits with probability 0",
    ("curriculum/sampling.py", "sep_v = np.abs(tv) > b + square"):
        "differs only where a distance equals its bound to the last bit; for a box on the world axes the u/v tests repeat the x/y tests with the same floats, and for a yawed one the bound is a sum of products that a sampled float hits with probability 0",
    ("curriculum/sampling.py", "sep_z = np.abs(t[..., 2]) > hz + r"):
        "differs only where a distance equals its bound to the last bit; for a box on the world axes the u/v tests repeat the x/y tests with the same floats, and for a yawed one the bound is a sum of products that a sampled float hits with probability 0",
    ("curriculum/sampling.py", "lifted = rng.uniform(size=n) <= self.air_probability"):
        "a uniform draw equals the probability with probability 0 (and 1.0 is never drawn)",
    ("curriculum/sampling.py", "free = cand[~self.boxes.overlaps(cand, self.clearance_m)] if (self.boxes.names) or True else cand"):
        "without boxes overlaps() is all False, so the filter keeps every candidate, as the else branch",
    ("curriculum/sampling.py", "return bool(self.boxes.overlaps(np.asarray(point, dtype=None)[None], self.clearance_m)[0])"):
        "the point is moved into the float box frame by the subtraction that follows: integer input gives the same floats",
    ("curriculum/sampling.py", "return bool(self.boxes.overlaps(np.asarray(point, )[None], self.clearance_m)[0])"):
        "the point is moved into the float box frame by the subtraction that follows: integer input gives the same floats",
    ("curriculum/checks.py", "if len(poly) == 1:"):
        "a clip keeps no vertex or at least three (a polygon kept in part gains two crossing points), and an "
        "empty polygon stays empty through the clips that follow",
    ("curriculum/checks.py", "poly = np.array(out).reshape(-2, 2)"):
        "numpy reads any negative size as the unknown one, as -1",
    ("curriculum/checks.py", "pts = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-2, 2)"):
        "numpy reads any negative size as the unknown one, as -1",
    ("curriculum/checks.py", "clipped = _clip_polygon(box_footprint_xy(ob.center_m[:2], ob.size_m[:3], ob.yaw_deg), lo, hi)"):
        "box_footprint_xy reads only the width and the depth, size_xy[0] and size_xy[1]",
    ("curriculum/checks.py", "corners = box_footprint_xy(ob.center_m[:2], ob.size_m[:3], ob.yaw_deg)"):
        "box_footprint_xy reads only the width and the depth, size_xy[0] and size_xy[1]",
    ("curriculum/checks.py", "return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=+1)"):
        "both callers pass points (n, 2): their components (n,) stack along axis 1 as along -1",
    ("curriculum/checks.py", "loc = _local_xy(ob, np.asarray(p[:2], dtype=None)[None])[0]"):
        "the point is first subtracted from the obstacle's float centre, so integer coordinates give the same floats "
        "(and both callers pass floats)",
    ("curriculum/checks.py", "loc = _local_xy(ob, np.asarray(p[:2], )[None])[0]"):
        "the point is first subtracted from the obstacle's float centre, so integer coordinates give the same floats "
        "(and both callers pass floats)",
    ("curriculum/checks.py", "grip=np.asarray(cur.gripper.start_m, dtype=None),"):
        "pydantic stores start_m as floats (it converts integers), so the array is float64 either way",
    ("curriculum/checks.py", "grip=np.asarray(cur.gripper.start_m, ),"):
        "pydantic stores start_m as floats (it converts integers), so the array is float64 either way",
    ("curriculum/checks.py", "dist = min(_segment_distance(p, a, b) for a, b in zip(corners, np.roll(corners, +1, axis=0)))"):
        "the same four edges, each walked the other way: a point's distance from a segment does not depend on its "
        "direction (the same up to rounding, 1e-17 m)",
    ("curriculum/checks.py", "return \"warning\", WARN_START_BELOW.format(mm=depth * 1e3, fetch=FETCH_START_DEPTH_M * 1001.0)"):
        "Fetch's depth is printed without decimals: 45.045 mm prints 45, as 45.0 does",
    ("curriculum/checks.py", "break  # goals in the air can pass over obstacles"):
        "the goal region is the last of the regions: leaving the loop there skips nothing",
    ("curriculum/checks.py", "if i >= 0 and rs.model_copy(update={\"index\": i - 1, \"name\": resolved[i - 1].name}) == resolved[i - 1]:"):
        "for the first stage the copy gets index -1, which no resolved stage has (they count from 0), so it never "
        "equals the last stage",
    ("sweep/stats.py", "done = np.array([r.episodes_to_solve for r in mine if r.solved], dtype=None)"):
        "the episode counts are integers: numpy's mean, median and std give the same floats from an integer array, and min and max pass through int()",
    ("sweep/stats.py", "done = np.array([r.episodes_to_solve for r in mine if r.solved], )"):
        "the episode counts are integers: numpy's mean, median and std give the same floats from an integer array, and min and max pass through int()",
    ("sweep/stats.py", "low = np.array([r.episodes_to_solve if r.solved else r.episodes for r in mine], dtype=None)"):
        "the episode counts are integers: numpy's mean, median and std give the same floats from an integer array, and min and max pass through int()",
    ("sweep/stats.py", "low = np.array([r.episodes_to_solve if r.solved else r.episodes for r in mine], )"):
        "the episode counts are integers: numpy's mean, median and std give the same floats from an integer array, and min and max pass through int()",
    ("sweep/stats.py", "high = np.array([r.episodes_to_solve if r.solved else np.inf for r in mine], dtype=None)"):
        "np.inf in the list makes the array float anyway; without it the integers give the same median",
    ("sweep/stats.py", "high = np.array([r.episodes_to_solve if r.solved else np.inf for r in mine], )"):
        "np.inf in the list makes the array float anyway; without it the integers give the same median",
    ("sweep/stats.py", "out.pop(\"device\", )"):
        "comparable_settings fills every missing field with its default, so `device` is always there to pop",
    ("sweep/stats.py", "hit = np.nonzero(surv < 0.5 + 1e-12)[0]"):
        "differs from <= only where S is exactly 0.5 + 1e-12, which no product of (1 - d/n) with run counts gives",
    ("sweep/stats.py", "with np.errstate(divide=None, invalid=\"ignore\"), warnings.catch_warnings():"):
        "the band's numpy warnings are RuntimeWarnings, which the filter on the next line drops anyway; errstate only spares raising them",
    ("sweep/stats.py", "with np.errstate(divide=\"ignore\", invalid=None), warnings.catch_warnings():"):
        "the band's numpy warnings are RuntimeWarnings, which the filter on the next line drops anyway; errstate only spares raising them",
    ("sweep/stats.py", "with np.errstate(invalid=\"ignore\"), warnings.catch_warnings():"):
        "the band's numpy warnings are RuntimeWarnings, which the filter on the next line drops anyway; errstate only spares raising them",
    ("sweep/stats.py", "with np.errstate(divide=\"ignore\", ), warnings.catch_warnings():"):
        "the band's numpy warnings are RuntimeWarnings, which the filter on the next line drops anyway; errstate only spares raising them",
    ("sweep/stats.py", "warnings.simplefilter(\"ignore\", )  # undefined where S is 0 or 1 (filled below)"):
        "the only warning scipy's confidence_interval gives is its RuntimeWarning (tested with warnings as errors), which both filters drop",
    ("sweep/stats.py", "band = sf.confidence_interval(confidence, method=\"LOG-LOG\")"):
        "scipy lower-cases the method name (ECDFResult's confidence_interval calls method.lower())",
    ("sweep/stats.py", "high = np.nan_to_num(band.high.probabilities, nan=2.0)"):
        "any value above 0.5 where the upper band is undefined means it never reaches one half there, as 1.0",
    ("train/ddpg.py", "a = torch.as_tensor(batch.a, device=None)"):
        "on a CPU learner (the tests' and CI's) torch.as_tensor's default device is the CPU, the agent's own; the CUDA test trains on the GPU where one exists",
    ("train/ddpg.py", "a = torch.as_tensor(batch.a, )"):
        "as device=None: the default device is the CPU learner's own",
    ("train/ddpg.py", "r = torch.as_tensor(batch.r, device=None).reshape(-1, 1)"):
        "on a CPU learner torch.as_tensor's default device is the agent's own",
    ("train/ddpg.py", "r = torch.as_tensor(batch.r, ).reshape(-1, 1)"):
        "as device=None: the default device is the CPU learner's own",
    ("train/ddpg.py", "disc = torch.as_tensor(batch.discount, device=None).reshape(-1, 1)  # gamma^k"):
        "on a CPU learner torch.as_tensor's default device is the agent's own",
    ("train/ddpg.py", "disc = torch.as_tensor(batch.discount, ).reshape(-1, 1)  # gamma^k"):
        "as device=None: the default device is the CPU learner's own",
    ("train/ddpg.py", "one = ((self._input(batch.o_next, batch.g), torch.as_tensor(batch.r1, device=None).reshape(-1, 1))"):
        "on a CPU learner torch.as_tensor's default device is the agent's own",
    ("train/ddpg.py", "one = ((self._input(batch.o_next, batch.g), torch.as_tensor(batch.r1, ).reshape(-1, 1))"):
        "as device=None: the default device is the CPU learner's own",
    ("train/ddpg.py", "if self.cfg.n_step_max and self.cfg.n_step >= 1 else None)"):
        "with n_step 1 the 1-step target is the n-step one (o2 = o_next, r = r1): the max of two equal targets",
    ("train/ddpg.py", "self._grad_pool = ThreadPoolExecutor(None, thread_name_prefix=\"coher-actor-grads\")"):
        "the pool is given one job at a time and waited for: its size changes no number and no timing",
    ("train/ddpg.py", "self._grad_pool = ThreadPoolExecutor(thread_name_prefix=\"coher-actor-grads\")"):
        "the pool is given one job at a time and waited for: its size changes no number and no timing",
    ("train/ddpg.py", "self._grad_pool = ThreadPoolExecutor(2, thread_name_prefix=\"coher-actor-grads\")"):
        "the pool is given one job at a time and waited for: its size changes no number and no timing",
    ("train/ddpg.py", "with torch.autocast(self.device.type, dtype=None, enabled=self._autocast):"):
        "autocast is enabled only on a CUDA learner (bf16); on a CPU it is off whatever its dtype",
    ("train/ddpg.py", "with torch.autocast(self.device.type, enabled=self._autocast):"):
        "autocast is enabled only on a CUDA learner (bf16); on a CPU it is off whatever its dtype",
    ("train/ddpg.py", "def _actor_grads(self, x, a=None, demo_n: int = 1):"):
        "every caller passes demo_n",
    ("train/ddpg.py", "q_pi = self.critic(x, pi, frozen=None).float()"):
        "autograd.grad is asked for the actor's parameters only: the critic's gradients are never returned or written; frozen only spares computing them",
    ("train/ddpg.py", "q_pi = self.critic(x, pi, ).float()"):
        "autograd.grad is asked for the actor's parameters only: the critic's gradients are never returned or written; frozen only spares computing them",
    ("train/ddpg.py", "q_pi = self.critic(x, pi, frozen=False).float()"):
        "autograd.grad is asked for the actor's parameters only: the critic's gradients are never returned or written; frozen only spares computing them",
    ("train/ddpg.py", "if demo_n or self.cfg.q_filter:"):
        "without demonstrations (demo_n 0) the extra critic pass it makes is never read",
}

STATUS = {1: "killed", 3: "killed", 0: "survived", 5: "no tests", 33: "no tests",
          36: "timeout", -24: "timeout", 24: "timeout", 152: "timeout", 255: "timeout"}


@dataclass
class Outcome:
    """What one module's run found."""

    killed: int = 0
    survived: list[dict] = field(default_factory=list)
    equivalent: list[dict] = field(default_factory=list)
    timed_out: list[dict] = field(default_factory=list)
    other: list[dict] = field(default_factory=list)


def project_root() -> Path:
    """The checkout holding the installed package, with its tests beside it."""
    spec = importlib.util.find_spec("coher_kit")
    if spec is None or spec.origin is None:
        raise SystemExit("bench_mutation: coher_kit is not installed (pip install -e .)")
    root = Path(spec.origin).resolve().parent.parent
    if not (root / "tests").is_dir():
        raise SystemExit(f"bench_mutation: no tests/ beside the installed package in {root}")
    return root


def _glob(func: str) -> str:
    """mutmut's mutant-name pattern for a qualified function name of a target module."""
    cls, _, meth = func.rpartition(".")
    return f"x\u01c1{cls}\u01c1{meth}__mutmut_*" if cls else f"x_{meth}__mutmut_*"


def _config(target: Target) -> str:
    """The [tool.mutmut] table for one target."""
    tests = ", ".join(json.dumps(t) for t in target.tests)
    return ("\n[tool.mutmut]\nsource_paths = [\"coher_kit\"]\n"
            f"only_mutate = [\"coher_kit/{target.path}\"]\n"
            f"pytest_add_cli_args_test_selection = [{tests}]\n"
            "pytest_add_cli_args = [\"-p\", \"no:cacheprovider\", \"-q\", \"-x\"]\n"
            f"also_copy = [{', '.join(json.dumps(d) for d in DATA_DIRS)}]\n"
            "use_git_change_detection = false\n"
            f"timeout_multiplier = {target.timeout_multiplier}\n")


def _scratch(root: Path, target: Target) -> Path:
    """A scratch copy of package, tests and data, configured for one target."""
    work = Path(tempfile.mkdtemp(prefix=f"mut-{target.name}-"))
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for d in ("coher_kit", "tests", *DATA_DIRS):
        if (root / d).exists():
            shutil.copytree(root / d, work / d, ignore=ignore)
    text = (root / "pyproject.toml").read_text()
    (work / "pyproject.toml").write_text(text + _config(target))
    return work


def _env(root: Path) -> dict[str, str]:
    """The mutmut process's environment: one thread, headless, the checkout off the path."""
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", MUJOCO_GL="egl")
    kept = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p and Path(p).resolve() != root]
    env["PYTHONPATH"] = os.pathsep.join(kept)
    return env


_DIFFS = """
import json, sys
from mutmut.mutation.diff_apply import get_diff_for_mutant
names, path = json.loads(sys.argv[1]), sys.argv[2]
print(json.dumps({n: get_diff_for_mutant(n, path=path) for n in names}))
"""


def _diffs(work: Path, env: dict, names: list[str], rel: str) -> dict[str, str]:
    """mutmut's diff (original function vs mutant) for each named mutant."""
    if not names:
        return {}
    out = subprocess.run([sys.executable, "-c", _DIFFS, json.dumps(names), rel], cwd=work, env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


_APPLY = """
import sys
from mutmut.mutation.diff_apply import apply_mutant
apply_mutant(sys.argv[1])
"""


def _pytest(work: Path, env: dict, tests: tuple[str, ...], limit: float | None) -> tuple[str, str]:
    """One fresh pytest of `tests` in the scratch copy (its package first on the path): ('passed',
    ''), ('failed', first failing test) for failing tests or a collection error (exit 1 or 2; a
    mutant that breaks the import fails there), ('timeout', '') past `limit` seconds of wall
    clock, or (f'exit N', last output line) for anything else (a crash, a kill under load)."""
    run_env = dict(env, PYTHONPATH=os.pathsep.join(p for p in (str(work), env.get("PYTHONPATH", "")) if p))
    try:
        run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-rfE", *tests],
                             cwd=work, env=run_env, capture_output=True, text=True, timeout=limit)
    except subprocess.TimeoutExpired:
        return "timeout", ""
    if run.returncode == 0:
        return "passed", ""
    lines = (run.stdout + run.stderr).strip().splitlines()
    if run.returncode in (1, 2):
        first = next((ln.split(" ", 1)[1].split(" - ")[0] for ln in lines if ln.startswith(("FAILED ", "ERROR "))), "")
        return "failed", first
    return f"exit {run.returncode}", (lines[-1] if lines else "")


def _recheck(work: Path, env: dict, target: Target, names: list[str], tree: ast.Module) -> dict[str, dict]:
    """Each named mutant applied to the scratch copy's source on its own (mutmut's apply_mutant,
    which swaps in the whole mutated function) and the target's test files run under a wall-clock
    limit: name -> {'status': 'killed' | 'survived' | 'timeout' | 'other', 'detail': ...}. The
    source is put back after each. The clean tests run first, to time them and to prove the copy
    sound. A mutant of a function whose name the module defines twice is not applied
    (apply_mutant finds functions by bare name) and stays 'other'."""
    if not names:
        return {}
    t0 = time.perf_counter()
    clean, detail = _pytest(work, env, target.tests, None)
    if clean != "passed":
        raise SystemExit(f"bench_mutation: {target.name}: the unmutated tests do not pass in the scratch copy "
                         f"({clean}: {detail})")
    limit = max(60.0, 5 * (time.perf_counter() - t0))
    defined = [n.name for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
    path = work / "coher_kit" / target.path
    original = path.read_text()
    verdicts = {}
    for name in names:
        bare = _mutated_function(name).rpartition(".")[2]
        if defined.count(bare) != 1:
            verdicts[name] = {"status": "other", "detail": f"'{bare}' is defined {defined.count(bare)} times in the module"}
            continue
        try:
            applied = subprocess.run([sys.executable, "-c", _APPLY, name], cwd=work, env=env, capture_output=True,
                                     text=True)
            if applied.returncode != 0:
                tail = (applied.stderr.strip().splitlines() or [""])[-1]
                verdicts[name] = {"status": "other", "detail": f"apply_mutant failed: {tail}"}
                continue
            ran, detail = _pytest(work, env, target.tests, limit)
        finally:
            path.write_text(original)
        status = {"passed": "survived", "failed": "killed", "timeout": "timeout"}.get(ran, "other")
        verdicts[name] = {"status": status, "detail": detail if status != "other" else f"{ran}: {detail}"}
    return verdicts


def _mutated_function(mutant: str) -> str:
    """The qualified name of the function a mutant changes, from mutmut's name for it
    (x_func__mutmut_3 -> func; x\u01c1Class\u01c1method__mutmut_3 -> Class.method)."""
    stem = mutant.split(".")[-1].rsplit("__mutmut_", 1)[0]
    if stem.startswith("x\u01c1"):
        return ".".join(part for part in stem[2:].split("\u01c1") if part)
    return stem[2:] if stem.startswith("x_") else stem


def _span(tree: ast.Module, qualified: str) -> tuple[int, int] | None:
    """First and last line of a module-level function or a method (Class.method)."""
    cls, _, name = qualified.rpartition(".")
    scope = tree.body
    if cls:
        scope = next((n.body for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls), [])
    for node in scope:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name == name:
            return node.lineno, node.end_lineno or node.lineno
    return None


def _locate(source: list[str], diff: str, span: tuple[int, int] | None = None) -> tuple[int, str, str]:
    """(line number in the module, original line, mutated line) of a one-line mutant's diff; the
    line is looked for inside `span` (the mutated function's lines) first, as the same line may
    stand in two functions."""
    minus = [ln[1:] for ln in diff.splitlines() if ln.startswith("-") and not ln.startswith("---")]
    plus = [ln[1:] for ln in diff.splitlines() if ln.startswith("+") and not ln.startswith("+++")]
    was, now = (minus[0] if minus else ""), (plus[0] if plus else "")
    hits = [i + 1 for i, ln in enumerate(source) if ln.strip() == was.strip()]
    inside = [h for h in hits if span is not None and span[0] <= h <= span[1]]
    return ((inside or hits or [0])[0]), was.strip(), now.strip()


def _function_of(tree: ast.Module, line: int) -> str:
    """Qualified name of the innermost function holding a line."""
    best = ""
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            for sub in node.body:
                if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef)) and \
                        sub.lineno <= line <= (sub.end_lineno or 0):
                    best = f"{node.name}.{sub.name}"
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.col_offset == 0 \
                and node.lineno <= line <= (node.end_lineno or 0):
            best = node.name
    return best


def _not_killed(prior: dict) -> list[str]:
    """Mutant names an earlier result left alive (survivors, equivalents, timeouts, others)."""
    module = "coher_kit." + prior["module"][len("coher_kit/"):-3].replace("/", ".")
    rows = prior["survivors"] + prior["equivalents"] + prior["timeouts"] + prior["others"]
    return [f"{module}.{r['mutant']}" for r in rows]


def measure(root: Path, target: Target, prior: dict | None = None) -> dict:
    """Run mutmut over one target and classify every mutant. With `prior` (an earlier result of
    the same source), only the mutants it left alive run again: new tests can only add kills.
    The scratch copy is removed whatever happens."""
    work = _scratch(root, target)
    try:
        return _measure_in(work, root, target, prior)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _measure_in(work: Path, root: Path, target: Target, prior: dict | None) -> dict:
    env = _env(root)
    module = "coher_kit." + target.path[:-3].replace("/", ".")
    globs = _not_killed(prior) if prior else [f"{module}.{_glob(f)}" for f in target.functions]
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", "1", *globs],
                         cwd=work, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    meta = work / "mutants" / "coher_kit" / (target.path + ".meta")
    if not meta.exists():
        tail = (run.stdout + run.stderr)[-2000:]
        raise SystemExit(f"bench_mutation: mutmut wrote no results for {target.path}:\n{tail}")
    codes = json.loads(meta.read_text())["exit_code_by_key"]
    if globs:
        codes = {k: v for k, v in codes.items() if any(fnmatch.fnmatch(k, g) for g in globs)}
    if prior and set(globs) - set(codes):
        lost = sorted(set(globs) - set(codes))
        raise SystemExit(f"bench_mutation: {target.name}: mutmut ran no mutant named {lost[0]} "
                         f"({len(lost)} of the earlier results' mutants missing); measure the whole module")
    source = (root / "coher_kit" / target.path).read_text().splitlines()
    tree = ast.parse("\n".join(source))
    rel = f"coher_kit/{target.path}"
    not_killed = [k for k, v in codes.items() if STATUS.get(v) != "killed"]
    diffs = _diffs(work, env, not_killed, rel)
    unsure = [k for k in not_killed if STATUS.get(codes[k]) not in ("survived", "no tests")]
    t1 = time.perf_counter()
    verdicts = _recheck(work, env, target, unsure, tree)
    recheck_seconds = time.perf_counter() - t1
    out = Outcome(killed=sum(STATUS.get(v) == "killed" for v in codes.values()) + (prior or {}).get("killed", 0))
    rechecked = []
    for name in not_killed:
        func = _mutated_function(name)
        line, was, now = _locate(source, diffs.get(name, ""), _span(tree, func))
        status = STATUS.get(codes[name], f"exit {codes[name]}")
        row = {"at": f"{rel}:{line}", "function": func or _function_of(tree, line), "mutant": name.split(".")[-1],
               "was": was, "now": now, "status": status}
        if name in verdicts:
            status = verdicts[name]["status"]
            row = {**row, "mutmut": row["status"], "status": status, "recheck": verdicts[name]["detail"]}
            rechecked.append(row)
            if status == "killed":
                out.killed += 1
                continue
        reason = EQUIVALENT.get((target.path, now))
        if reason and status in ("survived", "no tests"):
            out.equivalent.append({**row, "reason": reason})
        elif status in ("survived", "no tests"):
            out.survived.append(row)
        elif status == "timeout":
            out.timed_out.append(row)
        else:
            out.other.append(row)
    scored = out.killed + len(out.survived)
    tests = sorted(set(target.tests) | set(prior["tests"] if prior else ()))  # the kills kept were theirs
    return {"module": rel, "source_sha256": _sha(root / "coher_kit" / target.path), "tests": tests,
            "functions": list(target.functions) or "all", "note": target.note,
            "mutants": prior["mutants"] if prior else len(codes), "rerun_of_survivors": bool(prior),
            "killed": out.killed, "survived": len(out.survived),
            "timed_out": len(out.timed_out), "equivalent": len(out.equivalent), "other": len(out.other),
            "score": round(out.killed / scored, 4) if scored else None, "seconds": round(seconds, 1),
            "rechecked": rechecked, "recheck_seconds": round(recheck_seconds, 1),
            "survivors": out.survived, "equivalents": out.equivalent,
            "timeouts": out.timed_out, "others": out.other}


def _sha(path: Path) -> str:
    """sha256 of a file: a rerun of survivors is only valid for the source they were found in."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _commit(root: Path) -> str:
    """The checkout's commit (with '+dirty' when files differ from it), or '' outside git."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "coher_kit", "tests"], cwd=root,
                               capture_output=True, text=True).stdout.strip()
        return head + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return ""


def _write(path: Path, data: dict) -> None:
    """Atomic JSON write."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n")
    tmp.replace(path)


def main(argv: list[str] | None = None) -> int:
    """Measure the chosen modules, merge them into the results file, print one summary line."""
    names = [t.name for t in TARGETS]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modules", default=",".join(names), help=f"comma list of {names}")
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--survivors", action="store_true",
                    help="rerun only the mutants the results file left alive (same source file), "
                         "after adding tests")
    args = ap.parse_args(argv)
    chosen = [m.strip() for m in args.modules.split(",") if m.strip()]
    unknown = sorted(set(chosen) - set(names))
    if unknown:
        print(f"error: --modules: unknown {', '.join(unknown)} (choose from {', '.join(names)})",
              file=sys.stderr)
        return 2
    root = project_root()
    old = json.loads(args.out.read_text()) if args.out.exists() else {}
    modules = old.get("modules", {})
    for target in (t for t in TARGETS if t.name in chosen):
        prior = modules.get(target.name) if args.survivors else None
        if prior is not None and prior.get("source_sha256") != _sha(root / "coher_kit" / target.path):
            print(f"bench_mutation: {target.name}: the source changed since its results; measuring all",
                  file=sys.stderr)
            prior = None
        res = measure(root, target, prior)
        res["commit"], res["date"] = _commit(root), _dt.date.today().isoformat()
        modules[target.name] = res
        data = {"benchmark": "bench_mutation", "tool": "mutmut",
                "tool_version": importlib.metadata.version("mutmut"),
                "python": platform.python_version(), "machine": platform.machine(),
                "score": "killed / (killed + survived); timed out and equivalent mutants left out",
                "measured": [n for n in names if n in modules],
                "not_measured": [n for n in names if n not in modules],
                "modules": {n: modules[n] for n in names if n in modules}}
        _write(args.out, data)
        print(f"bench_mutation: {target.name} {res['killed']}/{res['killed'] + res['survived']} "
              f"killed ({res['seconds']:.0f} s)", flush=True)
    parts = [f"{n} {modules[n]['score']:.1%}" for n in names if n in modules and modules[n]["score"] is not None]
    print("bench_mutation: score " + ", ".join(parts) + f" -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
