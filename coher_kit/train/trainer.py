"""The training loop: DDPG + HER on the stages of a curriculum, shifted by the COHER scheduler.

Per round: every env copy plays one episode (random actions during warm-up, else the explorative
policy); the episodes go to the replay; for each episode the normaliser is updated from a replay
batch, then `batches_per_episode` gradient batches and a polyak step follow (authors' loop,
learner/normal.py). When the scheduler says so, `test_rollouts` deterministic episodes on the
current stage measure success (info["is_success"] after the last step) and the scheduler may
shift the stage; networks, normaliser and replay carry over. An "episode" is one training
episode of T steps; test rollouts are not counted.

With `overlap_updates` a learner thread runs a round's batches while the next round is played
with a snapshot of the policy (torch and MuJoCo release the GIL in their kernels, so one core
steps while the other learns). With `collector: process` the episodes are played in a worker
process instead (coher_kit.train.collector), which takes the acting and the physics out of this
interpreter; the numbers are the same. Every order is deterministic for a seed.
"""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import torch

from coher_kit.train.config import TrainConfig, demo_batch, hgg_goal_stages, shifts_stages
from coher_kit.train.collector import EpisodePolicy, ProcessRollouts
from coher_kit.train.ddpg import DDPGAgent, DivergedError, PolicySnapshot
from coher_kit.train.envs import STOP_SIGNALS, Rollouts, TrainTask
from coher_kit.train.replay import EpisodeReplay, ReplaySamples, scaled_threshold
from coher_kit.train.rundir import RunDir
from coher_kit.train.scheduler import SchedulerState, Shift, StageScheduler
from coher_kit.train.difficulty import DifficultyScheduler
from coher_kit.train.timing import PartClock, wall_by_stage

INTERRUPTED_MESSAGE = "interrupted: saved a checkpoint at episode {episodes}; continue with --resume"
TERMINATED_MESSAGE = "terminated (SIGTERM): saved a checkpoint at episode {episodes}; continue with --resume"


class TrainingError(RuntimeError):
    """Training stopped (diverged); the message says where the last good checkpoint is."""


@dataclass
class TrainResult:
    state: SchedulerState
    env_steps: int
    shifts: list[Shift]
    metrics: list[dict]
    wall_s: float = 0.0
    stop_signal: int = 0  # the signal that stopped the run early (SIGINT or SIGTERM), 0 if none

    @property
    def interrupted(self) -> bool:
        return self.stop_signal != 0

    @property
    def solved(self) -> bool:
        return self.state.reason == "passed"


def resolve_device(name: str) -> torch.device:
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda: no CUDA device is available to torch here; use --device cpu")
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    return torch.device(name)


def make_scheduler(task: TrainTask, cfg: TrainConfig) -> StageScheduler | DifficultyScheduler:
    """The run's scheduler: COHER's stages (or the last stage for the baselines), or with
    `difficulty: auto` the continuous difficulty on the last stage."""
    every = cfg.eval_every_episodes or task.eval_every_episodes
    if cfg.difficulty == "auto":
        return DifficultyScheduler(delta=task.stage_deltas[-1], stage=task.num_stages - 1, eval_every=every,
                                   max_episodes=cfg.max_episodes, start_step=cfg.difficulty_step,
                                   min_step=min(cfg.difficulty_min_step, cfg.difficulty_step),
                                   collapse=cfg.difficulty_collapse, promotion=cfg.promotion)
    return StageScheduler(deltas=task.stage_deltas, eval_every=every, max_episodes=cfg.max_episodes,
                          method="coher" if shifts_stages(cfg) else "her", promotion=cfg.promotion)


