"""DDPG for goal-conditioned tasks: actor, critic, their targets, the normaliser and exploration.

The update follows the HGG/COHER code: target y = r + gamma * clip(Q'(o2, g, pi'(o2, g)),
-1/(1-gamma), 0); critic loss mean((Q(o, g, a) - y)^2); actor loss -mean(Q(o, g, pi(o, g)))
+ action_l2 * mean(pi^2); both gradients are taken from the same pre-update networks (the code
runs both train ops in one session call); target nets move by polyak averaging.
Actions are in [-1, 1] (the env scales them).
"""

from __future__ import annotations

import copy
import functools
import math
import warnings
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import torch
from torch.nn import functional as F

from coher_kit.train.config import TrainConfig
from coher_kit.train.networks import Actor, Critic, network_widths, onednn_available
from coher_kit.train.normalizer import RunningNormalizer

NAN_MESSAGE = "training diverged: {what} is not finite at update {step}"


def _set_cpu_matmul(precision: str) -> str:
    """bf16 on a CPU: oneDNN runs every fp32 matrix product of the process in bfloat16 (AMX /
    AVX512-BF16), which avoids autocast's casts (measured on this project's build machine: 4.9 ms
    per update vs 5.8 ms under autocast, 8.4 ms in fp32). Process-wide: it also covers acting and
    evaluation, and the newest agent's setting wins. Returns the previous setting."""
    prior = torch.backends.mkldnn.matmul.fp32_precision
    torch.backends.mkldnn.matmul.fp32_precision = "bf16" if precision == "bf16" else "ieee"
    return prior


BF16_EMULATED_MESSAGE = ("precision bf16 on {gpu}: it has no bfloat16 units (they came with Ampere), so autocast "
                         "emulates bfloat16 and is slower than fp32; use precision fp32")

BF16_INACTIVE_MESSAGE = ("precision bf16 computes nothing in bfloat16 here: this CPU keeps every matrix product of these "
                         "networks in fp32 (bfloat16 needs avx512_bf16 or amx_bf16 instructions and oneDNN kernels that "
                         "use them for these sizes); use precision fp32 (cpu_linear onednn for oneDNN's fp32 kernels)")

# a product's largest error relative to its largest entry: fp32 gives about 1e-6 at these widths,
# bfloat16 (8 significant bits) about 1e-3
BF16_REL_ERROR = 1e-4


def _rel_error(x: torch.Tensor, exact: torch.Tensor) -> float:
    return float((x.double() - exact).abs().max() / exact.abs().max().clamp_min(1e-30))


@functools.cache
def cpu_bf16_matmul_active(nets: tuple[tuple[int, ...], ...] = network_widths(28, 4, (256, 256, 256)),
                           batch: int = 256) -> bool:
    """Whether `fp32_precision = "bf16"` runs any matrix product of these networks (the layer
    widths of each; the default is push's actor and critic) in bfloat16 here: the forward product
    of every linear layer at this batch size and the two of its backward pass (its input's and its
    weight's gradient), each compared with the exact (float64) result. PyTorch takes that path
    only on CPUs with bfloat16 instructions, and there oneDNN chooses by CPU and shape.
    The comparison is with float64, not with the default fp32 path: under the bf16 setting the
    products go to oneDNN, whose fp32 kernels give other last bits than MKL's. On an AMD EPYC with
    avx512_bf16 and no AMX (session 36) that is all it did: every product of push's networks kept
    fp32 accuracy (relative errors near 1e-6, bit for bit oneDNN's fp32 inner product), where real
    bfloat16 products are off by about 1e-3. The probe before it compared bits and read such a
    host as running bfloat16. Without those instructions, AVX-512 CPUs included (whose
    `torch.ops.mkldnn._is_mkldnn_bf16_supported()` still says True), the products stay on the
    default path (seen on a Xeon with avx512f but neither avx512_bf16 nor AMX). The probe draws
    from its own generator, so it leaves torch's global random state alone; it runs once per
    process for each set of sizes."""
    g = torch.Generator().manual_seed(0)
    prior = torch.backends.mkldnn.matmul.fp32_precision
    try:
        _set_cpu_matmul("bf16")
        for widths in nets:
            for k, m in zip(widths[:-1], widths[1:]):
                x = torch.randn(batch, k, generator=g, requires_grad=True)
                w = torch.randn(m, k, generator=g, requires_grad=True)
                b, grad_y = torch.randn(m, generator=g), torch.randn(batch, m, generator=g)
                y = F.linear(x, w, b)
                grad_x, grad_w = torch.autograd.grad(y, (x, w), grad_y)
                x64, w64, g64 = x.detach().double(), w.detach().double(), grad_y.double()
                exact = (x64 @ w64.T + b.double(), g64 @ w64, g64.T @ x64)
                if any(_rel_error(low, ref) > BF16_REL_ERROR for low, ref in zip((y.detach(), grad_x, grad_w), exact)):
                    return True
        return False
    finally:
        torch.backends.mkldnn.matmul.fp32_precision = prior


