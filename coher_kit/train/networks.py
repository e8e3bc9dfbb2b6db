"""Actor and critic MLPs (HGG/COHER code: 3 x 256 ReLU, tanh actor output, Xavier-uniform weights)."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from coher_kit.train.runtime import kernels
from coher_kit.train.runtime.kernels import LINEAR_KERNELS, OneDNNMLP


class MLP(nn.Sequential):
    """Linear layers with ReLUs between them. The ReLUs work in place on the layer outputs (no
    new tensor per activation; a linear layer's backward needs its input, not its output), which
    gives the same numbers as `nn.ReLU()` and cut an update's time by about 4% on a CPU.
    The linear layers are applied with `F.linear` (the same numbers as calling them), or where
    `kernel` is "onednn" (CPU tensors only) by oneDNN (coher_kit.train.runtime.kernels): as one `OneDNNMLP` node when autograd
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
        onednn = onednn and x.shape[0] >= kernels.ONEDNN_MIN_ROWS
        for layer in self:
            if isinstance(layer, nn.Linear):
                w, b = (layer.weight.detach(), layer.bias.detach()) if frozen else (layer.weight, layer.bias)
                x = kernels.onednn_linear(x, w, b) if onednn else F.linear(x, w, b)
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
