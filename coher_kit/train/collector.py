"""Episodes played in a separate process: the collector for `collector: process`.

A worker process holds the env copies (a `Rollouts` of its own) and a copy of the actor. For
each request it receives the actor's weights, the normaliser's statistics and the exploration
generator's state, plays one episode in every copy and sends back the episode and the
generator's new state. The trainer asks for the episode, runs the owed gradient batches in its
own threads while the episode plays, then collects it: the physics and the acting run outside
the learner's interpreter, so they never wait for its lock (the thread collector shares one).
The numbers are the same as with the thread collector: the same weights at the same moment, the
same generator stream, the same env seeds (tested).

The worker is started with `spawn` (the learner has already started torch's threads, which a
forked child must not inherit) and uses one torch thread. Its env copies step one after the other
(a daemonic process may not start processes of its own): with many cores and many copies, the
thread collector's worker processes (num_envs > 1) step them side by side instead.
"""

from __future__ import annotations

import multiprocessing as mp
import traceback
from typing import Any, Callable

import numpy as np

from coher_kit.train.envs import Rollouts, StagedGoalEnv, generator_of, ignore_stop_signals


class CollectorError(RuntimeError):
    """The collector process failed or died; the message carries its traceback."""


def _serve(conn, make_env: Callable[[], StagedGoalEnv], num_envs: int, episode_steps: int) -> None:
    ignore_stop_signals()
    import torch

    from coher_kit.train.ddpg import PolicySnapshot

    torch.set_num_threads(1)
    rollouts = Rollouts(make_env, num_envs, episode_steps, processes=False)
    policy: PolicySnapshot | None = None
    try:
        while True:
            msg = conn.recv()
            kind = msg[0]
            try:
                if kind == "close":
                    conn.send(("ok", None))
                    return
                if kind == "spaces":
                    vec = rollouts.vec
                    reply: Any = (vec.single_observation_space, vec.single_action_space)
                elif kind == "set_stage":
                    reply = rollouts.set_stage(msg[1])
                elif kind == "seed":
                    reply = rollouts.seed(msg[1])
                elif kind == "state":
                    reply = rollouts.state_dict()
                elif kind == "load_state":
                    reply = rollouts.load_state_dict(msg[1])
                elif kind == "call":
                    reply = rollouts.vec.call(msg[1], *msg[2])
                elif kind == "run":
                    _, spec, options = msg
                    if policy is None:
                        policy = PolicySnapshot.blank(spec["in_dim"], spec["act_dim"], spec["cfg"])
                    if spec["actor"] is not None:
                        policy.load(spec["actor"], spec["normalizer"])
                    rng = generator_of(spec["rng"])
                    play = EpisodeActing(policy, rng, spec["explore"], spec["random_only"], episode_steps,
                                         spec["hold"])
                    reply = (rollouts.run(play, options), rng.bit_generator.state)
                else:
                    raise ValueError(f"unknown request {kind!r}")
            except Exception:  # noqa: BLE001 - sent to the trainer, which raises it
                conn.send(("error", traceback.format_exc()))
                continue
            conn.send(("ok", reply))
    except (EOFError, KeyboardInterrupt):
        return
    finally:
        rollouts.close()


class _RemoteVec:
    """What the trainer reads from `Rollouts.vec`: the spaces, and `call` on every copy."""

    def __init__(self, owner: "ProcessRollouts", spaces) -> None:
        self._owner = owner
        self.single_observation_space, self.single_action_space = spaces

    def call(self, name: str, *args) -> list:
        return self._owner._request("call", name, args)


