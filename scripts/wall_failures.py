"""Where a saved pick-and-place policy fails on a stage with walls: did the cube get past the wall
it must cross, and does the robot (arm, hand or fingers) touch the wall in front of the goals?

Run: python scripts/wall_failures.py RUN [--policy latest] [--stage 3] [--wall obstacle2]
                                     [--cross obstacle1] [--episodes 30] [--seed 777]

Plays `--episodes` deterministic rollouts of the run's policy on the stage (the first seeded with
--seed, as `coher-kit evaluate` does) and prints one line per failed episode (goal and final cube
position relative to --wall's centre, in the table's axes, z from the cube's start; the number of
steps after which a robot geom touched --wall) and a summary: success for goals behind --wall
(on the other side of it from the cube's start along y, and within its half length plus 2 cm of
its centre along x) and for the others; the failures whose cube did not get past --cross (its
centre not beyond the face of that wall away from the cube's start); the failures with the robot
on --wall. Walls are taken as thin along y, as every wall of the shipped curricula is. The
defaults fit the shipped pick-and-place curricula's last stage: the tall wall in front of the
goals, the low wall between cube and goals. Prints JSON on the last line.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import mujoco
import numpy as np

from coher_kit.robots import is_robot_name
from coher_kit.sim.compiler import CompileError
from coher_kit.train.api import load_policy, run_stage_env


def robot_geoms(model: mujoco.MjModel) -> set[int]:
    """The geoms of the robot's bodies (Fetch's robot0:*, the Panda's panda0_*)."""
    return {g for g in range(model.ngeom) if is_robot_name(model.body(model.geom_bodyid[g]).name)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--policy", default="latest", choices=("final", "best", "latest"))
    ap.add_argument("--stage", type=int, default=3)
    ap.add_argument("--wall", default="obstacle2", help="the wall in front of the goals (geom name)")
    ap.add_argument("--cross", default="obstacle1", help="the wall the cube must get past (geom name)")
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--seed", type=int, default=777)
    args = ap.parse_args(argv)
    policy = load_policy(args.run, args.policy)
    try:
        env = run_stage_env(args.run, args.stage)
    except CompileError as e:
        print(f"error: --stage: {e}", file=sys.stderr)
        return 2
    try:
        m, d = env.model, env.data
        wall, cross = (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in (args.wall, args.cross))
        for gid, option, name in ((wall, "--wall", args.wall), (cross, "--cross", args.cross)):
            if gid < 0:
                print(f"error: {option}: no geom '{name}' on stage {args.stage}", file=sys.stderr)
                return 2
        robot = robot_geoms(m)
        half_x, cross_half_y = float(m.geom_size[wall][0]), float(m.geom_size[cross][1])
        rows = []
        for k in range(args.episodes):
            obs, _ = env.reset(seed=args.seed if k == 0 else None)
            centre, cross_y = d.geom_xpos[wall].copy(), float(d.geom_xpos[cross][1])
            goal, start = obs["desired_goal"].copy(), obs["achieved_goal"].copy()
            side = np.sign(start[1] - centre[1])  # +1: the cube starts on the +y side of the wall
            cross_side = np.sign(start[1] - cross_y)
            touched, info = 0, {}
            for _ in range(env.max_episode_steps):
                obs, _, _, _, info = env.step(policy.act(obs).astype(np.float32))
                touched += any(wall in (c.geom1, c.geom2) and {c.geom1, c.geom2} & robot for c in d.contact[: d.ncon])
            cube = obs["achieved_goal"]
            far_face = cross_y - cross_side * cross_half_y
            rows.append({"success": bool(info["is_success"]),
                         "behind": bool(abs(goal[0] - centre[0]) < half_x + 0.02 and side * (goal[1] - centre[1]) < 0),
                         "past_cross": bool(cross_side * (cube[1] - far_face) < 0),
                         "goal_from_wall": [round(float(v), 3) for v in (*(goal - centre)[:2], goal[2] - start[2])],
                         "cube_from_wall": [round(float(v), 3) for v in (*(cube - centre)[:2], cube[2] - start[2])],
                         "robot_on_wall_steps": int(touched)})
    finally:
        env.close()
    for r in rows:
        if not r["success"]:
            print(f"failed: goal behind the wall {r['behind']}, cube past {args.cross} {r['past_cross']}, goal "
                  f"{r['goal_from_wall']}, cube {r['cube_from_wall']} (m from the wall's centre; z from the cube's "
                  f"start), robot on the wall after {r['robot_on_wall_steps']} steps")
    fails = [r for r in rows if not r["success"]]
    out = {"run": str(args.run), "policy": args.policy, "stage": args.stage, "wall": args.wall, "cross": args.cross,
           "episodes": len(rows), "success": sum(r["success"] for r in rows) / len(rows)}
    for name, key in (("behind", True), ("elsewhere", False)):
        sub = [r for r in rows if r["behind"] == key]
        out[f"goals_{name}"] = {"episodes": len(sub), "successes": sum(r["success"] for r in sub)}
    out["failures"] = len(fails)
    out["failures_cube_not_past_cross"] = sum(not r["past_cross"] for r in fails)
    out["failures_robot_on_wall"] = sum(r["robot_on_wall_steps"] > 0 for r in fails)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