ONEDNN_MISSING_MESSAGE = "cpu_linear onednn: this torch build has no oneDNN (torch.backends.mkldnn); use cpu_linear blas"


def linear_kernel(cfg: TrainConfig, device: torch.device) -> str:
    """The linear layers' kernels for networks on `device`: cfg.cpu_linear for fp32 on a CPU, else
    torch's default (bf16 has its own oneDNN path, a GPU its cuBLAS). Raises ValueError where
    onednn is asked for and missing."""
    if device.type != "cpu" or cfg.precision != "fp32" or cfg.cpu_linear == "blas":
        return "blas"
    if not onednn_available():
        raise ValueError(ONEDNN_MISSING_MESSAGE)
    return "onednn"


def gpu_bf16_problem(device: torch.device, precision: str) -> str | None:
    """The warning for bf16 on a GPU without bfloat16 units (None where there is nothing to say)."""
    # native bfloat16 from compute capability 8.0 (Ampere) on, for this device (is_bf16_supported
    # reads only the current one)
    if device.type != "cuda" or precision != "bf16" or torch.cuda.get_device_capability(device) >= (8, 0):
        return None
    return BF16_EMULATED_MESSAGE.format(gpu=torch.cuda.get_device_name(device))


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


class FusedAdamStep:
    """`opt.step()` of a `torch.optim.Adam(fused=True)` without its per-call Python bookkeeping.

    The optimiser's own step re-groups the tensors by device and dtype, runs its hooks and checks
    its state at every call: about 130 of its 240 us per step on a CPU here, for these networks
    (3 x 256). Once the optimiser has made its first step (which creates the state), this calls the
    same `torch._fused_adam_` kernel on the optimiser's own state tensors, with the same step
    counter increment, so the numbers and the state dict are the optimiser's (tested bit for bit).
    A state replaced by `load_state_dict` is read again at the next step. Any other set-up (several
    parameter groups, amsgrad, maximize, a tensor learning rate, a parameter without a gradient, a
    parameter not yet in the state) takes `opt.step()`. Optimiser hooks would be skipped: the
    agent registers none.
    """

    def __init__(self, opt: torch.optim.Adam):
        self.opt = opt
        self._state = None  # the opt.state the cached lists were read from
        self._lists: tuple[list[torch.Tensor], ...] = ()

    def _direct(self) -> bool:
        opt = self.opt
        if len(opt.param_groups) != 1:
            return False
        group = opt.param_groups[0]
        if (not group.get("fused") or group["amsgrad"] or group["maximize"] or group.get("decoupled_weight_decay")
                or isinstance(group["lr"], torch.Tensor) or any(p.grad is None for p in group["params"])):
            return False
        if self._state is not opt.state:
            if any(p not in opt.state for p in group["params"]):
                return False
            st = [opt.state[p] for p in group["params"]]
            self._lists = ([s["exp_avg"] for s in st], [s["exp_avg_sq"] for s in st], [s["step"] for s in st])
            self._state = opt.state
        return True

    def step(self) -> None:
        if not self._direct():
            self.opt.step()
            return
        group = self.opt.param_groups[0]
        params = group["params"]
        exp_avgs, exp_avg_sqs, steps = self._lists
        beta1, beta2 = group["betas"]
        torch._foreach_add_(steps, 1)
        torch._fused_adam_(params, [p.grad for p in params], exp_avgs, exp_avg_sqs, [], steps, amsgrad=False,
                           lr=group["lr"], beta1=beta1, beta2=beta2, weight_decay=group["weight_decay"],
                           eps=group["eps"], maximize=False)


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
        self._prior_cpu_matmul = None
        if device.type == "cpu":
            self._prior_cpu_matmul = _set_cpu_matmul(cfg.precision)
            if cfg.precision == "bf16" and not cpu_bf16_matmul_active(network_widths(in_dim, act_dim, cfg.hidden_sizes),
                                                                      cfg.batch_size):
                warnings.warn(BF16_INACTIVE_MESSAGE, RuntimeWarning, stacklevel=2)
        elif (problem := gpu_bf16_problem(device, cfg.precision)) is not None:
            warnings.warn(problem, RuntimeWarning, stacklevel=2)
        self.clip_low = -1.0 / (1.0 - cfg.gamma) if cfg.clip_return else -math.inf
        self.clip_high = 0.0 if cfg.clip_return else math.inf
        self.updates = 0

    def update_normalizer(self, batch: dict[str, np.ndarray]) -> None:
        """The code updates the statistics with a replay batch: [o, g] and [o2, g]."""
        self.normalizer.update(np.concatenate([batch["o"], batch["g"]], -1))
        self.normalizer.update(np.concatenate([batch["o2"], batch["g"]], -1))

    def update(self, batch: dict[str, np.ndarray], parallel: bool | None = None) -> dict[str, float]:
        """One gradient step of critic and actor on a replay batch. Raises DivergedError on NaN.

        Both gradients come from the pre-update networks, so they are independent: with
        `parallel_grads` the actor's is computed on a second thread while this one computes the
        critic's (same numbers either way), then both optimisers step. `parallel` overrides
        `parallel_grads` for this update.
        """
        x = self._input(batch["o"], batch["g"])
        x2 = self._input(batch["o2"], batch["g"])
        a = torch.as_tensor(batch["a"], device=self.device)
        r = torch.as_tensor(batch["r"], device=self.device).reshape(-1, 1)
        # n-step batches (replay n_step > 1) carry gamma^k per sample; else the plain gamma
        disc = torch.as_tensor(batch["discount"], device=self.device).reshape(-1, 1) if "discount" in batch else None
        # n_step_max: the 1-step target too, and the larger of the two is taken
        one = ((self._input(batch["o2_1"], batch["g"]), torch.as_tensor(batch["r1"], device=self.device).reshape(-1, 1))
               if self.cfg.n_step_max and "r1" in batch else None)
        if self.cfg.parallel_grads if parallel is None else parallel:
            if self._grad_pool is None:
                self._grad_pool = ThreadPoolExecutor(1, thread_name_prefix="coher-actor-grads")
            actor_job = self._grad_pool.submit(self._actor_grads, x)
            critic_loss, critic_grads = self._critic_grads(x, x2, a, r, disc, one)
            actor_loss, q_pi_mean, actor_grads = actor_job.result()
        else:
            critic_loss, critic_grads = self._critic_grads(x, x2, a, r, disc, one)
            actor_loss, q_pi_mean, actor_grads = self._actor_grads(x)
        self.updates += 1
        stats = {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(), "q_mean": q_pi_mean.item()}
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

    def _critic_grads(self, x, x2, a, r, disc=None, one=None) -> tuple[torch.Tensor, tuple[torch.Tensor, ...]]:
        # bf16 on a GPU: matrix products under autocast (thread-local, so entered here);
        # on a CPU the process-wide oneDNN setting made by _set_cpu_matmul does it
        with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self._autocast):
            y = self._target(x2, r, disc, one)
            q = self.critic(x, a).float()
        critic_loss = torch.mean((q - y) ** 2)
        return critic_loss, torch.autograd.grad(critic_loss, list(self.critic.parameters()))

    @torch.no_grad()
    def _target(self, x2, r, disc=None, one=None) -> torch.Tensor:
        """y = r + gamma Q'(x2, pi'(x2)) with Q' clipped to the return range; disc [n, 1] replaces
        gamma (n-step); one = (x2 of the next step, 1-step reward) gives max(n-step y, 1-step y)."""
        if one is None:
            q_next = self.critic_target(x2, self.actor_target(x2)).float().clamp(self.clip_low, self.clip_high)
            return r + (self.cfg.gamma * q_next if disc is None else disc * q_next)
        # n-step and 1-step targets from one pass of the target nets over both next states
        x2_1, r1 = one
        both = torch.cat([x2, x2_1])
        q_both = self.critic_target(both, self.actor_target(both)).float().clamp(self.clip_low, self.clip_high)
        q_n, q_1 = q_both.split(x2.shape[0])
        return torch.maximum(r + disc * q_n, r1 + self.cfg.gamma * q_1)

    def _actor_grads(self, x) -> tuple[torch.Tensor, torch.Tensor, tuple[torch.Tensor, ...]]:
        with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self._autocast):
            pi = self.actor(x).float()
            q_pi = self.critic(x, pi, frozen=True).float()
        actor_loss = -q_pi.mean() + self.cfg.action_l2 * torch.mean(pi**2)
        # the critic's weights enter as constants and only the actor's parameters are asked for:
        # nothing is computed for or written into the critic's
        return actor_loss, q_pi.mean(), torch.autograd.grad(actor_loss, list(self.actor.parameters()))

    def close(self) -> None:
        """Stop the gradient thread (if one was started) and restore the CPU matmul precision."""
        if self._grad_pool is not None:
            self._grad_pool.shutdown(wait=True)
            self._grad_pool = None
        if self._prior_cpu_matmul is not None:
            torch.backends.mkldnn.matmul.fp32_precision = self._prior_cpu_matmul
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
