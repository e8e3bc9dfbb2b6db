"""DDPG for goal-conditioned tasks: actor, critic, their targets, the normaliser and exploration.

The update follows the HGG/COHER code: target y = r + gamma * clip(Q'(o2, g, pi'(o2, g)),
-1/(1-gamma), 0); critic loss mean((Q(o, g, a) - y)^2); actor loss -mean(Q(o, g, pi(o, g)))
+ action_l2 * mean(pi^2); both gradients are taken from the same pre-update networks (the code
runs both train ops in one session call); target nets move by polyak averaging.
Actions are in [-1, 1] (the env scales them).
"""

from __future__ import annotations

import copy
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import torch

from coher_kit.train.config import TrainConfig
from coher_kit.train.networks import Actor, Critic, network_widths
from coher_kit.train.normalizer import RunningNormalizer
from coher_kit.train.replay import ReplaySamples
from coher_kit.train.runtime.kernels import FusedAdamStep, apply_precision, linear_kernel, restore_cpu_matmul

NAN_MESSAGE = "training diverged: {what} is not finite at update {step}"


def to_cpu(obj):
    """A state (dicts, lists, tuples of tensors and plain values) with every tensor on the CPU, so
    that a checkpoint or policy file written on a GPU loads on any machine; CPU tensors are not
    copied."""
    if isinstance(obj, torch.Tensor):
        return obj.cpu()
    if isinstance(obj, dict):
        out = type(obj)((k, to_cpu(v)) for k, v in obj.items())
        if hasattr(obj, "_metadata"):  # a module's state dict: its version record goes along
            out._metadata = obj._metadata
        return out
    if isinstance(obj, (list, tuple)):
        return type(obj)(to_cpu(v) for v in obj)
    return obj


class DivergedError(RuntimeError):
    """A loss or Q value became NaN/inf."""


class _Acting:
    """Acting from an actor and a normaliser (shared by the learner and its snapshots)."""

    actor: Actor
    normalizer: RunningNormalizer
    cfg: TrainConfig
    device: torch.device
    act_dim: int

    def _input(self, o: np.ndarray, g: np.ndarray) -> torch.Tensor:
        x = self.normalizer.normalize(np.concatenate([o, g], axis=-1))
        return torch.as_tensor(x, device=self.device)

    @torch.no_grad()
    def act(self, o: np.ndarray, g: np.ndarray, rng: np.random.Generator | None = None,
            explore: bool = False, random_only: bool = False, noise: np.ndarray | None = None) -> np.ndarray:
        """Actions [n, a] in [-1, 1] for observations o [n, o] and goals g [n, g].

        explore: with probability random_eps a uniform action, else pi + N(0, noise_std), clipped.
        noise: this step's unit-variance Gaussian noise [n, a] (coloured noise drawn for the episode,
        see `EpisodeActing`); None draws white noise from rng here.
        random_only: uniform random actions (the warm-up).
        """
        n = o.shape[0]
        if random_only:
            return rng.uniform(-1.0, 1.0, size=(n, self.act_dim)).astype(np.float32)
        a = self.actor(self._input(o, g)).cpu().numpy()
        if explore:
            eps = rng.normal(0.0, self.cfg.noise_std, size=a.shape) if noise is None else self.cfg.noise_std * noise
            a = np.clip(a + eps, -1.0, 1.0)
            rand = rng.uniform(-1.0, 1.0, size=a.shape)
            a = np.where((rng.random(n) < self.cfg.random_eps)[:, None], rand, a)
        return a.astype(np.float32)


class PolicySnapshot(_Acting):
    """A frozen copy of the agent's actor and normaliser, for acting while the learner updates."""

    def __init__(self, agent: "DDPGAgent"):
        self.cfg, self.device, self.act_dim = agent.cfg, agent.device, agent.act_dim
        self.actor = copy.deepcopy(agent.actor).requires_grad_(False)
        self.normalizer = copy.deepcopy(agent.normalizer)

    @classmethod
    def blank(cls, in_dim: int, act_dim: int, cfg: TrainConfig) -> "PolicySnapshot":
        """A snapshot on the CPU without an agent (the collector process), to `load` weights into."""
        snap = cls.__new__(cls)
        snap.cfg, snap.device, snap.act_dim = cfg, torch.device("cpu"), act_dim
        snap.actor = Actor(in_dim, act_dim, cfg.hidden_sizes, linear_kernel(cfg, snap.device)).requires_grad_(False)
        snap.normalizer = RunningNormalizer(in_dim, eps=cfg.norm_eps, clip=cfg.norm_clip)
        return snap

    def load(self, actor: dict, normalizer: dict) -> None:
        """Take an actor state dict (tensors or numpy arrays) and normaliser statistics."""
        self.actor.load_state_dict({k: torch.as_tensor(v) for k, v in actor.items()})
        self.normalizer.load_state_dict(normalizer)

    def sync(self, agent: "DDPGAgent") -> None:
        """Copy the agent's current weights and statistics."""
        self.load(agent.actor.state_dict(), agent.normalizer.state_dict())


