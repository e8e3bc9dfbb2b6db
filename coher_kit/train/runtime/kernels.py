"""The speed machinery of a learner, apart from the DDPG maths (ddpg.py, networks.py).

* the linear layers' CPU kernels: oneDNN's fp32 inner product as one autograd node per MLP pass
  (`OneDNNMLP`, chosen by `cpu_linear`);
* the bf16 switch of a learner (`apply_precision`: process-wide oneDNN bf16 on a CPU, with a probe
  of whether the CPU really computes in bfloat16) and its warnings;
* `FusedAdamStep`, Adam's fused kernel called on the optimiser's own state.
Each is tested to give the numbers of the plain path (bit for bit, or the same maths with other
last bits where the field's description says so).
"""

from __future__ import annotations

import functools
import warnings

import torch
from torch.nn import functional as F

from coher_kit.train.config import TrainConfig

LINEAR_KERNELS = ("blas", "onednn")


def cfg_threads(cfg: TrainConfig) -> int:
    """The torch threads a learner of this config computes on (None: half the cores, at most 4)."""
    import os

    return cfg.torch_threads or max(1, min(4, (os.cpu_count() or 1) // 2))


def onednn_available() -> bool:
    """Whether this torch build has oneDNN's fp32 inner product (`torch.ops.mkldnn._linear_pointwise`)."""
    if not torch.backends.mkldnn.is_available():
        return False
    try:
        torch.ops.mkldnn._linear_pointwise  # noqa: B018 - raises where the op is not built in
    except (AttributeError, RuntimeError):
        return False
    return True


# Below this many rows (acting: one row per env copy) a pass without autograd keeps to torch's
# default kernels even with kernel "onednn": each oneDNN call costs about 10 us more than MKL's,
# which a small product does not win back. push's actor on an AMD EPYC with AVX-512, one thread:
# 23 vs 64 us at 1 row, 46 vs 77 at 8, 103 vs 105 at 32, 188 vs 146 at 64, 643 vs 349 at 256.
ONEDNN_MIN_ROWS = 32


def onednn_linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
    """x @ weight.T + bias by oneDNN's inner product, in fp32 (strided views are taken as they are)."""
    return torch.ops.mkldnn._linear_pointwise(x, weight, bias, "none", [], "")


class OneDNNMLP(torch.autograd.Function):
    """A whole MLP pass (linear layers with ReLUs between them, optionally a tanh at the end) as
    one autograd node whose products, forward and backward, run in oneDNN's inner product.

    The same fp32 maths as torch's default CPU path (the BLAS it was built with: MKL on x86), with
    other last bits. It exists for speed: on an AMD EPYC with AVX-512 MKL keeps to its
    AVX2 kernels, 111-117 Gflop/s on one core for a 256 x 256 x 256 product, where oneDNN's ran
    at 230-248. One node per pass, not one per layer: a Python forward and backward per layer
    cost an update about 0.37 ms more on one thread and 0.24 ms on two gradient threads, which
    share the interpreter (4.63 / 2.98 ms against 4.26 / 2.74). The backward takes autograd's own ReLU and tanh gradients (threshold_backward,
    tanh_backward) and computes a gradient only for what requires one (frozen weights get none).
    """

    @staticmethod
    def forward(ctx, tanh: bool, x: torch.Tensor, *params: torch.Tensor) -> torch.Tensor:
        layers = len(params) // 2
        inputs = [x]  # each layer's input: x, then the ReLU outputs
        h = x
        for i in range(layers):
            h = onednn_linear(h, params[2 * i], params[2 * i + 1])
            if i < layers - 1:
                h = h.relu_()
                inputs.append(h)
        out = h.tanh() if tanh else h
        ctx.tanh, ctx.layers = tanh, layers
        ctx.save_for_backward(*params[0::2], out)
        ctx.inputs = inputs  # intermediates: kept on ctx (save_for_backward is for inputs and outputs)
        return out

    @staticmethod
    def backward(ctx, grad: torch.Tensor):
        *weights, out = ctx.saved_tensors
        inputs, needs = ctx.inputs, ctx.needs_input_grad
        g = torch.ops.aten.tanh_backward(grad, out) if ctx.tanh else grad
        grads: list[torch.Tensor | None] = [None] * (2 * ctx.layers)
        grad_x = None
        for i in reversed(range(ctx.layers)):
            h = inputs[i]
            # g [n, out]: d W = g.T @ h, d b = sum over the batch, d h = g @ W (inner products on views)
            if needs[2 + 2 * i]:
                grads[2 * i] = onednn_linear(g.t(), h.t(), None)
            if needs[3 + 2 * i]:
                grads[2 * i + 1] = g.sum(0)
            if i > 0:
                g = torch.ops.aten.threshold_backward(onednn_linear(g, weights[i].t(), None), h, 0)
            elif needs[1]:
                grad_x = onednn_linear(g, weights[0].t(), None)
        ctx.inputs = None
        return None, grad_x, *grads


def set_cpu_matmul(precision: str) -> str:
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


# push's actor and critic (networks.network_widths(28, 4, (256, 256, 256)))
PUSH_WIDTHS = ((28, 256, 256, 256, 4), (32, 256, 256, 256, 1))


@functools.cache
def cpu_bf16_matmul_active(nets: tuple[tuple[int, ...], ...] = PUSH_WIDTHS,
                           batch: int = 256) -> bool:
    """Whether `fp32_precision = "bf16"` runs any matrix product of these networks (the layer
    widths of each; the default is push's actor and critic) in bfloat16 here: the forward product
    of every linear layer at this batch size and the two of its backward pass (its input's and its
    weight's gradient), each compared with the exact (float64) result. PyTorch takes that path
    only on CPUs with bfloat16 instructions, and there oneDNN chooses by CPU and shape.
    The comparison is with float64, not with the default fp32 path: under the bf16 setting the
    products go to oneDNN, whose fp32 kernels give other last bits than MKL's. On an AMD EPYC with
    avx512_bf16 and no AMX that is all it did: every product of push's networks kept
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
        set_cpu_matmul("bf16")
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
    if cfg.cpu_linear == "auto":
        return probe_cpu_linear(cfg_threads(cfg))["choice"]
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


def apply_precision(precision: str, device: torch.device, widths: tuple[tuple[int, ...], ...], batch: int) -> str | None:
    """Set up a learner's matrix products for `precision` on `device` (networks of these layer
    widths, batches of this size), warning where bf16 computes nothing in bfloat16 or is emulated.
    Returns the CPU's previous process-wide setting, for `restore_cpu_matmul` (None on a GPU,
    where bf16 is autocast inside the update)."""
    if device.type != "cpu":
        if (problem := gpu_bf16_problem(device, precision)) is not None:
            warnings.warn(problem, RuntimeWarning, stacklevel=3)
        return None
    prior = set_cpu_matmul(precision)
    if precision == "bf16" and not cpu_bf16_matmul_active(widths, batch):
        warnings.warn(BF16_INACTIVE_MESSAGE, RuntimeWarning, stacklevel=3)
    return prior


def restore_cpu_matmul(prior: str) -> None:
    """Put back the process-wide CPU matmul setting that `apply_precision` returned."""
    torch.backends.mkldnn.matmul.fp32_precision = prior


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




# --- the kernel probe of `cpu_linear: auto` -------------------------------------------------------

PROBE_MIN_SPEEDUP = 1.10  # oneDNN is taken where it makes a probe update this much faster
PROBE_VERSION = 1


def _probe_rounds(threads: int, pairs: int = 11) -> tuple[list[float], list[float]]:
    """Seconds of `pairs` rounds with each kernel, alternating (so a load that comes and goes hits
    both alike): a round is 4 forward + backward passes of push's actor and critic at batch 256,
    the products of an update."""
    import time

    from coher_kit.train.networks import mlp

    g = torch.Generator().manual_seed(0)
    prior_threads = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        with torch.random.fork_rng(devices=[]):
            nets = {k: [mlp(list(w), None, k) for w in PUSH_WIDTHS] for k in LINEAR_KERNELS}
        xs = [torch.randn(256, w[0], generator=g) for w in PUSH_WIDTHS]

        def one(kernel: str) -> float:
            t0 = time.perf_counter()
            for _ in range(4):
                for net, x in zip(nets[kernel], xs):
                    net(x).sum().backward()
            return time.perf_counter() - t0

        one("blas"), one("onednn")  # warm up
        times: dict[str, list[float]] = {"blas": [], "onednn": []}
        for i in range(pairs):
            for k in (("blas", "onednn") if i % 2 == 0 else ("onednn", "blas")):
                times[k].append(one(k))
        return times["blas"], times["onednn"]
    finally:
        torch.set_num_threads(prior_threads)


def _cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo", encoding="utf-8"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform

    return platform.processor() or platform.machine()


def _probe_cache_file():
    import os
    from pathlib import Path

    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "coher-kit" / "kernel_probe.json"


def probe_cpu_linear(threads: int = 1, cache: bool = True) -> dict:
    """Which fp32 linear kernels a CPU learner should use here ('auto'): both timed on push's update
    products, interleaved, the faster taken where oneDNN wins by PROBE_MIN_SPEEDUP. The result is
    kept per machine (CPU model, torch version, threads) in ~/.cache/coher-kit/kernel_probe.json,
    so every run on this machine makes the same choice; a run records it in runtime.json and its
    config.yaml holds the chosen kernel, which a resumed run keeps.
    Returns {"choice", "blas_ms", "onednn_ms", "speedup", "threads", "cpu", "torch", "cached"}."""
    cpu = _cpu_model()
    if not cache:
        return {**_measure(threads, cpu), "cached": False}
    import contextlib
    import fcntl
    import json

    from coher_kit._fs import write_atomic

    key = f"v{PROBE_VERSION}|{cpu}|torch {torch.__version__}|threads {threads}"
    path = _probe_cache_file()
    # the runs of a sweep start together: one probes, the others wait and read its result
    with contextlib.ExitStack() as stack:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            lock = stack.enter_context(open(path.with_suffix(".lock"), "a"))
            fcntl.flock(lock, fcntl.LOCK_EX)
        except OSError:
            pass  # no lock where the cache folder cannot be written: probe alone
        try:
            table = json.loads(path.read_text())
        except (OSError, ValueError):
            table = {}
        table = table if isinstance(table, dict) else {}  # a damaged cache is probed again and rewritten
        known = table.get(key)
        if isinstance(known, dict) and known.get("choice") in LINEAR_KERNELS:
            return {**known, "cached": True}
        table[key] = out = _measure(threads, cpu)
        try:
            write_atomic(path, json.dumps(table, indent=2) + "\n")
        except OSError:
            pass  # a read-only home: the probe is repeated next time
    return {**out, "cached": False}


def _measure(threads: int, cpu: str) -> dict:
    """Both kernels timed (see probe_cpu_linear), and the choice."""
    if not onednn_available():
        out = {"choice": "blas", "blas_ms": None, "onednn_ms": None, "speedup": None, "reason": "no oneDNN"}
    else:
        import statistics

        blas_t, onednn_t = _probe_rounds(threads)
        speedup = statistics.median(b / o for b, o in zip(blas_t, onednn_t))  # pair by pair: robust to load
        blas, onednn = statistics.median(blas_t), statistics.median(onednn_t)
        out = {"choice": "onednn" if speedup >= PROBE_MIN_SPEEDUP else "blas", "blas_ms": round(blas * 1e3, 3),
               "onednn_ms": round(onednn * 1e3, 3), "speedup": round(speedup, 3)}
    return {**out, "threads": threads, "cpu": cpu, "torch": torch.__version__}
