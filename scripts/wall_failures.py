"""Where a saved pick-and-place policy fails on a stage with a wall: is the cube still on its own
side, and does the robot (arm, hand or fingers) touch the wall?

Run: python scripts/wall_failures.py RUN [--policy latest] [--stage 3] [--wall obstacle2] [--episodes 30]

Plays `--episodes` deterministic rollouts of the run's policy on the stage (the first seeded with
--seed, as `coher-kit evaluate` does) and prints one line per failed episode (goal and final cube
position relative to the wall's centre, in the table's axes; the steps in which a robot geom
touched the wall) and a summary: success for goals behind the wall (within its half length plus
2 cm of its centre along x, beyond it along y) and for the others; the failures whose cube ended
more than 10 cm on the cube's side of the wall (on the shipped pick-and-place curricula's tall
wall: not yet over the low wall, which stands 15 cm before it); the failures with the robot on
the wall. Prints JSON on the last line.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import mujoco
import numpy as np

from coher_kit.train.api import _stage_env_for, load_policy  # the env `coher-kit evaluate` plays on


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--policy", default="latest", choices=("final", "best", "latest"))
    ap.add_argument("--stage", type=int, default=3)
    ap.add_argument("--wall", default="obstacle2", help="the wall's geom name in the compiled scene")
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--seed", type=int, default=777)
    args = ap.parse_args(argv)
    policy = load_policy(args.run, args.policy)
    env = _stage_env_for(args.run / "curriculum.yaml", render=False)
    try:
        env.set_stage(args.stage)
        m, d = env.model, env.data
        if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, args.wall) < 0:
            print(f"error: --wall: no geom '{args.wall}' on stage {args.stage}", file=sys.stderr)
            return 2
        wall = m.geom(args.wall).id
        half_x = float(m.geom_size[wall][0])
        robot = {g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name.startswith(("robot", "panda"))}
        rows = []
        for k in range(args.episodes):
            obs, _ = env.reset(seed=args.seed if k == 0 else None)
            centre = d.geom_xpos[wall].copy()
            goal, start = obs["desired_goal"].copy(), obs["achieved_goal"].copy()
            touched, info = 0, {}
            for _ in range(env.max_episode_steps):
                obs, _, _, _, info = env.step(policy.act(obs).astype(np.float32))
                touched += any({c.geom1, c.geom2} & robot and wall in (c.geom1, c.geom2)
                               for c in d.contact[: d.ncon])
            cube = obs["achieved_goal"]
            rows.append({"success": bool(info["is_success"]),
                         "behind": bool(abs(goal[0] - centre[0]) < half_x + 0.02 and goal[1] < centre[1]),
                         "goal_from_wall": [round(float(v), 3) for v in (goal - centre)[:2]] + [round(float(goal[2] - start[2]), 3)],
                         "cube_from_wall": [round(float(v), 3) for v in (cube - centre)[:2]] + [round(float(cube[2] - start[2]), 3)],
                         "robot_on_wall_steps": int(touched)})
    finally:
        env.close()
    for r in rows:
        if not r["success"]:
            print(f"failed: goal behind the wall {r['behind']}, goal {r['goal_from_wall']}, cube {r['cube_from_wall']} "
                  f"(m from the wall's centre; z from the cube's start), robot on the wall {r['robot_on_wall_steps']} steps")
    fails = [r for r in rows if not r["success"]]
    out = {"run": str(args.run), "policy": args.policy, "stage": args.stage, "episodes": len(rows),
           "success": sum(r["success"] for r in rows) / len(rows)}
    for name, key in (("behind", True), ("elsewhere", False)):
        sub = [r for r in rows if r["behind"] == key]
        out[f"goals_{name}"] = {"episodes": len(sub), "successes": sum(r["success"] for r in sub)}
    out["failures"] = len(fails)
    out["failures_cube_on_its_side"] = sum(r["cube_from_wall"][1] > 0.1 for r in fails)
    out["failures_robot_on_wall"] = sum(r["robot_on_wall_steps"] > 0 for r in fails)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