def set_seeds(seed: int, threads: int | None) -> np.random.Generator:
    torch.manual_seed(seed)
    # Half the cores by default: the env workers use the rest. Oversubscribed OpenMP threads spin
    # and made updates 4x slower on a busy 2-core machine.
    torch.set_num_threads(threads or max(1, min(4, (os.cpu_count() or 1) // 2)))
    return np.random.default_rng(seed)


class _StopFlag:
    """First Ctrl-C (or SIGTERM: a batch scheduler's preemption, a service manager, `kill`) asks the
    loop to stop at the next safe point and save; a second one aborts at once.

    A second signal within `grace_s` of the first is the same request delivered twice, not a second
    Ctrl-C: a sweep forwards SIGINT to its runs, and `pkill -INT -f` or a signal to the process group
    can reach a run directly as well. Counting that as "abort" lost the runs' last checkpoints."""

    GRACE_S = 1.0

    def __init__(self, grace_s: float = GRACE_S, clock: Callable[[], float] = time.monotonic) -> None:
        self.requested = False
        self.signum = 0
        self.grace_s, self._clock = grace_s, clock
        self._first = 0.0
        self._old: dict = {}

    def __enter__(self) -> _StopFlag:
        if threading.current_thread() is threading.main_thread():
            self._old = {sig: signal.signal(sig, self._handle) for sig in STOP_SIGNALS}
        return self

    def _handle(self, signum, frame) -> None:
        now = self._clock()
        if not self.requested:
            self.requested, self.signum, self._first = True, int(signum), now
        elif now - self._first >= self.grace_s:
            raise KeyboardInterrupt

    def __exit__(self, *exc) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


@dataclass
class _Accum:
    """Losses since the last evaluation."""

    sums: dict[str, float] = field(default_factory=dict)
    n: int = 0

    def add(self, stats: dict[str, float]) -> None:
        for k, v in stats.items():
            self.sums[k] = self.sums.get(k, 0.0) + v
        self.n += 1

    def means(self) -> dict[str, float]:
        return {k: v / self.n for k, v in self.sums.items()} if self.n else {}


@dataclass
class _GoalMoves:
    """How far the training episodes since the last evaluation moved their achieved goal (the cube).

    An episode moved it when the achieved goal left the training reward's radius around where it
    started at some step: the reward of reaching the start, recomputed with the replay's reward
    function (the env's compute_reward, radius scaled by reward_threshold_scale), fell below its
    value at the start. Only such an episode gives 'future' goals that a still policy does not
    reach already, so the share tells whether a stage-1 plateau is short of object contact.
    """

    episodes: int = 0
    moved: int = 0
    shift_sum: float = 0.0

    def add(self, ag: np.ndarray, reward_fn: Callable) -> None:
        n, steps, dim = ag.shape  # [episodes, T + 1, goal]
        start = np.broadcast_to(ag[:, :1], ag.shape).reshape(-1, dim)
        r = np.asarray(reward_fn(ag.reshape(-1, dim), start, np.array([{}] * (n * steps))), dtype=np.float64)
        r = r.reshape(n, steps)
        self.moved += int(np.sum((r < r[:, :1]).any(axis=1)))
        self.shift_sum += float(np.linalg.norm(ag[:, -1] - ag[:, 0], axis=-1).sum())
        self.episodes += n

    def row(self) -> dict[str, float]:
        if not self.episodes:
            return {"goal_moved_share": math.nan, "goal_shift": math.nan}
        return {"goal_moved_share": round(self.moved / self.episodes, 4),
                "goal_shift": round(self.shift_sum / self.episodes, 5)}


@dataclasses.dataclass(frozen=True)
class EvalOutcome:
    """One evaluation's test rollouts: `played` of `planned`, `successes` of them succeeded.

    decision: True / False when the rollouts ended early because promotion was certain / out of
    reach (then success is the rate over the rollouts played), None when all were played."""

    success: float
    played: int
    successes: int
    planned: int
    decision: bool | None = None

    def lower(self) -> float:
        """The success rate over all planned rollouts if every unplayed one failed."""
        return self.successes / self.planned

    def upper(self) -> float:
        """... and if every unplayed one succeeded."""
        return (self.successes + self.planned - self.played) / self.planned

    def decisive(self) -> float:
        """The rate that decides promotion: the full rate, or the bound on the decided side."""
        if self.decision is None:
            return self.success
        return self.lower() if self.decision else self.upper()


class Trainer:
    """One run of (task, config). `run_dir` None: nothing written (tests, benchmarks).

    reporter, when given, gets a dict after every round ("kind": "round": episodes, stage,
    episodes_per_s) and after every evaluation ("kind": "evaluation": the metrics row).
    """

    def __init__(self, task: TrainTask, cfg: TrainConfig, run_dir: RunDir | None = None,
                 reporter: Callable[[dict], None] | None = None):
        self.task, self.cfg, self.run_dir, self.reporter = task, cfg, run_dir, reporter
        self.device = resolve_device(cfg.device)
        self.rng = set_seeds(cfg.seed, cfg.torch_threads)  # replay sampling (the learner)
        self.act_rng = np.random.default_rng([cfg.seed, 1])  # exploration (the actor)
        self.scheduler = make_scheduler(task, cfg)
        self.test_rollouts = cfg.test_rollouts or task.test_rollouts
        if cfg.collector == "process":
            self.rollouts = ProcessRollouts(task.make_env, cfg.num_envs, task.episode_steps)
        else:
            self.rollouts = Rollouts(task.make_env, cfg.num_envs, task.episode_steps)
        self._test: Rollouts | None = None
        try:
            if cfg.test_envs is not None:
                self._test = Rollouts(task.make_env, cfg.test_envs, task.episode_steps, processes=False)
            vec = self.rollouts.vec
            obs_space, act_space = vec.single_observation_space, vec.single_action_space
            self._reward_env = task.make_env()  # HER recomputes rewards with the env's own function
            o, g, a = (obs_space["observation"].shape[0], obs_space["desired_goal"].shape[0], act_space.shape[0])
            self.agent = DDPGAgent(o, g, a, cfg, self.device)
            self.replay = EpisodeReplay(
                cfg.buffer_episodes, task.episode_steps, o, g, a,
                scaled_threshold(self._reward_env.compute_reward, cfg.reward_threshold_scale),
                her_ratio=cfg.her_ratio, prioritization=cfg.prioritization,
                energy_clip=cfg.energy_clip, energy_dt_s=task.energy_dt_s, n_step=cfg.n_step, gamma=cfg.gamma,
                current_share=cfg.current_stage_share)
            self.goals, self.batches = self._plugins()
            free_fingers = not getattr(self._reward_env.unwrapped, "block_gripper", True)
            if cfg.grasp_start_share > 0 and (not vec.call("accepts_task_options")[0] or not free_fingers):
                raise ValueError(f"grasp_start_share: {task.name} has no cube to grasp with free fingers "
                                 "(a pick_and_place curriculum has)")
            self._demo_sets: dict[int, EpisodeReplay] = {}  # stage (0 with demo_stages first) -> demonstrations
            self._demo_tries = 0
            if cfg.demo_episodes > 0:
                if not free_fingers or not getattr(self._reward_env.unwrapped, "has_object", False):
                    raise ValueError(f"demo_episodes: the scripted demonstrations pick and place a cube with free "
                                     f"fingers, and {task.name} has none (a pick_and_place curriculum has)")
                self._demo_tries = self._record_demos(o, g, a, self.scheduler.start().stage)
            self._demo_n = demo_batch(cfg) if self._demo_sets else 0  # demonstrations' rows in a batch
            self._auto = isinstance(self.scheduler, DifficultyScheduler)
            if self._auto and not callable(getattr(self._reward_env, "set_difficulty", None)):
                raise ValueError(f"difficulty auto: the env of {task.name} cannot scale its obstacles "
                                 "(it has no set_difficulty); use a curriculum file")
        except BaseException:
            self.rollouts.close()
            if self._test is not None:
                self._test.close()
            if hasattr(self, "agent"):
                self.agent.close()
            raise
        self.state = self.scheduler.start()
        self.env_steps = 0
        self.wall_offset_s = 0.0  # wall time of earlier sessions of this run (resume)
        self._t0 = time.perf_counter()
        self.last_eval_episodes = -1
        self.best: tuple[int, float] = (-1, -1.0)  # (stage, success) of the best saved policy
        self.shifts: list[Shift] = []
        self.metrics: list[dict] = []
        self._acc = _Accum()
        self._moves = _GoalMoves()
        self.clock = PartClock()  # where the wall time goes (timing.json)
        self._pending: list[int] = []  # gradient batches owed, one entry per episode
        self._learner = None  # the thread collector's learner thread (with overlap_updates)
        if cfg.overlap_updates and cfg.collector == "thread":
            from concurrent.futures import ThreadPoolExecutor

            self._snapshot = PolicySnapshot(self.agent)
            self._learner = ThreadPoolExecutor(1, thread_name_prefix="coher-learner")
        self._last_ckpt_episodes = -1
        self._ckpt_good: str | None = None
        self._env_state: dict | None = None  # the reset streams of a checkpoint, continued by run()

    def _record_demos(self, o: int, g: int, a: int, start: int) -> int:
        """The demonstrations' own buffers (coher_kit/train/demos.py), one for the run or, with
        demo_stages each, one per stage from `start` on (all recorded now: a stage the script
        cannot solve fails the run at its start, not hours in); the normaliser updated with a batch
        of the first (as the baselines HER code does when it loads its demonstrations). Returns the
        scripted episodes played."""
        from coher_kit.train.demos import record_demonstrations

        cfg, tries = self.cfg, 0
        each = cfg.demo_stages == "each"
        for stage in range(start, self.task.num_stages) if each else [0]:
            eps = record_demonstrations(self.task, cfg.demo_episodes, cfg.seed, stage, obstacles=each)
            demos = EpisodeReplay(
                cfg.demo_episodes, self.task.episode_steps, o, g, a, self.replay.reward_fn, her_ratio=cfg.her_ratio,
                prioritization=cfg.prioritization, energy_clip=cfg.energy_clip, energy_dt_s=self.task.energy_dt_s,
                n_step=cfg.n_step, gamma=cfg.gamma)
            demos.add(eps["obs"], eps["ag"], eps["g"], eps["actions"], stage=0)
            self._demo_sets[stage] = demos
            tries += int(eps["tries"])
        first = self._demo_sets[start if each else 0]
        self.agent.update_normalizer(first.sample(cfg.batch_size, self.rng))
        return tries

    @property
    def demos(self) -> EpisodeReplay | None:
        """The demonstrations the batches draw from now (the current stage's with demo_stages
        each, so a shift or a resume switches them), or None without demonstrations."""
        if not self._demo_sets:
            return None
        return self._demo_sets[self.state.stage if self.cfg.demo_stages == "each" else 0]

    def _apply_difficulty(self) -> None:
        """Scale the obstacles of every env copy (training and test) to the scheduler's s."""
        if self._auto:
            for roll in (self.rollouts, self._test):
                if roll is not None:
                    roll.vec.call("set_difficulty", self.state.s)

    def _plugins(self):
        """HGG's goal generation or CHER's batch selection, when the method asks for them."""
        from coher_kit.methods import plugins

        cfg, goals, batches = self.cfg, None, None
        stages = hgg_goal_stages(cfg)
        if stages != ():  # method hgg, or coher with coher_hgg_stages
            n = self.task.num_stages
            if stages is not None and max(stages) >= n:
                key = "hgg_stages" if cfg.method == "hgg" else "coher_hgg_stages"
                raise ValueError(f"{key}: stage {max(stages)} does not exist: {self.task.name} has stages 0-{n - 1}")
            vec = self.rollouts.vec
            if not vec.call("accepts_task_options")[0]:
                raise ValueError(plugins.ERR_NO_OPTIONS.format(env=self.task.name))
            # HGG samples tasks from the copies before any seeded reset: seed them, or the first
            # goals (and the distance scale) would differ from run to run
            vec.call("seed_tasks", cfg.seed + 3_000_017)
            hcfg = plugins.hgg_lib.HGGConfig(c=cfg.hgg_c, L=cfg.hgg_L, pool_size=cfg.hgg_pool_size,
                                             goals_per_cycle=cfg.hgg_goals_per_cycle)
            goals = plugins.HGGGoals(hcfg, cfg.gamma, lambda n: vec.call("sample_tasks", n)[0], self.agent.value,
                                     vec.call("task_facts")[0], np.random.default_rng([cfg.seed, 2]))
        elif cfg.method == "cher":
            batches = plugins.CHERBatches(plugins.cher_lib.CHERConfig(
                candidates=cfg.cher_candidates, selected=cfg.cher_selected, lambda_rate=cfg.cher_lambda_rate))
        return goals, batches

    def _hgg_goals_now(self) -> bool:
        """Whether this round's training episodes get HGG's goals (hgg_stages / coher_hgg_stages)."""
        stages = hgg_goal_stages(self.cfg)
        return self.goals is not None and (stages is None or self.state.stage in stages)

    def _batch(self) -> ReplaySamples:
        k = self._demo_n
        if self.batches is not None:  # CHER's selection, the demonstrations' transitions added to it
            main = self.batches.sample(self.replay, self.rng)
        else:
            main = self.replay.sample(self.cfg.batch_size - k, self.rng)
        if not k:
            return main
        demo = self.demos.sample(k, self.rng)  # last in the batch: DDPGAgent.update's demo_n
        return ReplaySamples(*(np.concatenate(pair) for pair in zip(main, demo)))

    # --- acting -------------------------------------------------------------------------------

    def _policy(self, explore: bool, random_only: bool = False, actor=None,
                hold: np.ndarray | None = None) -> EpisodePolicy:
        return EpisodePolicy(actor or self.agent, self.act_rng, explore, random_only, self.rollouts.episode_steps,
                             hold)

    def evaluate(self, stage: int | None = None, episodes: int | None = None) -> float:
        """Success rate of the deterministic policy over `episodes` test rollouts on `stage`."""
        return self._test_rollouts(self.state.stage if stage is None else stage, episodes or self.test_rollouts).success

    def _test_rollouts(self, stage: int, n: int, decide: Callable[[int, int], bool | None] | None = None,
                       seed: int | None = None) -> "EvalOutcome":
        """Play up to n deterministic test rollouts on `stage`, a batch of env copies at a time.

        decide(successes, played), when given, is asked after every batch and ends the rollouts
        once it returns True or False (the decision no further rollout can change). seed: the
        tasks of these rollouts come from it alone (copy i gets seed + i); the copies' reset
        streams are put back afterwards, so the training tasks never depend on the evaluations.
        """
        roll = self._test if self._test is not None else self.rollouts
        borrowed = roll is self.rollouts  # the training copies go back to the training stage
        saved = roll.state_dict() if seed is not None else None
        if seed is not None:
            roll.seed(seed)
        if not borrowed or stage != self.state.stage:
            roll.set_stage(stage)
        successes: list[float] = []
        decision = None
        try:
            while len(successes) < n and decision is None:
                successes.extend(roll.run(self._policy(explore=False))["success"].tolist())
                if decide is not None and len(successes) < n:
                    decision = decide(int(sum(successes)), len(successes))
        finally:
            if borrowed and stage != self.state.stage:
                roll.set_stage(self.state.stage)
            if saved is not None:
                roll.load_state_dict(saved)
        played = successes[:n]
        return EvalOutcome(float(np.mean(played)), len(played), int(sum(played)), n, decision)

    # --- one round ----------------------------------------------------------------------------

    def _train_round(self) -> None:
        cfg, T = self.cfg, self.task.episode_steps
        before = self.replay.steps_added
        random_only = before < cfg.warmup_steps
        clock, stage = self.clock, self.state.stage
        # HGG's goals before the learner thread may start (its values read the networks)
        with clock.part(stage, "hgg"):
            options = self.goals.options(self.rollouts.num_envs) if self._hgg_goals_now() else None
        options = self._with_grasp_starts(options)
        hold = (np.array([bool(o.get("grasped")) for o in options])
                if options is not None and cfg.grasp_hold_steps > 0 else None)
        if cfg.overlap_updates and cfg.collector == "process":
            # The worker process plays the episodes with the weights sent now while this thread
            # runs the previous round's batches: the same numbers as the thread collector below.
            with clock.part(stage, "acting"):  # the batches run while the worker plays: counted as acting
                self.rollouts.submit(self._policy(explore=True, random_only=random_only, hold=hold), options)
                # on an error, close() collects the episode in flight
                self._run_pending(self.rollouts.busy if cfg.parallel_grads and cfg.grads_yield else None)
                ep = self.rollouts.result()
        elif cfg.overlap_updates:
            # The learner thread works off the previous round's batches while this thread plays
            # the episodes with a snapshot of the policy taken now: one round of policy lag, and
            # the same result whatever the timing (separate generators, the replay is only
            # written after both finished).
            self._snapshot.sync(self.agent)
            with clock.part(stage, "acting"):
                job = self._learner.submit(self._run_pending) if self._pending else None
                try:
                    ep = self.rollouts.run(self._policy(explore=True, random_only=random_only, actor=self._snapshot,
                                                        hold=hold), options)
                finally:
                    if job is not None:
                        job.result()  # re-raises a DivergedError of the learner thread
        else:
            with clock.part(stage, "acting"):
                ep = self.rollouts.run(self._policy(explore=True, random_only=random_only, hold=hold), options)
        with clock.part(stage, "replay"):
            self.replay.add(ep["obs"], ep["ag"], ep["g"], ep["actions"], stage=self.state.stage)
            self._moves.add(ep["ag"], self.replay.reward_fn)
        if self.goals is not None:
            with clock.part(stage, "hgg"):
                self.goals.observe(ep)
        n = ep["obs"].shape[0]
        with clock.part(stage, "normaliser"):
            for i in range(n):
                self.agent.update_normalizer(self.replay.sample(cfg.batch_size, self.rng))
                if before + (i + 1) * T >= cfg.warmup_steps:  # as the code: train once the stored steps reach the warm-up
                    self._pending.append(cfg.batches_per_episode)
        if not cfg.overlap_updates:
            self._run_pending()
        self.env_steps += n * T
        self.state = self.scheduler.add_episodes(self.state, n)

    def _with_grasp_starts(self, options: list[dict] | None) -> list[dict] | None:
        """The round's reset options with `grasped` set for a grasp_start_share of the copies, drawn
        from (seed, episodes so far) alone, so a resumed run draws the same."""
        share, n = self.cfg.grasp_start_share, self.rollouts.num_envs
        if share <= 0:
            return options
        draw = np.random.default_rng([self.cfg.seed, 6, self.state.episodes]).random(n) < share
        return [{**(o or {}), "grasped": bool(g)} for o, g in zip(options or [None] * n, draw)]

    def _run_pending(self, busy: Callable[[], bool] | None = None) -> None:
        """The owed gradient batches; the polyak step after each episode's batches (or each batch).
        busy: while it says True, the gradients are computed on one thread (same numbers)."""
        with self.clock.part(self.state.stage, "updates"):
            self._run_batches(busy)

    def _run_batches(self, busy: Callable[[], bool] | None) -> None:
        for batches in self._pending:
            for _ in range(batches):
                self._acc.add(self.agent.update(self._batch(), parallel=False if busy is not None and busy() else None,
                                                demo_n=self._demo_n))
                if self.cfg.target_update == "batch":
                    self.agent.update_targets()
            if self.cfg.target_update == "episode":
                self.agent.update_targets()
        self._pending = []

    def wall_s(self) -> float:
        """Wall time of the run so far, all sessions, seconds."""
        return self.wall_offset_s + time.perf_counter() - self._t0

    def _evaluation_seed(self) -> int | None:
        """The seed of this evaluation's test tasks (test_seeding 'evaluation'): from the run's seed and
        the evaluation's number only. None ('stream'): the test copies' stream goes on."""
        if self.cfg.test_seeding == "stream":
            return None
        return int(np.random.default_rng([self.cfg.seed, 5, self.state.evaluations]).integers(2**31 - 2**16))

    def _decide(self, n: int) -> Callable[[int, int], bool | None]:
        """After `played` of n test rollouts with `successes`: True when success >= delta is
        certain whatever the others give, False when it is out of reach (and, for the difficulty
        scheduler, its collapse test decided), else None."""
        state = self.state

        def decide(successes: int, played: int) -> bool | None:
            return self.scheduler.settled(state, successes / n, (successes + n - played) / n)
        return decide

    def _evaluate_and_schedule(self) -> None:
        self._run_pending()
        stage = self.state.stage
        n = self.test_rollouts
        with self.clock.part(stage, "evaluation"):
            test = self._test_rollouts(stage, n, self._decide(n) if self.cfg.eval_early_stop else None,
                                       self._evaluation_seed())
        success = test.success
        self.last_eval_episodes = self.state.episodes
        # an early stop decided on bounds: the scheduler gets the bound that decided (the full
        # rate lies on the same side of delta), the metrics the rate over the rollouts played
        before = self.state
        self.state, shift = self.scheduler.record(self.state, test.decisive())
        wall = self.wall_s()
        losses = self._acc.means()
        self._acc = _Accum()
        moves, self._moves = self._moves, _GoalMoves()
        row = {"episodes": self.state.episodes, "env_steps": self.env_steps, "stage": stage,
               "stage_name": self.task.stage_names[stage], "success": success,
               "critic_loss": losses.get("critic_loss", math.nan), "actor_loss": losses.get("actor_loss", math.nan),
               "q_mean": losses.get("q_mean", math.nan), **moves.row(), "updates": self.agent.updates,
               "test_played": test.played, "success_lo": test.lower(), "success_hi": test.upper(),
               "wall_s": round(wall, 3),
               "episodes_per_s": round(self.state.episodes / wall, 3) if wall > 0 else 0.0}
        if self.demos is not None:
            row["bc_loss"] = losses.get("bc_loss", math.nan)
            row["q_filter_pass"] = losses.get("q_filter_pass", math.nan)
        if self._auto:
            row["difficulty"] = before.s  # the s this evaluation measured
        self.metrics.append(row)
        if self.run_dir is not None:
            self.run_dir.append_metrics(row)
            rank = (stage + before.s, success) if self._auto else (stage, success)
            if rank > self.best:
                self.best = rank
                self.run_dir.save_policy("policy_best.pt", self._policy_file(stage, success))
        changed = self.scheduler.change(before, self.state, success) if self._auto else None
        if changed is not None:
            self._apply_difficulty()
            if self.run_dir is not None:
                self.run_dir.append_event({**changed, "env_steps": self.env_steps})
        if shift is not None:
            self.shifts.append(shift)
            if self.run_dir is not None:
                self.run_dir.append_event({"event": "passed" if shift.to_stage is None else "shift",
                                           **dataclasses.asdict(shift), "env_steps": self.env_steps})
            if shift.to_stage is not None:
                self.rollouts.set_stage(shift.to_stage)
                if self.goals is not None:
                    self.goals.new_stage()
        if self.reporter is not None:
            self.reporter({"kind": "evaluation", **row, "finished": self.state.finished})
        if (shift is not None or changed is not None) and self.run_dir is not None:
            self.checkpoint()

    def run(self) -> TrainResult:
        """Train until the last stage is passed or the budget is spent (or Ctrl-C)."""
        self._t0 = time.perf_counter()
        stop_signal = 0
        self.rollouts.seed(self.cfg.seed + 7919 * self.state.episodes)
        self.rollouts.set_stage(self.state.stage)
        self._apply_difficulty()
        if self._test is not None:  # its own stream of test tasks (copy i gets seed + i)
            self._test.seed(self.cfg.seed + 7919 * self.state.episodes + 104_729)
        envs, self._env_state = self._env_state, None
        if envs is not None:  # a resume: the tasks the run would have drawn had it not stopped
            for roll, key in ((self.rollouts, "train"), (self._test, "test")):
                saved = None if roll is None else envs.get(key)
                # num_envs / test_envs changed on resume: other copies, so the fresh seeds above
                if saved is not None and (saved["np_random"] is None or len(saved["np_random"]) == roll.num_envs):
                    roll.load_state_dict(saved)
        if self.run_dir is not None and self.state.episodes == 0:
            mode = self.cfg.demo_stages
            if self.demos is not None and not any(e.get("event") == "demonstrations" and e.get("demo_stages", "first") == mode
                                                  for e in self.run_dir.read_events()):  # a fork may change the mode
                self.run_dir.append_event({"event": "demonstrations", "episodes": self.state.episodes,
                                           "env_steps": self.env_steps, "demonstrations": self.cfg.demo_episodes,
                                           "demo_stages": mode, "tries": self._demo_tries})
            self.checkpoint()  # a resume point from the very start
        with _StopFlag() as stop:
            try:
                while not self.state.finished:
                    self._train_round()
                    if self.reporter is not None:
                        wall = self.wall_s()
                        self.reporter({"kind": "round", "episodes": self.state.episodes, "stage": self.state.stage,
                                       "episodes_per_s": self.state.episodes / wall if wall > 0 else 0.0})
                    if self.scheduler.evaluation_due(self.state) or (
                            self.state.finished and self.last_eval_episodes != self.state.episodes):
                        self._evaluate_and_schedule()
                    if (self.run_dir is not None and not self.state.finished and
                            self.state.episodes - self._last_ckpt_episodes >= self.cfg.checkpoint_every_episodes):
                        self.checkpoint()
                    if stop.requested:
                        stop_signal = stop.signum
                        break
            except DivergedError as e:
                where = f"; the last good checkpoint is {self._ckpt_good}" if self._ckpt_good else ""
                raise TrainingError(f"{e} (episode {self.state.episodes}){where}") from None
        if self.run_dir is not None:
            self.checkpoint()
            if not stop_signal:
                self.run_dir.save_policy("policy_final.pt", self._policy_file(self.state.stage, None))
                self.run_dir.write_summary(self.summary())
        return TrainResult(self.state, self.env_steps, list(self.shifts), list(self.metrics), self.wall_s(),
                           stop_signal)

    def timing(self) -> dict:
        """Where the wall time went, per stage and part (coher_kit/train/timing.py)."""
        return self.clock.table(list(self.task.stage_names), wall_by_stage(self.metrics))

    def summary(self) -> dict:
        return {"task": self.task.name, "method": self.cfg.method, "seed": self.cfg.seed,
                "result": self.state.reason, "episodes": self.state.episodes, "env_steps": self.env_steps,
                "stage": self.state.stage, "stage_name": self.task.stage_names[self.state.stage],
                "shifts": [dataclasses.asdict(s) for s in self.shifts], "wall_s": round(self.wall_s(), 2),
                **({"difficulty": self.state.s} if self._auto else {}),
                "episode_counting": "training episodes of T steps, all stages; test rollouts not counted"}

    def close(self) -> None:
        if self._learner is not None:
            self._learner.shutdown(wait=True)
        self.agent.close()
        self.rollouts.close()
        if self._test is not None:
            self._test.close()
        close = getattr(self._reward_env, "close", None)
        if close is not None:
            close()
        if self.run_dir is not None:
            self.run_dir.close()

    # --- checkpoints --------------------------------------------------------------------------

    def _policy_file(self, stage: int, success: float | None) -> dict:
        return {"format": 1, "task": self.task.name, "stage": stage, "success": success,
                "episodes": self.state.episodes, "obs_dims": self._dims(), "hidden_sizes": list(self.cfg.hidden_sizes),
                **self.agent.policy_state()}

    def _dims(self) -> list[int]:
        vec = self.rollouts.vec
        return [vec.single_observation_space["observation"].shape[0],
                vec.single_observation_space["desired_goal"].shape[0], vec.single_action_space.shape[0]]

    def state_dict(self) -> dict:
        return {"agent": self.agent.state_dict(), "scheduler": dataclasses.asdict(self.state),
                "env_steps": self.env_steps, "wall_s": self.wall_s(), "last_eval_episodes": self.last_eval_episodes,
                "best": list(self.best), "shifts": [dataclasses.asdict(s) for s in self.shifts],
                "metrics": self.metrics, "rng": self.rng.bit_generator.state, "act_rng": self.act_rng.bit_generator.state,
                "torch_rng": torch.get_rng_state(),
                "envs": {"train": self.rollouts.state_dict(), "test": None if self._test is None else self._test.state_dict()},
                "losses": {"sums": dict(self._acc.sums), "n": self._acc.n}, "pending": list(self._pending),
                "goal_moves": dataclasses.asdict(self._moves), "timing": self.clock.state_dict(),
                "config": self.cfg.model_dump(mode="json"), "obs_dims": self._dims(),
                "plugins": {name: p.state_dict() for name, p in (("goals", self.goals), ("batches", self.batches))
                            if p is not None}}

    def load_state_dict(self, state: dict, replay: dict[str, np.ndarray]) -> None:
        self.agent.load_state_dict(state["agent"])
        sched = dict(state["scheduler"])
        # checkpoints of older versions lack it: the last evaluation's episodes, kept beside
        sched.setdefault("evaluated_at", max(0, int(state["last_eval_episodes"])))
        self.state = self.scheduler.restore(sched)
        self.replay.load_state_dict(replay, stages=self._stages_of(state["shifts"]))
        self.env_steps, self.wall_offset_s = int(state["env_steps"]), float(state["wall_s"])
        self._t0 = time.perf_counter()
        self.last_eval_episodes = int(state["last_eval_episodes"])
        self.best = (state["best"][0], float(state["best"][1]))  # a float stage + s rank with --difficulty auto
        self.shifts = [Shift(**s) for s in state["shifts"]]
        self.metrics = list(state["metrics"])
        self.rng.bit_generator.state = state["rng"]
        self.act_rng.bit_generator.state = state["act_rng"]
        torch.set_rng_state(state["torch_rng"])
        # checkpoints of older versions lack these: their runs reseed the envs on resume
        self._env_state = state.get("envs")
        losses = state.get("losses", {"sums": {}, "n": 0})
        self._acc = _Accum(dict(losses["sums"]), int(losses["n"]))
        self._pending = [int(b) for b in state.get("pending", [])]
        # older checkpoints lack it: the first row after the resume counts the episodes since then
        self._moves = _GoalMoves(**state.get("goal_moves", {}))
        self.clock = PartClock(state.get("timing"))  # older checkpoints lack it: counted from the resume
        for name, plugin in (("goals", self.goals), ("batches", self.batches)):
            if plugin is not None and name in state.get("plugins", {}):
                plugin.load_state_dict(state["plugins"][name])
        self._last_ckpt_episodes = self.state.episodes
        if self.state.reason == "budget" and (self.cfg.max_episodes is None or self.state.episodes < self.cfg.max_episodes):
            self.state = dataclasses.replace(self.state, finished=False, reason="")  # a larger budget, or none

    def _stages_of(self, shifts: list[dict]):
        """Episode numbers -> the stage each was played on, from the shifts (checkpoints written before
        the replay tagged its episodes)."""
        ends = np.array([s["episodes"] for s in shifts], np.int64)  # episode number ends[i] is on the next stage
        stages = np.array([shifts[0]["from_stage"] if shifts else self.state.stage]
                          + [self.state.stage if s["to_stage"] is None else s["to_stage"] for s in shifts], np.int32)
        return lambda numbers: stages[np.searchsorted(ends, numbers, side="right")]

    def checkpoint(self) -> None:
        assert self.run_dir is not None
        # the owed batches are saved, not run: a run stopped here and resumed does what it would have
        # done without the stop, and the checkpoint cadence does not change the numbers
        shifts = frozenset(s.episodes for s in self.shifts) if self.cfg.keep_shift_checkpoints else frozenset()
        with self.clock.part(self.state.stage, "checkpoints"):
            path = self.run_dir.save_checkpoint(self.state.episodes, self.state_dict(), self.replay.state_dict(),
                                                keep=self.cfg.keep_checkpoints, protect=shifts)
        self.run_dir.write_timing(self.timing())
        self._last_ckpt_episodes = self.state.episodes
        self._ckpt_good = str(path)

    def resume(self) -> None:
        """Continue from the run directory's latest checkpoint (raises RunDirError if corrupt)."""
        assert self.run_dir is not None
        state, replay, path = self.run_dir.load_checkpoint()
        self.load_state_dict(state, replay)
        self._ckpt_good = str(path)
        self.run_dir.truncate_after(self.state.episodes)
        self.run_dir.tensorboard(purge_step=self.state.episodes + 1)
