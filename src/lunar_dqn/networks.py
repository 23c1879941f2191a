"""The batched MLP: K independent Q-networks evaluated as one stack of tensor ops.

All K agents' weights live in one flat tensor ``theta`` of shape ``(K, P)``; each layer's
weight ``(K, in, out)`` and bias ``(K, 1, out)`` are views into it. A forward pass is one
``torch.baddbmm`` per layer, so K agents cost about what one does on a CPU, and the optimizer,
gradient clipping and target syncs each act on one ``(K, P)`` tensor with per-agent rows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch


class Layout:
    """Where each layer's weight and bias sit in a flat parameter row of length ``size``."""

    def __init__(self, sizes: Sequence[int]):
        """``sizes`` = (obs_dim, *hidden_sizes, n_actions)."""
        self.sizes = tuple(int(s) for s in sizes)
        self.slices: list[tuple[slice, slice, int, int]] = []
        offset = 0
        for fan_in, fan_out in zip(self.sizes[:-1], self.sizes[1:], strict=True):
            w = slice(offset, offset + fan_in * fan_out)
            offset = w.stop
            b = slice(offset, offset + fan_out)
            offset = b.stop
            self.slices.append((w, b, fan_in, fan_out))
        self.size = offset

    def init(self, seeds: Sequence[int], device: torch.device | str = "cpu") -> torch.Tensor:
        """Initial ``theta`` ``(K, P)``: per agent, PyTorch's ``nn.Linear`` default
        U(−1/√in, 1/√in) for weights and biases, drawn from a generator seeded by that agent's
        seed only."""
        rows = []
        for seed in seeds:
            gen = torch.Generator().manual_seed(int(seed))
            row = torch.empty(self.size)
            for w, b, fan_in, _ in self.slices:
                bound = 1.0 / math.sqrt(fan_in)
                row[w] = torch.rand(w.stop - w.start, generator=gen) * 2 * bound - bound
                row[b] = torch.rand(b.stop - b.start, generator=gen) * 2 * bound - bound
            rows.append(row)
        return torch.stack(rows).to(device)

    def unpack(self, theta: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Views ``[(W (K, in, out), b (K, 1, out)), ...]`` into ``theta`` ``(K, P)``."""
        k = theta.shape[0]
        return [(theta[:, w].view(k, fi, fo), theta[:, b].view(k, 1, fo))
                for w, b, fi, fo in self.slices]

    def forward(self, layers: list[tuple[torch.Tensor, torch.Tensor]], x: torch.Tensor) -> torch.Tensor:
        """Q-values ``(K, B, n_actions)`` for observations ``x`` ``(K, B, obs_dim)``, given the
        layers from :meth:`unpack`."""
        for i, (weight, bias) in enumerate(layers):
            x = torch.baddbmm(bias, x, weight)
            if i < len(layers) - 1:
                x = torch.relu(x)
        return x

    def forward_cached(self, layers: list[tuple[torch.Tensor, torch.Tensor]],
                       x: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """Like :meth:`forward`, also returning each layer's input ``[(K, B, in), ...]`` (the
        observations, then each hidden layer's ReLU output), which :meth:`backward` needs."""
        inputs = []
        for i, (weight, bias) in enumerate(layers):
            inputs.append(x)
            x = torch.baddbmm(bias, x, weight)
            if i < len(layers) - 1:
                x = torch.relu(x)
        return x, inputs

    def backward(self, layers: list[tuple[torch.Tensor, torch.Tensor]], inputs: list[torch.Tensor],
                 grad_out: torch.Tensor) -> torch.Tensor:
        """Gradient ``(K, P)`` of a loss with respect to ``theta``, in theta's layout, given
        ``grad_out`` ``(K, B, n_actions)`` = ∂loss/∂output and the layer inputs from
        :meth:`forward_cached`: backpropagation through the stack, written out.

        For layer i, z = x·W + b: ∂W = xᵀ·∂z (one ``bmm``), ∂b = Σ_B ∂z, and ∂x = ∂z·Wᵀ, which
        through the ReLU that made x (x = relu(z′)) gives ∂z′ = ∂x where x > 0, else 0.
        """
        grads: list[torch.Tensor] = []
        grad_z = grad_out
        for i in range(len(layers) - 1, -1, -1):
            weight, _ = layers[i]
            x = inputs[i]
            grads.append(grad_z.sum(dim=1))                              # ∂b (K, out)
            grads.append(torch.bmm(x.transpose(1, 2), grad_z).flatten(1))  # ∂W (K, in·out)
            if i > 0:
                grad_z = torch.bmm(grad_z, weight.transpose(1, 2)) * (x > 0)
        grads.reverse()  # W0, b0, W1, b1, ...: theta's order
        return torch.cat(grads, dim=1)

    def from_linear(self, weights: Sequence[torch.Tensor], biases: Sequence[torch.Tensor]) -> torch.Tensor:
        """One row ``(P,)`` from ``nn.Linear`` weights ``(out, in)`` and biases ``(out,)``."""
        row = torch.empty(self.size)
        for (w, b, _, _), weight, bias in zip(self.slices, weights, biases, strict=True):
            row[w] = weight.detach().t().reshape(-1)
            row[b] = bias.detach().reshape(-1)
        return row
