"""The batched MLP: K independent Q-networks evaluated as one stack of tensor ops.

All K agents' weights live in one flat tensor ``theta`` of shape ``(K, P)``; each layer's
weight ``(K, in, out)`` and bias ``(K, 1, out)`` are views into it. A forward pass is one
``torch.baddbmm`` per layer, so K agents cost about what one does on a CPU, and the optimizer,
gradient clipping and target syncs each act on one ``(K, P)`` tensor with per-agent rows.

Two options change the architecture (both off by default, so the paper's network is the plain
MLP): ``layer_norm`` normalises every hidden layer before its ReLU, with a learned gain and shift
(Ba et al. 2016, ``nn.LayerNorm``'s ε = 1e-5; in value-based RL: Lyle et al. 2024 and
Gallici et al. 2024's PQN); ``dueling`` makes the last layer output V(s) and A(s, ·) and
Q = V + A − mean A (Wang et al. 2016). The backward pass is written out for both: eager it is about
1.3-1.7x faster than autograd at one agent, compiled they are even (docs/benchmarks.md,
"Backward pass: hand-written against autograd").
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

LN_EPS = 1e-5  # nn.LayerNorm's default


def _layer_norm(z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(z − mean) / √(var + ε) over the last dimension, and 1 / √(var + ε) ``(..., 1)``."""
    mean = z.mean(dim=-1, keepdim=True)
    centred = z - mean
    inv = torch.rsqrt(centred.square().mean(dim=-1, keepdim=True) + LN_EPS)
    return centred * inv, inv


