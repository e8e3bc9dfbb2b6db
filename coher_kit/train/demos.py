"""Scripted pick-and-place demonstrations for learning from demonstrations (Nair et al. 2018).

Nair et al., "Overcoming Exploration in Reinforcement Learning with Demonstrations" (ICRA 2018)
taught DDPG + HER to pick, place and stack from a few demonstrations: the demonstrations stay in a
buffer of their own, every gradient batch takes a share of its transitions from it (relabelled by
HER like the rest), and the actor gets a behaviour-cloning loss on those transitions wherever the
critic rates the demonstrated action above the actor's (the Q-filter). The OpenAI baselines HER
code implements it with 100 demonstrations, 128 of each 1,024-transition batch, and the loss
weights 0.001 (-Q) and 0.0078 (summed squared action error); the trainer's `demo_*` and
`bc_weight` settings follow it (coher_kit/train/ddpg.py).

The demonstrations here are played by `ScriptedPickAndPlace` (above the cube with open fingers,
down, close, carry to the goal) before training starts, with the env's own tasks drawn from
(seed, 7). Either once, on the curriculum's first stage with its obstacles removed (the env's
difficulty 0: the script carries in a straight line; `demo_stages: first`), or on every stage with
its obstacles (`demo_stages: each`, tasks from (seed, 7, stage)), the carry then following
`CarryPlanner`'s path over and around them. They are a function of (curriculum, seed, number)
alone, so a resumed run plays them again instead of storing them. Only the episodes that end at
their goal are kept, as recorded demonstrations would be.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from coher_kit.train.envs import Rollouts, TrainTask

TOO_FEW = ("demo_episodes: the scripted pick-and-place reached its goal in {ok} of {tries} episodes on stage "
           "'{stage}' of {task} ({how}), fewer than the {n} asked for; --set demo_episodes=0 trains "
           "without demonstrations")
TRIES_PER_DEMO = 3  # at most this many scripted episodes per demonstration asked for
GIVE_UP_AFTER = 20  # ... and none at all once this many in a row failed at the start


Box = tuple[np.ndarray, np.ndarray, np.ndarray]  # centre, half extents, rotation (columns: box axes)


class CarryPlanner:
    """A collision-free path for the hand holding the cube through a stage's obstacles: the straight
    segment where it is free, else the shortest path on a grid of `STEP_M` over the workspace
    (scipy.sparse.csgraph.dijkstra, 26 neighbours), pulled taut by shortcuts that stay free.

    A grip position is free when the hand's bounding box around it (`extents`: lo, hi relative to
    the grip, the env's `hand_extents`) stays `CLEARANCE_M` away from every box (for a rotated box,
    the hand's box rotated into its frame and bounded again), checked at points `STEP_M` / 4 apart
    along a segment; `lo`/`hi` bound the workspace. A start or goal that is not free (a goal close
    to a wall) is joined to its nearest free node in a straight line. The graph is built on the
    first plan that needs it and kept."""

    STEP_M = 0.02
    CLEARANCE_M = 0.015

    def __init__(self, boxes: list[Box], lo, hi, extents=((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))):
        e_lo, e_hi = (np.asarray(v, float) for v in extents)
        corners = np.array([[(e_lo, e_hi)[k >> i & 1][i] for i in range(3)] for k in range(8)])
        self.boxes = []
        for c, h, r in boxes:
            c, h, r = (np.asarray(v, float) for v in (c, h, r))
            local = corners @ r  # the hand's corners in the box frame
            self.boxes.append((c, r, -h - local.max(0) - self.CLEARANCE_M, h - local.min(0) + self.CLEARANCE_M))
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
        self._graph = None

    def blocked(self, pts: np.ndarray) -> np.ndarray:
        """[n, 3] grip positions -> [n] bool: the hand there would come too close to a box."""
        pts = np.atleast_2d(pts)
        out = np.zeros(len(pts), bool)
        for c, r, b_lo, b_hi in self.boxes:
            q = (pts - c) @ r
            out |= np.all((q >= b_lo) & (q <= b_hi), axis=1)
        return out

    def free_segment(self, a, b) -> bool:
        n = max(2, int(np.ceil(np.linalg.norm(np.subtract(b, a)) / (self.STEP_M / 4))) + 1)
        return not self.blocked(np.linspace(a, b, n)).any()

    def _build(self):
        from scipy.sparse import coo_matrix

        shape = tuple(int(k) for k in np.floor((self.hi - self.lo) / self.STEP_M).astype(int) + 1)
        axes = [self.lo[i] + self.STEP_M * np.arange(shape[i]) for i in range(3)]
        nodes = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        free = ~self.blocked(nodes)
        idx = np.arange(len(nodes)).reshape(shape)
        rows, cols, lens = [], [], []
        for d in np.array(np.meshgrid([0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij")).reshape(3, -1).T:
            if tuple(d) <= (0, 0, 0):  # each undirected edge once: half of the 26 directions
                continue
            src = idx[tuple(slice(max(0, -k), shape[i] - max(0, k)) for i, k in enumerate(d))].ravel()
            dst = idx[tuple(slice(max(0, k), shape[i] - max(0, -k)) for i, k in enumerate(d))].ravel()
            ok = free[src] & free[dst]
            for t in (0.25, 0.5, 0.75):  # and no corner of a box between them
                ok[ok] &= ~self.blocked(nodes[src[ok]] + t * self.STEP_M * d)
            rows.append(src[ok]), cols.append(dst[ok])
            lens.append(np.full(int(ok.sum()), self.STEP_M * float(np.linalg.norm(d))))
        n = len(nodes)
        graph = coo_matrix((np.concatenate(lens), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
        self._graph = (nodes, free, graph)

    def _nearest_free(self, p) -> int:
        nodes, free, _ = self._graph
        d = np.linalg.norm(nodes - p, axis=1)
        d[~free] = np.inf
        return int(np.argmin(d))

    def plan(self, start, goal) -> np.ndarray | None:
        """Waypoints [k, 3] from start to goal (both included), or None where no free path exists."""
        from scipy.sparse.csgraph import dijkstra

        start, goal = np.asarray(start, float), np.asarray(goal, float)
        if self.free_segment(start, goal):
            return np.stack([start, goal])
        if self._graph is None:
            self._build()
        nodes, free, graph = self._graph
        a, b = self._nearest_free(start), self._nearest_free(goal)
        _, pred = dijkstra(graph, directed=False, indices=a, return_predecessors=True)
        if a != b and pred[b] < 0:
            return None
        chain = [b]
        while chain[-1] != a:
            chain.append(int(pred[chain[-1]]))
        pts = [start, *nodes[chain[::-1]], goal]
        taut, i = [pts[0]], 0  # shortcuts: from each kept point to the farthest one in free sight
        while i < len(pts) - 1:
            j = len(pts) - 1
            while j > i + 1 and not self.free_segment(pts[i], pts[j]):
                j -= 1
            taut.append(pts[j])
            i = j
        return np.stack(taut)


def carry_planner(env) -> CarryPlanner | None:
    """The planner for the env's current stage and difficulty, for the hand as it holds the cube now
    (None without obstacles): the workspace is the table's footprint, from the table top to
    `CARRY_TOP_M` above it."""
    boxes = env.obstacle_boxes()
    if not boxes:
        return None
    cur = env.curriculum
    half = np.array([cur.table.size_m[0] / 2, cur.table.size_m[1] / 2])
    top = np.asarray(env.world_from_table_m, float)
    lo = np.array([*(top[:2] - half), top[2] + cur.object.half_size_m])
    hi = np.array([*(top[:2] + half), top[2] + CARRY_TOP_M])
    return CarryPlanner(boxes, lo, hi, env.hand_extents(with_object=True))


CARRY_TOP_M = 0.6  # above the table top: the planner's ceiling (the curricula's air goals reach 0.45)


class ScriptedPickAndPlace:
    """Above the cube with the fingers open, down to it, close, then carry it to the goal (lifting it
    on the way), in Fetch actions: 5 cm per unit of the first three, the fourth the fingers'
    command. One instance per episode and env copy; `act` takes one dict observation.

    With `planner` (a function of no arguments returning a CarryPlanner or None, called when the
    carry starts) the carry follows the planner's path around the obstacles, aiming `LOOKAHEAD_M`
    ahead along it; without one, or where it finds no path, a straight line to the goal. `reset`
    starts a new episode (as `rehearse` calls it)."""

    HOVER_M = 0.08  # height above the cube of the first waypoint
    CLOSE_STEPS = 6  # steps the fingers close before the carry starts
    LOOKAHEAD_M = 0.03

    def __init__(self, planner: Callable[[], CarryPlanner | None] | None = None):
        self.planner = planner
        self.reset()

    def reset(self) -> None:
        """Back to the first phase, with no path: a new episode."""
        self.phase, self.closed_for, self.path, self.along = "above", 0, None, 0.0

    def act(self, obs: dict) -> np.ndarray:
        o = obs["observation"]
        grip, cube, goal = o[:3], o[3:6], obs["desired_goal"]
        if self.phase == "above":
            target, g = cube + (0.0, 0.0, self.HOVER_M), 1.0
            if np.linalg.norm(grip[:2] - cube[:2]) < 0.01 and abs(grip[2] - target[2]) < 0.02:
                self.phase = "down"
        elif self.phase == "down":
            target, g = cube, 1.0
            if np.linalg.norm(grip - cube) < 0.01:
                self.phase = "close"
        elif self.phase == "close":
            target, g = cube, -1.0
            self.closed_for += 1
            if self.closed_for >= self.CLOSE_STEPS:
                self.phase = "carry"
                planner = None if self.planner is None else self.planner()
                if planner is not None:
                    self.path = planner.plan(grip, goal)
        else:
            target, g = (goal if self.path is None else self._carrot(grip)), -1.0
        return np.array([*np.clip((target - grip) / 0.05, -1.0, 1.0), g], dtype=np.float32)

    __call__ = act

    def _carrot(self, grip: np.ndarray) -> np.ndarray:
        """The path point LOOKAHEAD_M beyond the grip's projection on the path (never going back)."""
        seg = np.diff(self.path, axis=0)
        lens = np.linalg.norm(seg, axis=1)
        ends = np.concatenate([[0.0], np.cumsum(lens)])
        best, best_d = self.along, np.inf
        for i, (p, v, n) in enumerate(zip(self.path[:-1], seg, lens)):
            t = float(np.clip(np.dot(grip - p, v) / max(n * n, 1e-12), 0.0, 1.0))
            d = float(np.linalg.norm(p + t * v - grip))
            if ends[i] + t * n >= self.along - 1e-9 and d < best_d:
                best, best_d = ends[i] + t * n, d
        self.along = best
        s = min(best + self.LOOKAHEAD_M, ends[-1])
        i = min(int(np.searchsorted(ends, s, side="right")) - 1, len(seg) - 1)
        return self.path[i] + (s - ends[i]) / max(lens[i], 1e-12) * seg[i]


