"""Actor and critic MLPs (HGG/COHER code: 3 x 256 ReLU, tanh actor output, Xavier-uniform weights)."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F


class MLP(nn.Sequential):
    """Linear layers with ReLUs between them. The ReLUs work in place on the layer outputs (no
    new tensor per activation; a linear layer's backward needs its input, not its output), which
    gives the same numbers as `nn.ReLU()` and cut an update's time by about 4% on a CPU.
    The linear layers are applied with `F.linear` (the same numbers as calling them). Same
    state-dict keys as a plain `nn.Sequential` (net.0.weight, net.2.weight, ...)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # F.linear on the layer's own parameters: the kernel `layer(x)` runs, without the module
        # call's hook machinery (benchmarks/bench_overheads.py on a 2-core EPYC: an explorative
        # batch-of-one act 1.10x faster, an update about 1%)
        for layer in self:
            if isinstance(layer, nn.Linear):
                x = F.linear(x, layer.weight, layer.bias)
            elif isinstance(layer, nn.ReLU):
                x = x.relu_()
            else:
                x = layer(x)
        return x


def mlp(sizes: list[int], out_act: nn.Module | None = None) -> MLP:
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
    return MLP(*layers)


def network_widths(in_dim: int, act_dim: int, hidden: tuple[int, ...]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The layer widths of the actor and of the critic, as `Actor` and `Critic` build them."""
    return (in_dim, *hidden, act_dim), (in_dim + act_dim, *hidden, 1)


class Actor(nn.Module):
    """pi(normalised [o, g]) -> action in [-1, 1]^a."""

    def __init__(self, in_dim: int, act_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.net = mlp(list(network_widths(in_dim, act_dim, hidden)[0]), nn.Tanh())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class Critic(nn.Module):
    """Q(normalised [o, g], action in [-1, 1]^a) -> [n, 1]."""

    def __init__(self, in_dim: int, act_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.net = mlp(list(network_widths(in_dim, act_dim, hidden)[1]))

    def forward(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([x, a], dim=-1))
