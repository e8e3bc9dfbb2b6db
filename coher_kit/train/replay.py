"""Episodic replay buffer with HER "future" relabelling and energy-based prioritisation.

Whole episodes of exactly T steps are stored in ring arrays (the oldest episode is overwritten
when full). A sample picks an episode (uniformly, or with probability proportional to its
trajectory energy: Zhao & Tresp 2018, as in the HGG/COHER code), a time step t uniformly, and
with probability `her_ratio` replaces the desired goal by the achieved goal of a step in
t+1..T of the SAME episode; the reward is recomputed with the env's vectorised compute_reward.
With `n_step` = n > 1 a sample carries the n-step return instead: r = sum over i < k of
gamma^i r(ag_t+i+1, goal), o2 = the observation k steps on and discount = gamma^k, with
k = min(n, T - t) (the return is cut at the episode's end; Fetch episodes have no terminal state).
Every episode is tagged with the stage it was played on. With `current_share` = s > 0, round(s n)
of the n episodes of a sample come from the episodes of the newest episode's stage (the current
stage, for the trainer) and the rest from the whole buffer, with the same prioritisation inside each
part; with s = 0 (the paper) the tags are not used and the draws are as without them.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

G_MPS2 = 9.81
EMPTY_MESSAGE = "cannot sample: the replay buffer holds no complete episode yet (store an episode first)"


class EmptyReplayError(RuntimeError):
    """Sampling before the first episode was stored."""


class ReplaySamples(NamedTuple):
    """A sampled batch of n transitions (as Stable-Baselines3's ReplayBufferSamples), numpy arrays.

    With n_step 1, k = 1 everywhere: r is r1, o2 is o_next and discount is gamma.
    """

    o: np.ndarray  # [n, o] observation at step t
    g: np.ndarray  # [n, g] the goal: the episode's desired goal, or a relabelled 'future' one
    a: np.ndarray  # [n, a] the action taken at t
    r: np.ndarray  # [n] the k-step return under g (k = min(n_step, T - t))
    o2: np.ndarray  # [n, o] the observation k steps on: where the critic target bootstraps
    discount: np.ndarray  # [n] gamma^k, float32: multiplies the target's Q
    steps: np.ndarray  # [n] k
    r1: np.ndarray  # [n] the 1-step reward under g
    o_next: np.ndarray  # [n, o] the observation at t + 1 (the normaliser's and the 1-step target's)
    ag2: np.ndarray  # [n, g] the achieved goal after the step
    episode: np.ndarray  # [n] slot of the episode drawn
    t: np.ndarray  # [n] step drawn
    future: np.ndarray  # [n] step of the relabelling goal (used where her is True)
    her: np.ndarray  # [n] bool: the goal was relabelled

    def take(self, idx: np.ndarray) -> "ReplaySamples":
        """The transitions at positions idx (CHER's selection from its candidates)."""
        return ReplaySamples(*(field[idx] for field in self))


def trajectory_energy(ag: np.ndarray, dt_s: float, clip: float, mass_kg: float = 1.0) -> np.ndarray:
    """Energy of achieved-goal trajectories ag [..., T+1, g] (positions, metres), EBP style.

    E_t = m g (z_t - z_0) + 0.5 m |(x_t - x_{t-1}) / dt|^2 for t = 1..T (z = third coordinate when
    there is one, else no potential term); dE_1 = E_1, dE_t = E_t - E_{t-1}; each clipped to
    [0, clip] and summed. Returns [...] (joules for m = 1 kg).
    """
    ag = np.asarray(ag, dtype=np.float64)
    vel = np.diff(ag, axis=-2) / dt_s
    energy = 0.5 * mass_kg * np.sum(vel**2, axis=-1)
    if ag.shape[-1] >= 3:
        energy = energy + mass_kg * G_MPS2 * (ag[..., 1:, 2] - ag[..., :1, 2])
    d_energy = np.concatenate([energy[..., :1], np.diff(energy, axis=-1)], axis=-1)
    return np.clip(d_energy, 0.0, clip).sum(-1)


class EpisodeReplay:
    """Ring buffer of `capacity` episodes of `episode_steps` steps.

    obs [T+1, o], achieved goals ag [T+1, g], desired goals g [T, g], actions [T, a], float32.
    reward_fn(achieved [n, g], desired [n, g], infos) -> rewards [n] (the env's compute_reward).
    """

    def __init__(self, capacity: int, episode_steps: int, obs_dim: int, goal_dim: int, act_dim: int,
                 reward_fn: Callable, her_ratio: float = 0.8, prioritization: str = "uniform",
                 energy_clip: float = 0.5, energy_dt_s: float = 0.04, n_step: int = 1, gamma: float = 0.98,
                 current_share: float = 0.0):
        if not 0.0 <= current_share <= 1.0:
            raise ValueError(f"current_share must be in [0, 1], got {current_share}")
        if n_step < 1:
            raise ValueError(f"n_step must be >= 1, got {n_step}")
        if prioritization not in ("uniform", "energy"):
            raise ValueError(f"unknown prioritization '{prioritization}' (uniform or energy)")
        self.capacity, self.T = capacity, episode_steps
        self.reward_fn, self.her_ratio = reward_fn, her_ratio
        self.prioritization, self.energy_clip, self.energy_dt_s = prioritization, energy_clip, energy_dt_s
        self.n_step, self.gamma, self.current_share = n_step, gamma, current_share
        T = episode_steps
        self.obs = np.zeros((capacity, T + 1, obs_dim), np.float32)
        self.ag = np.zeros((capacity, T + 1, goal_dim), np.float32)
        self.g = np.zeros((capacity, T, goal_dim), np.float32)
        self.actions = np.zeros((capacity, T, act_dim), np.float32)
        self.energy = np.zeros(capacity, np.float64)
        self.stage = np.full(capacity, -1, np.int32)  # stage each episode was played on (-1: unknown)
        self._current_slots: np.ndarray | None = None  # slots of the current stage (cache; None: stale)
        self.size = 0  # episodes held
        self.next = 0  # slot the next episode goes to
        self.episodes_added = 0

    @property
    def current_stage(self) -> int:
        """The newest episode's stage (-1 while empty or unknown)."""
        return int(self.stage[(self.next - 1) % self.capacity]) if self.size > 0 else -1

    @property
    def steps_added(self) -> int:
        """Transitions ever stored (the warm-up counter)."""
        return self.episodes_added * self.T

    def add(self, obs: np.ndarray, ag: np.ndarray, g: np.ndarray, actions: np.ndarray, stage: int = 0) -> np.ndarray:
        """Store n episodes (arrays with a leading episode axis), played on `stage`. Returns their slots."""
        n = obs.shape[0]
        if obs.shape[1] != self.T + 1 or g.shape[1] != self.T or actions.shape[1] != self.T:
            raise ValueError(f"episodes must have {self.T} steps (obs {self.T + 1}); got obs {obs.shape}, g {g.shape}")
        slots = (self.next + np.arange(n)) % self.capacity
        self.obs[slots], self.ag[slots], self.g[slots], self.actions[slots] = obs, ag, g, actions
        if self.prioritization == "energy":
            self.energy[slots] = trajectory_energy(ag, self.energy_dt_s, self.energy_clip)
        self.stage[slots] = int(stage)
        self._current_slots = None
        self.next = int((self.next + n) % self.capacity)
        self.size = int(min(self.capacity, self.size + n))
        self.episodes_added += n
        return slots

    def _episodes(self, n: int, rng: np.random.Generator) -> np.ndarray:
        if self.current_share > 0:
            if self._current_slots is None:
                self._current_slots = np.flatnonzero(self.stage[: self.size] == self.current_stage)
            cur = self._current_slots
            if 0 < cur.size < self.size:  # otherwise both parts are the whole buffer
                k = int(round(self.current_share * n))
                return np.concatenate([cur[self._pick(k, rng, cur)], self._pick(n - k, rng)])
        return self._pick(n, rng)

    def _pick(self, n: int, rng: np.random.Generator, among: np.ndarray | None = None) -> np.ndarray:
        """n positions in `among` (episode slots; default: every stored episode), uniform or by energy."""
        size = self.size if among is None else among.size
        if self.prioritization == "energy":
            e = self.energy[: self.size] if among is None else self.energy[among]
            total = e.sum()
            if total > 0:  # an episode whose trajectory never moved is never replayed (as the code)
                return rng.choice(size, size=n, p=e / total)
        return rng.integers(0, size, size=n)

    def sample(self, n: int, rng: np.random.Generator) -> ReplaySamples:
        """n transitions (see ReplaySamples). With n_step > 1 the return, the bootstrap observation
        and the discount are the n-step ones; the random draws are the same as with n_step 1."""
        if self.size == 0:
            raise EmptyReplayError(EMPTY_MESSAGE)
        ep = self._episodes(n, rng)
        t = rng.integers(0, self.T, size=n)
        future = rng.integers(t + 1, self.T + 1)  # achieved goal after one of the steps t..T-1
        her = rng.random(n) < self.her_ratio
        goal = np.where(her[:, None], self.ag[ep, future], self.g[ep, t])
        ag2 = self.ag[ep, t + 1]
        reward = np.asarray(self.reward_fn(ag2, goal, np.array([{}] * n)), dtype=np.float32).reshape(n)
        o_next = self.obs[ep, t + 1]
        steps = np.minimum(self.n_step, self.T - t)  # k per sample, >= 1
        ret = reward if self.n_step == 1 else self._n_step_return(reward, ep, t, goal, steps)
        o2 = o_next if self.n_step == 1 else self.obs[ep, t + steps]
        return ReplaySamples(o=self.obs[ep, t], g=goal, a=self.actions[ep, t], r=ret, o2=o2,
                             discount=(self.gamma ** steps).astype(np.float32), steps=steps, r1=reward,
                             o_next=o_next, ag2=ag2, episode=ep, t=t, future=future, her=her)

    def _n_step_return(self, reward: np.ndarray, ep: np.ndarray, t: np.ndarray, goal: np.ndarray,
                       steps: np.ndarray) -> np.ndarray:
        """sum over i < k of gamma^i r(ag_t+i+1, goal), from the 1-step rewards `reward` (float32)."""
        ret = reward.astype(np.float64)
        for i in range(1, self.n_step):
            live = np.flatnonzero(steps > i)
            if live.size == 0:
                break
            r_i = self.reward_fn(self.ag[ep[live], t[live] + i + 1], goal[live], np.array([{}] * live.size))
            ret[live] += self.gamma**i * np.asarray(r_i, dtype=np.float64).reshape(live.size)
        return ret.astype(np.float32)

    # --- checkpointing ------------------------------------------------------------------------

    def state_dict(self) -> dict[str, np.ndarray]:
        """The filled part of the buffer and its counters (numpy arrays, for np.savez)."""
        k = self.size
        return {"obs": self.obs[:k], "ag": self.ag[:k], "g": self.g[:k], "actions": self.actions[:k],
                "energy": self.energy[:k], "stage": self.stage[:k], "counters": np.array([self.size, self.next, self.episodes_added])}

    def load_state_dict(self, state: dict[str, np.ndarray], stages: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        """stages(episode numbers) -> their stages: the tags of a state saved before episodes were tagged
        (without it they stay unknown, -1)."""
        size, nxt, added = (int(v) for v in state["counters"])
        if state["obs"].shape[1:] != self.obs.shape[1:] or size > self.capacity:
            raise ValueError(f"replay state of shape {state['obs'].shape} does not fit this buffer {self.obs.shape}")
        self.obs[:size], self.ag[:size], self.g[:size] = state["obs"], state["ag"], state["g"]
        self.actions[:size], self.energy[:size] = state["actions"], state["energy"]
        self.size, self.next, self.episodes_added = size, nxt, added
        self.stage[:] = -1
        if "stage" in state:
            self.stage[:size] = state["stage"]
        elif stages is not None and size > 0:
            self.stage[:size] = stages(self.episode_numbers()[:size])
        self._current_slots = None

    def episode_numbers(self) -> np.ndarray:
        """[capacity] the 0-based number (in the order stored) of the episode in each slot; -1 if empty."""
        slot = np.arange(self.capacity)
        newest = self.episodes_added - 1  # in slot (next - 1) % capacity
        num = newest - (self.next - 1 - slot) % self.capacity
        return np.where(slot < self.size, num, -1)


def scaled_threshold(reward_fn: Callable, scale: float) -> Callable:
    """reward_fn (a sparse reward of |achieved - desired| against a distance threshold) with that
    threshold times `scale`: |d + (a - d) / scale - d| > threshold  <=>  |a - d| > scale * threshold."""
    if scale == 1.0:
        return reward_fn

    def fn(achieved, desired, info):
        desired = np.asarray(desired)
        return reward_fn(desired + (np.asarray(achieved) - desired) / scale, desired, info)

    return fn