class DDPGAgent(_Acting):
    """Goal-conditioned DDPG. obs_dim/goal_dim/act_dim: sizes of observation, goal, action."""

    def __init__(self, obs_dim: int, goal_dim: int, act_dim: int, cfg: TrainConfig, device: torch.device):
        self.cfg, self.device, self.act_dim = cfg, device, act_dim
        in_dim = obs_dim + goal_dim
        self.normalizer = RunningNormalizer(in_dim, eps=cfg.norm_eps, clip=cfg.norm_clip)
        kernel = linear_kernel(cfg, device)
        self.actor = Actor(in_dim, act_dim, cfg.hidden_sizes, kernel).to(device)
        self.critic = Critic(in_dim, act_dim, cfg.hidden_sizes, kernel).to(device)
        self.actor_target = copy.deepcopy(self.actor)
        self.critic_target = copy.deepcopy(self.critic)
        for p in (*self.actor_target.parameters(), *self.critic_target.parameters()):
            p.requires_grad_(False)
        # fused: one kernel per step instead of ~10 small ops per tensor (2.4x faster on a CPU)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_lr, fused=True)
        self._actor_step, self._critic_step = FusedAdamStep(self.actor_opt), FusedAdamStep(self.critic_opt)
        self._autocast = cfg.precision == "bf16" and device.type != "cpu"
        self._grad_pool: ThreadPoolExecutor | None = None
        # bf16 on a CPU: a process-wide oneDNN setting, restored by close()
        self._prior_cpu_matmul = apply_precision(cfg.precision, device, network_widths(in_dim, act_dim, cfg.hidden_sizes),
                                                 cfg.batch_size)
        self.clip_low = -1.0 / (1.0 - cfg.gamma) if cfg.clip_return else -math.inf
        self.clip_high = 0.0 if cfg.clip_return else math.inf
        self.updates = 0

    def update_normalizer(self, batch: ReplaySamples) -> None:
        """The code updates the statistics with a replay batch: [o, g] and [o', g], o' the
        observation one step on (also with n-step targets, whose o2 lies k steps on)."""
        self.normalizer.update(np.concatenate([batch.o, batch.g], -1))
        self.normalizer.update(np.concatenate([batch.o_next, batch.g], -1))

    def update(self, batch: ReplaySamples, parallel: bool | None = None, demo_n: int = 0) -> dict[str, float]:
        """One gradient step of critic and actor on a replay batch. Raises DivergedError on NaN.

        Both gradients come from the pre-update networks, so they are independent: with
        `parallel_grads` the actor's is computed on a second thread while this one computes the
        critic's (same numbers either way), then both optimisers step. `parallel` overrides
        `parallel_grads` for this update.

        demo_n: the batch's last demo_n transitions are demonstrations (coher_kit/train/demos.py):
        the critic learns from them like from the rest, and the actor's loss gets bc_weight times
        the squared difference of its actions and theirs, summed over those whose demonstrated
        action the critic rates above the actor's (all of them without q_filter).
        """
        x = self._input(batch.o, batch.g)
        x2 = self._input(batch.o2, batch.g)
        a = torch.as_tensor(batch.a, device=self.device)
        r = torch.as_tensor(batch.r, device=self.device).reshape(-1, 1)
        disc = torch.as_tensor(batch.discount, device=self.device).reshape(-1, 1)  # gamma^k
        # n_step_max: the 1-step target too, and the larger of the two is taken
        one = ((self._input(batch.o_next, batch.g), torch.as_tensor(batch.r1, device=self.device).reshape(-1, 1))
               if self.cfg.n_step_max and self.cfg.n_step > 1 else None)
        if self.cfg.parallel_grads if parallel is None else parallel:
            if self._grad_pool is None:
                self._grad_pool = ThreadPoolExecutor(1, thread_name_prefix="coher-actor-grads")
            actor_job = self._grad_pool.submit(self._actor_grads, x, a, demo_n)
            critic_loss, critic_grads = self._critic_grads(x, x2, a, r, disc, one)
            actor_loss, q_pi_mean, actor_grads, demo = actor_job.result()
        else:
            critic_loss, critic_grads = self._critic_grads(x, x2, a, r, disc, one)
            actor_loss, q_pi_mean, actor_grads, demo = self._actor_grads(x, a, demo_n)
        self.updates += 1
        stats = {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(), "q_mean": q_pi_mean.item(),
                 **demo}
        for k, v in stats.items():
            if not math.isfinite(v):
                raise DivergedError(NAN_MESSAGE.format(what=k, step=self.updates))
        for p, gr in zip(self.critic.parameters(), critic_grads):
            p.grad = gr
        for p, gr in zip(self.actor.parameters(), actor_grads):
            p.grad = gr
        self._critic_step.step()
        self._actor_step.step()
        return stats

    def _critic_grads(self, x, x2, a, r, disc, one=None) -> tuple[torch.Tensor, tuple[torch.Tensor, ...]]:
        # bf16 on a GPU: matrix products under autocast (thread-local, so entered here);
        # on a CPU the process-wide oneDNN setting made by runtime.set_cpu_matmul does it
        with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self._autocast):
            y = self._target(x2, r, disc, one)
            q = self.critic(x, a).float()
        critic_loss = torch.mean((q - y) ** 2)
        return critic_loss, torch.autograd.grad(critic_loss, list(self.critic.parameters()))

    @torch.no_grad()
    def _target(self, x2, r, disc, one=None) -> torch.Tensor:
        """y = r + disc Q'(x2, pi'(x2)) with Q' clipped to the return range; disc [n, 1] = gamma^k
        (gamma for 1-step targets: the same float32 product as gamma itself); one = (x2 of the next
        step, 1-step reward) gives max(n-step y, 1-step y)."""
        if one is None:
            q_next = self.critic_target(x2, self.actor_target(x2)).float().clamp(self.clip_low, self.clip_high)
            return r + disc * q_next
        # n-step and 1-step targets from one pass of the target nets over both next states
        x2_1, r1 = one
        both = torch.cat([x2, x2_1])
        q_both = self.critic_target(both, self.actor_target(both)).float().clamp(self.clip_low, self.clip_high)
        q_n, q_1 = q_both.split(x2.shape[0])
        return torch.maximum(r + disc * q_n, r1 + self.cfg.gamma * q_1)

    def _actor_grads(self, x, a=None, demo_n: int = 0):
        """(actor loss, mean Q(x, pi(x)), the actor's gradients, demonstration stats: bc_loss and
        q_filter_pass, the share of demonstrated actions cloned; empty without demo_n)."""
        with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self._autocast):
            pi = self.actor(x).float()
            q_pi = self.critic(x, pi, frozen=True).float()
            if demo_n and self.cfg.q_filter:
                with torch.no_grad():
                    q_demo = self.critic(x[-demo_n:], a[-demo_n:]).float()
        actor_loss = -q_pi.mean() + self.cfg.action_l2 * torch.mean(pi**2)
        demo = {}
        if demo_n:
            # Nair et al. 2018 / the baselines HER code: summed over the cloned transitions
            cloned = (q_demo > q_pi[-demo_n:].detach()).float() if self.cfg.q_filter else torch.ones_like(q_pi[-demo_n:])
            bc = torch.sum(cloned * (pi[-demo_n:] - a[-demo_n:]) ** 2)
            actor_loss = actor_loss + self.cfg.bc_weight * bc
            demo = {"bc_loss": bc.item(), "q_filter_pass": cloned.mean().item()}
        # the critic's weights enter as constants and only the actor's parameters are asked for:
        # nothing is computed for or written into the critic's
        return actor_loss, q_pi.mean(), torch.autograd.grad(actor_loss, list(self.actor.parameters())), demo

    def close(self) -> None:
        """Stop the gradient thread (if one was started) and restore the CPU matmul precision."""
        if self._grad_pool is not None:
            self._grad_pool.shutdown(wait=True)
            self._grad_pool = None
        if self._prior_cpu_matmul is not None:
            restore_cpu_matmul(self._prior_cpu_matmul)
            self._prior_cpu_matmul = None

    @torch.no_grad()
    def value(self, o: np.ndarray, g: np.ndarray) -> np.ndarray:
        """V(o, g) = Q(o, g, pi(o, g)) of the main networks, [n], clipped to the return range."""
        x = self._input(o, g)
        q = self.critic(x, self.actor(x)).float().clamp(self.clip_low, self.clip_high)
        return q.squeeze(-1).cpu().numpy()

    @torch.no_grad()
    def update_targets(self) -> None:
        tau = self.cfg.polyak
        for net, tgt in ((self.actor, self.actor_target), (self.critic, self.critic_target)):
            for p, pt in zip(net.parameters(), tgt.parameters()):
                pt.mul_(tau).add_(p, alpha=1.0 - tau)

    # --- checkpointing ------------------------------------------------------------------------

    def state_dict(self) -> dict:
        """Everything a resume needs, tensors on the CPU (a GPU run's checkpoint loads anywhere;
        loading moves the parameters and the Adam state back to the agent's device)."""
        return to_cpu({
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(), "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "normalizer": self.normalizer.state_dict(), "updates": self.updates,
        })

    def load_state_dict(self, state: dict) -> None:
        for name in ("actor", "critic", "actor_target", "critic_target", "actor_opt", "critic_opt"):
            getattr(self, name).load_state_dict(state[name])
        self.normalizer.load_state_dict(state["normalizer"])
        self.updates = int(state["updates"])

    def policy_state(self) -> dict:
        """What `evaluate` needs: the actor and the normaliser (tensors on the CPU)."""
        return to_cpu({"actor": self.actor.state_dict(), "normalizer": self.normalizer.state_dict()})