class _Batched:
    """One scripted controller per env copy, for `Rollouts.run` (batched observations)."""

    def __init__(self, n: int, planner: Callable[[], CarryPlanner | None] | None = None):
        self.scripts = [ScriptedPickAndPlace(planner) for _ in range(n)]

    def __call__(self, obs: dict) -> np.ndarray:
        return np.stack([s.act({k: v[i] for k, v in obs.items()}) for i, s in enumerate(self.scripts)])


def record_demonstrations(task: TrainTask, n: int, seed: int, stage: int = 0,
                          obstacles: bool = False) -> dict[str, np.ndarray]:
    """n successful scripted episodes on `stage` of the task, tasks drawn from (seed, 7) on stage 0
    and (seed, 7, stage) on the others. Without `obstacles` the stage's obstacles are removed (where
    the env can: `set_difficulty(0)`) and the script carries in a straight line; with them, it
    carries along CarryPlanner's path around them.

    Returns obs [n, T+1, o], ag [n, T+1, g], g [n, T, g], actions [n, T, a] (float32, as
    `Rollouts.run`) and tries (the episodes played). Raises ValueError when fewer than n of
    TRIES_PER_DEMO * n episodes succeed (a task the script cannot solve: an obstacle in the way, a
    blocked gripper)."""
    roll = Rollouts(task.make_env, 1, task.episode_steps, processes=False)
    try:
        roll.set_stage(stage)
        env = roll.vec.envs[0].unwrapped
        planners: dict = {}

        def planner() -> CarryPlanner | None:  # one per stage and hand size (the graph is kept)
            lo, hi = env.hand_extents(with_object=True)
            key = (np.round(lo, 2).tobytes(), np.round(hi, 2).tobytes())
            if key not in planners:
                planners[key] = carry_planner(env)
            return planners[key]

        if not obstacles and callable(getattr(env, "set_difficulty", None)):
            roll.vec.call("set_difficulty", 0.0)
        can_plan = obstacles and callable(getattr(env, "obstacle_boxes", None))
        roll.seed(int(np.random.SeedSequence([seed, 7] + ([stage] if stage else [])).generate_state(1)[0]))
        kept: list[dict[str, np.ndarray]] = []
        tries = 0
        while len(kept) < n and tries < TRIES_PER_DEMO * n and (kept or tries < GIVE_UP_AFTER):
            ep = roll.run(_Batched(1, planner if can_plan else None))
            tries += 1
            if ep["success"][0] > 0:
                kept.append(ep)
    finally:
        roll.close()
    if len(kept) < n:
        raise ValueError(TOO_FEW.format(ok=len(kept), tries=tries, stage=task.stage_names[stage], task=task.name, n=n,
                                        how="with its obstacles" if obstacles else "its obstacles removed"))
    out = {k: np.concatenate([ep[k] for ep in kept]) for k in ("obs", "ag", "g", "actions")}
    out["tries"] = np.array(tries)
    return out