class Layout:
    """Where each parameter sits in a flat row of length ``size``, and the network's passes.

    Per layer, its weight (in·out) then its bias (out); with ``layer_norm``, each hidden layer's
    gain (out, initially 1) and shift (out, 0) follow its bias. With ``dueling`` the last layer has
    ``n_actions + 1`` outputs, V(s) first; ``sizes`` still ends with ``n_actions``.
    """

    def __init__(self, sizes: Sequence[int], layer_norm: bool = False, dueling: bool = False):
        """``sizes`` = (obs_dim, *hidden_sizes, n_actions)."""
        self.sizes = tuple(int(s) for s in sizes)
        self.layer_norm, self.dueling = bool(layer_norm), bool(dueling)
        widths = (*self.sizes[:-1], self.sizes[-1] + int(self.dueling))
        self.slices: list[tuple[slice, slice, int, int]] = []
        self.norms: list[tuple[slice, slice]] = []  # (gain, shift) of each hidden layer, with layer_norm
        offset = 0
        for i, (fan_in, fan_out) in enumerate(zip(widths[:-1], widths[1:], strict=True)):
            w = slice(offset, offset + fan_in * fan_out)
            b = slice(w.stop, w.stop + fan_out)
            offset = b.stop
            self.slices.append((w, b, fan_in, fan_out))
            if self.layer_norm and i < len(widths) - 2:
                self.norms.append((slice(offset, offset + fan_out), slice(offset + fan_out, offset + 2 * fan_out)))
                offset += 2 * fan_out
        self.size = offset

    def init(self, seeds: Sequence[int], device: torch.device | str = "cpu") -> torch.Tensor:
        """Initial ``theta`` ``(K, P)``: per agent, PyTorch's ``nn.Linear`` default
        U(−1/√in, 1/√in) for weights and biases, drawn from a generator seeded by that agent's
        seed only; LayerNorm gains 1 and shifts 0 (``nn.LayerNorm``'s)."""
        rows = []
        for seed in seeds:
            gen = torch.Generator().manual_seed(int(seed))
            row = torch.empty(self.size)
            for w, b, fan_in, _ in self.slices:
                bound = 1.0 / math.sqrt(fan_in)
                row[w] = torch.rand(w.stop - w.start, generator=gen) * 2 * bound - bound
                row[b] = torch.rand(b.stop - b.start, generator=gen) * 2 * bound - bound
            for gain, shift in self.norms:
                row[gain], row[shift] = 1.0, 0.0
            rows.append(row)
        return torch.stack(rows).to(device)

    def unpack(self, theta: torch.Tensor) -> list[tuple[torch.Tensor, ...]]:
        """Views into ``theta`` ``(K, P)``, one tuple per layer: ``(W (K, in, out), b (K, 1, out))``,
        and with ``layer_norm`` a hidden layer's ``(W, b, gain (K, 1, out), shift (K, 1, out))``."""
        k = theta.shape[0]
        layers: list[tuple[torch.Tensor, ...]] = []
        for i, (w, b, fi, fo) in enumerate(self.slices):
            layer: tuple[torch.Tensor, ...] = (theta[:, w].view(k, fi, fo), theta[:, b].view(k, 1, fo))
            if i < len(self.norms):
                gain, shift = self.norms[i]
                layer += (theta[:, gain].view(k, 1, fo), theta[:, shift].view(k, 1, fo))
            layers.append(layer)
        return layers

    def _head(self, out: torch.Tensor) -> torch.Tensor:
        """Q ``(K, B, A)`` from the last layer's output: itself, or with ``dueling`` (V, A) of
        ``(K, B, A + 1)`` as Q = V + A − mean A."""
        if not self.dueling:
            return out
        value, advantage = out[..., :1], out[..., 1:]
        return value + (advantage - advantage.mean(dim=-1, keepdim=True))

    def forward(self, layers: list[tuple[torch.Tensor, ...]], x: torch.Tensor) -> torch.Tensor:
        """Q-values ``(K, B, n_actions)`` for observations ``x`` ``(K, B, obs_dim)``, given the
        layers from :meth:`unpack`."""
        last = len(layers) - 1
        for i, layer in enumerate(layers):
            x = torch.baddbmm(layer[1], x, layer[0])
            if i < last:
                if self.layer_norm:
                    x = torch.addcmul(layer[3], _layer_norm(x)[0], layer[2])
                x = torch.relu(x)
        return self._head(x)

    def forward_cached(self, layers: list[tuple[torch.Tensor, ...]],
                       x: torch.Tensor) -> tuple[torch.Tensor, list[tuple[torch.Tensor, ...]]]:
        """Like :meth:`forward`, also returning what :meth:`backward` needs, per layer: its input
        ``(K, B, in)`` (the observations, then each hidden layer's ReLU output), and with
        ``layer_norm``, for the layers after the first, the normalised pre-activations of the
        layer before ``(K, B, in)`` and their 1/σ ``(K, B, 1)``."""
        cache: list[tuple[torch.Tensor, ...]] = []
        normed: tuple[torch.Tensor, ...] = ()
        last = len(layers) - 1
        for i, layer in enumerate(layers):
            cache.append((x, *normed))
            x = torch.baddbmm(layer[1], x, layer[0])
            if i < last:
                if self.layer_norm:
                    normed = _layer_norm(x)
                    x = torch.addcmul(layer[3], normed[0], layer[2])
                x = torch.relu(x)
        return self._head(x), cache

    def backward(self, layers: list[tuple[torch.Tensor, ...]], cache: list[tuple[torch.Tensor, ...]],
                 grad_out: torch.Tensor) -> torch.Tensor:
        """Gradient ``(K, P)`` of a loss with respect to ``theta``, in theta's layout, given
        ``grad_out`` ``(K, B, n_actions)`` = ∂loss/∂Q and the cache from :meth:`forward_cached`:
        backpropagation through the stack, written out.

        For layer i, z = x·W + b: ∂W = xᵀ·∂z (one ``bmm``), ∂b = Σ_B ∂z, and ∂x = ∂z·Wᵀ, which
        through the ReLU that made x (x = relu(u)) gives ∂u = ∂x where x > 0, else 0. With
        LayerNorm, u = gain·n + shift and n = (z − μ)/σ: ∂gain = Σ_B ∂u·n, ∂shift = Σ_B ∂u, and
        with ∂n = gain·∂u, ∂z = (∂n − mean ∂n − n·mean(∂n·n))/σ. The dueling head gives
        ∂V = Σ_a ∂Q and ∂A = ∂Q − mean_a ∂Q.
        """
        if self.dueling:
            grad_out = torch.cat([grad_out.sum(dim=-1, keepdim=True),
                                  grad_out - grad_out.mean(dim=-1, keepdim=True)], dim=-1)
        chunks: list[list[torch.Tensor]] = [[] for _ in layers]
        grad_z = grad_out
        for i in range(len(layers) - 1, -1, -1):
            weight, x = layers[i][0], cache[i][0]
            chunks[i] = [torch.bmm(x.transpose(1, 2), grad_z).flatten(1), grad_z.sum(dim=1), *chunks[i]]  # ∂W, ∂b
            if i > 0:
                grad_z = torch.bmm(grad_z, weight.transpose(1, 2)) * (x > 0)
                if self.layer_norm:
                    normed, inv = cache[i][1], cache[i][2]
                    chunks[i - 1] = [(grad_z * normed).sum(dim=1), grad_z.sum(dim=1)]  # ∂gain, ∂shift
                    grad_n = grad_z * layers[i - 1][2]
                    grad_z = inv * (grad_n - grad_n.mean(dim=-1, keepdim=True)
                                    - normed * (grad_n * normed).mean(dim=-1, keepdim=True))
        return torch.cat([chunk for layer in chunks for chunk in layer], dim=1)

    def from_linear(self, weights: Sequence[torch.Tensor], biases: Sequence[torch.Tensor]) -> torch.Tensor:
        """One row ``(P,)`` of a plain layout (no ``layer_norm``, no ``dueling``) from
        ``nn.Linear`` weights ``(out, in)`` and biases ``(out,)``."""
        row = torch.empty(self.size)
        for (w, b, _, _), weight, bias in zip(self.slices, weights, biases, strict=True):
            row[w] = weight.detach().t().reshape(-1)
            row[b] = bias.detach().reshape(-1)
        return row