class ProcessRollouts:
    """`Rollouts` in a worker process, played with a policy given as a `EpisodePolicy`.

    `submit(policy)` starts an episode and returns at once; `result()` waits for it. `run` does
    both. The generator of the policy moves on exactly as if the episode had been played here.
    """

    def __init__(self, make_env: Callable[[], StagedGoalEnv], num_envs: int, episode_steps: int):
        ctx = mp.get_context("spawn")
        self.num_envs, self.episode_steps = num_envs, episode_steps
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, make_env, num_envs, episode_steps),
                                 name="coher-collector", daemon=True)
        self._proc.start()
        child.close()
        self._waiting: Any = None  # the policy of the episode in flight
        try:
            self.vec = _RemoteVec(self, self._request("spaces"))
        except BaseException:
            self.close()
            raise

    def _send(self, *msg) -> None:
        if self._waiting is not None:
            raise RuntimeError("the collector is still playing an episode; call result() first")
        try:
            self._conn.send(msg)
        except (BrokenPipeError, EOFError, OSError):
            raise CollectorError(f"the collector process died (exit code {self._proc.exitcode})") from None

    def _receive(self) -> Any:
        try:
            status, reply = self._conn.recv()
        except (EOFError, OSError):
            raise CollectorError(f"the collector process died (exit code {self._proc.exitcode})") from None
        if status == "error":
            raise CollectorError(f"the collector process failed:\n{reply}")
        return reply

    def _request(self, *msg) -> Any:
        self._send(*msg)
        return self._receive()

    def set_stage(self, index: int) -> None:
        self._request("set_stage", index)

    def seed(self, seed: int) -> None:
        self._request("seed", seed)

    def state_dict(self) -> dict:
        return self._request("state")

    def load_state_dict(self, state: dict) -> None:
        self._request("load_state", state)

    def submit(self, policy: "EpisodePolicy", options: list[dict] | None = None) -> None:
        self._send("run", policy.spec(), options)
        self._waiting = policy

    def busy(self) -> bool:
        """Whether the episode in flight is still being played (its result has not arrived)."""
        return self._waiting is not None and not self._conn.poll()

    def result(self) -> dict[str, np.ndarray]:
        policy, self._waiting = self._waiting, None
        if policy is None:
            raise RuntimeError("no episode was submitted")
        ep, rng_state = self._receive()
        policy.rng.bit_generator.state = rng_state
        return ep

    def run(self, policy: "EpisodePolicy", options: list[dict] | None = None) -> dict[str, np.ndarray]:
        self.submit(policy, options)
        return self.result()

    def close(self) -> None:
        if self._proc.is_alive():
            try:
                if self._waiting is not None:
                    self._conn.recv()
                    self._waiting = None
                self._conn.send(("close",))
                self._conn.recv()
            except (BrokenPipeError, EOFError, OSError):
                pass
            self._proc.join(timeout=10)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join()
        self._conn.close()


class EpisodeActing:
    """One episode's actions, step by step: an agent's or a snapshot's `act` with the exploration
    flags and the generator, called on each batched observation of the episode in turn.

    With white noise (noise_color 0) `act` draws the Gaussian noise at every step, as the paper.
    With coloured noise the generator gives the whole episode's unit-variance 1/f^beta sequences
    at the first step, [copies, action dims, steps] (the `colorednoise` package), and step t uses
    column t. Both collectors play through this class, so they draw the same numbers.
    """

    def __init__(self, actor, rng: np.random.Generator, explore: bool, random_only: bool,
                 episode_steps: int, hold: np.ndarray | None = None) -> None:
        self.actor, self.rng, self.explore, self.random_only = actor, rng, explore, random_only
        self.color = float(actor.cfg.noise_color) if explore and not random_only else 0.0
        self.episode_steps = episode_steps
        # copies whose fingers' command stays closed for the first grasp_hold_steps steps
        self.hold = None if hold is None or not np.any(hold) else np.asarray(hold, dtype=bool)
        self.hold_steps = int(actor.cfg.grasp_hold_steps) if self.hold is not None else 0
        self._t, self._noise = 0, None

    def __call__(self, obs: dict) -> np.ndarray:
        o, g = obs["observation"], obs["desired_goal"]
        noise = None
        if self.color > 0:
            if self._t >= self.episode_steps:
                raise RuntimeError(f"the episode has {self.episode_steps} steps; step {self._t + 1} was asked for")
            if self._noise is None:
                import colorednoise

                shape = (o.shape[0], self.actor.act_dim, self.episode_steps)
                self._noise = colorednoise.powerlaw_psd_gaussian(self.color, shape, random_state=self.rng)
            noise = self._noise[:, :, self._t]
        t, self._t = self._t, self._t + 1
        a = self.actor.act(o, g, self.rng, explore=self.explore, random_only=self.random_only, noise=noise)
        if t < self.hold_steps:  # after the draws: the generator moves on as without the hold
            a[self.hold, 3] = -1.0
        return a


class EpisodePolicy:
    """The trainer's acting for one episode: an agent (or a snapshot of it), the exploration flags
    and the generator. Called on observations in this process (`Rollouts`, through an
    `EpisodeActing`), or sent to the worker (`ProcessRollouts`: the actor and normaliser as they
    are at `submit`; the generator moves on in place when the episode comes back)."""

    def __init__(self, agent, rng: np.random.Generator, explore: bool, random_only: bool,
                 episode_steps: int, hold: np.ndarray | None = None) -> None:
        self.agent, self.rng, self.explore, self.random_only = agent, rng, explore, random_only
        self.hold = hold  # sent as given to the worker process, whose EpisodeActing reads it as this one does
        self._acting = EpisodeActing(agent, rng, explore, random_only, episode_steps, hold)

    def spec(self) -> dict:
        agent = self.agent
        return {
            "in_dim": agent.normalizer.size, "act_dim": agent.act_dim, "cfg": agent.cfg,
            # random actions need no weights
            "actor": None if self.random_only else
            {k: v.detach().cpu().numpy().copy() for k, v in agent.actor.state_dict().items()},
            "normalizer": agent.normalizer.state_dict(),
            "rng": self.rng.bit_generator.state, "explore": self.explore, "random_only": self.random_only,
            "hold": self.hold,
        }

    def __call__(self, obs: dict) -> np.ndarray:  # the same policy played in this process
        return self._acting(obs)
