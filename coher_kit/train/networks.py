"""Actor and critic MLPs (HGG/COHER code: 3 x 256 ReLU, tanh actor output, Xavier-uniform weights)."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F


LINEAR_KERNELS = ("blas", "onednn")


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
# which a small product does not win back. push's actor on the session-36 EPYC, one thread:
# 23 vs 64 us at 1 row, 46 vs 77 at 8, 103 vs 105 at 32, 188 vs 146 at 64, 643 vs 349 at 256.
ONEDNN_MIN_ROWS = 32


def _onednn_linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
    """x @ weight.T + bias by oneDNN's inner product, in fp32 (strided views are taken as they are)."""
    return torch.ops.mkldnn._linear_pointwise(x, weight, bias, "none", [], "")


class OneDNNMLP(torch.autograd.Function):
    """A whole MLP pass (linear layers with ReLUs between them, optionally a tanh at the end) as
    one autograd node whose products, forward and backward, run in oneDNN's inner product.

    The same fp32 maths as torch's default CPU path (the BLAS it was built with: MKL on x86), with
    other last bits. It exists for speed: on an AMD EPYC with AVX-512 (session 36) MKL keeps to its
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
            h = _onednn_linear(h, params[2 * i], params[2 * i + 1])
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
                grads[2 * i] = _onednn_linear(g.t(), h.t(), None)
            if needs[3 + 2 * i]:
                grads[2 * i + 1] = g.sum(0)
            if i > 0:
                g = torch.ops.aten.threshold_backward(_onednn_linear(g, weights[i].t(), None), h, 0)
            elif needs[1]:
                grad_x = _onednn_linear(g, weights[0].t(), None)
        ctx.inputs = None
        return None, grad_x, *grads


class MLP(nn.Sequential):
    """Linear layers with ReLUs between them. The ReLUs work in place on the layer outputs (no
    new tensor per activation; a linear layer's backward needs its input, not its output), which
    gives the same numbers as `nn.ReLU()` and cut an update's time by about 4% on a CPU.
    The linear layers are applied with `F.linear` (the same numbers as calling them), or where
    `kernel` is "onednn" (CPU tensors only) by oneDNN: as one `OneDNNMLP` node when autograd
    records, layer by layer without it (the target nets), except for passes of fewer than
    ONEDNN_MIN_ROWS rows (acting), which keep to `F.linear`. Same state-dict keys as a plain
    `nn.Sequential` (net.0.weight, net.2.weight, ...)."""

    kernel = "blas"

    def forward(self, x: torch.Tensor, frozen: bool = False) -> torch.Tensor:
        """frozen: the weights as constants (no gradient flows into them; the input's still does)."""
        onednn = self.kernel == "onednn"
        if onednn and torch.is_grad_enabled():
            params = [p.detach() if frozen else p for layer in self if isinstance(layer, nn.Linear)
                      for p in (layer.weight, layer.bias)]
            return OneDNNMLP.apply(isinstance(self[-1], nn.Tanh), x, *params)
        # F.linear on the layer's own parameters: the kernel `layer(x)` runs, without the module
        # call's hook machinery (benchmarks/bench_overheads.py on a 2-core EPYC: an explorative
        # batch-of-one act 1.10x faster, an update about 1%)
        onednn = onednn and x.shape[0] >= ONEDNN_MIN_ROWS
        for layer in self:
            if isinstance(layer, nn.Linear):
                w, b = (layer.weight.detach(), layer.bias.detach()) if frozen else (layer.weight, layer.bias)
                x = _onednn_linear(x, w, b) if onednn else F.linear(x, w, b)
            elif isinstance(layer, nn.ReLU):
                x = x.relu_()
            else:
                x = layer(x)
        return x


def mlp(sizes: list[int], out_act: nn.Module | None = None, kernel: str = "blas") -> MLP:
    if kernel not in LINEAR_KERNELS:
        raise ValueError(f"unknown linear kernel {kernel!r} (choose {' or '.join(LINEAR_KERNELS)})")
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        lin = nn.Linear(sizes[i], sizes[i + 1])
        nn.init.xavier_uniform_(lin.weight)  # TF1 dense layers of the code: glorot uniform, zero bias
        nn.init.zeros_(lin.bias)
        layers.append(lin)
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    if out_act is not None:
        layers.append(out_act)
    net = MLP(*layers)
    net.kernel = kernel
    return net


def network_widths(in_dim: int, act_dim: int, hidden: tuple[int, ...]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The layer widths of the actor and of the critic, as `Actor` and `Critic` build them."""
    return (in_dim, *hidden, act_dim), (in_dim + act_dim, *hidden, 1)


class Actor(nn.Module):
    """pi(normalised [o, g]) -> action in [-1, 1]^a."""

    def __init__(self, in_dim: int, act_dim: int, hidden: tuple[int, ...], kernel: str = "blas"):
        super().__init__()
        self.net = mlp(list(network_widths(in_dim, act_dim, hidden)[0]), nn.Tanh(), kernel)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class Critic(nn.Module):
    """Q(normalised [o, g], action in [-1, 1]^a) -> [n, 1]."""

    def __init__(self, in_dim: int, act_dim: int, hidden: tuple[int, ...], kernel: str = "blas"):
        super().__init__()
        self.net = mlp(list(network_widths(in_dim, act_dim, hidden)[1]), kernel=kernel)

    def forward(self, x: torch.Tensor, a: torch.Tensor, frozen: bool = False) -> torch.Tensor:
        """frozen: no gradient into the critic's weights (the actor's loss), only into x and a."""
        return self.net(torch.cat([x, a], dim=-1), frozen)
