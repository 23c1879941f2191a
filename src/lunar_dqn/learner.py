"""Learning for K agents at once: TD targets, losses, per-agent clipping, Adam, target syncs.

Everything here is per agent: each row of ``theta`` ``(K, P)`` has its own learning rate,
Adam moments and step count, its own gradient-norm clip, its own γ and target period, and a
mask decides which agents take a step. An agent whose loss or gradient is not finite, or whose
loss exceeds its ``divergence_loss``, is marked diverged and never steps again; the others are
untouched by it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from lunar_dqn.config import Config
from lunar_dqn.networks import Layout


def done_flags(terminated: np.ndarray, truncated: np.ndarray, truncation: str) -> np.ndarray:
    """1.0 where the TD target must not bootstrap: termination always, truncation (time
    limit) only under ``truncation: terminal`` (the old gym ``done``)."""
    stop = terminated | (truncated & (truncation == "terminal"))
    return stop.astype(np.float32)


def td_targets(reward: torch.Tensor, done: torch.Tensor, gamma: torch.Tensor,
               next_q_target: torch.Tensor, next_q_online: torch.Tensor | None = None) -> torch.Tensor:
    """y = r + γ (1 − done) · V(s′), all ``(K, B)``; ``gamma`` ``(K, 1)``.

    ``next_q_target`` ``(K, B, A)`` are Q(s′, ·) from the target network (the online one when
    there is none). With ``next_q_online`` given (double DQN), a′ = argmax of the online
    Q-values and V(s′) = Q_target(s′, a′); otherwise V(s′) = max Q_target(s′, ·).
    """
    if next_q_online is None:
        value = next_q_target.max(dim=2).values
    else:
        best = next_q_online.argmax(dim=2, keepdim=True)
        value = next_q_target.gather(2, best).squeeze(2)
    return reward + gamma * (1.0 - done) * value


def td_loss(prediction: torch.Tensor, target: torch.Tensor, kind: str) -> torch.Tensor:
    """Mean over the batch of the squared (``mse``) or Huber (δ = 1) TD error: ``(K, B)`` → ``(K,)``."""
    error = prediction - target
    if kind == "mse":
        per = error.square()
    else:
        absolute = error.abs()
        per = torch.where(absolute < 1.0, 0.5 * error.square(), absolute - 0.5)
    return per.mean(dim=1)


_TINY = torch.finfo(torch.float32).tiny


class Learner:
    """Online and target parameters of K agents, their Adam state, and the gradient step."""

    def __init__(self, layout: Layout, configs: Sequence[Config], device: torch.device | str = "cpu"):
        self.layout = layout
        self.device = torch.device(device)
        k = len(configs)

        def column(values: list[float]) -> torch.Tensor:
            return torch.tensor(values, dtype=torch.float32, device=self.device).view(k, 1)

        self.theta = layout.init([c.seed for c in configs], self.device)
        self.target = self.theta.clone()
        # Per-layer views into theta and target: the online views are autograd leaves, so a
        # backward pass writes one small gradient per layer, concatenated into (K, P) below.
        self.params = [t.requires_grad_(True) for layer in layout.unpack(self.theta) for t in layer]
        self._online_layers = list(zip(self.params[::2], self.params[1::2], strict=True))
        self._target_layers = layout.unpack(self.target)
        self.m = torch.zeros_like(self.target)
        self.v = torch.zeros_like(self.target)
        self.steps = np.zeros(k, dtype=np.int64)  # Adam step count per agent
        self.diverged = np.zeros(k, dtype=bool)
        self.lr = np.array([c.learning_rate for c in configs])
        self.beta1 = np.array([c.adam_betas[0] for c in configs])
        self.beta2 = np.array([c.adam_betas[1] for c in configs])
        self.eps = column([c.adam_eps for c in configs])
        self.gamma = column([c.gamma for c in configs])
        self.max_norm = torch.tensor([c.max_grad_norm for c in configs], device=self.device)
        self.loss_limit = np.array([c.divergence_loss for c in configs])
        self.tau = column([c.target_tau for c in configs])
        self._hard_sync = all(c.target_tau >= 1.0 for c in configs)
        self.target_period = np.array([c.target_update for c in configs], dtype=np.int64)
        self._no_target = self.target_period == 0
        self.double = configs[0].double_dqn
        self.loss_kind = configs[0].loss
        self._one_minus_beta1 = column((1 - self.beta1).tolist())
        self._beta2 = column(self.beta2.tolist())
        self._one_minus_beta2 = 1 - self._beta2

    def q_values(self, obs: torch.Tensor) -> torch.Tensor:
        """Online Q-values ``(K, B, A)`` for ``obs`` ``(K, B, obs_dim)``, without gradients."""
        with torch.no_grad():
            return self.layout.forward(self._online_layers, obs)

    def step(self, batch: dict[str, torch.Tensor], mask: np.ndarray) -> np.ndarray:
        """One gradient step for the agents where ``mask`` ``(K,)`` is true.

        Returns the loss per agent ``(K,)`` (NaN where masked). Agents whose loss or
        gradient is not finite, or whose loss exceeds ``divergence_loss``, are added to
        :attr:`diverged` and left unchanged.
        """
        mask = mask & ~self.diverged
        # no target network (target_update 0): bootstrap from the online weights
        bootstrap_layers = self._target_layers
        if self._no_target.all():
            bootstrap_layers = self._online_layers
        elif (mask & self._no_target).any():
            self.sync_target(mask & self._no_target)
        q = self.layout.forward(self._online_layers, batch["obs"])
        q_taken = q.gather(2, batch["action"].unsqueeze(2)).squeeze(2)
        with torch.no_grad():
            next_target = self.layout.forward(bootstrap_layers, batch["next_obs"])
            next_online = self.layout.forward(self._online_layers, batch["next_obs"]) if self.double else None
            y = td_targets(batch["reward"], batch["done"], self.gamma, next_target, next_online)
        loss = td_loss(q_taken, y, self.loss_kind)
        weight = torch.as_tensor(mask, dtype=loss.dtype, device=self.device)
        grads = torch.autograd.grad((loss * weight).sum(), self.params)
        grad = torch.cat([g.flatten(1) for g in grads], dim=1)  # (K, P), theta's layout
        norm = grad.norm(dim=1)  # (K,): not finite when any element is not
        loss_np = loss.detach().cpu().numpy().astype(np.float64)
        finite = np.isfinite(loss_np) & np.isfinite(norm.cpu().numpy()) & (loss_np <= self.loss_limit)
        self.diverged |= mask & ~finite
        mask = mask & finite
        if mask.any():
            self._adam(grad, norm, mask)
        loss_np[~mask] = np.nan
        return loss_np

    def _adam(self, grad: torch.Tensor, norm: torch.Tensor, mask: np.ndarray) -> None:
        """Per-agent gradient clipping and Adam (as ``torch.optim.Adam``) on the rows in
        ``mask``; ``norm`` ``(K,)`` is each row's gradient norm."""
        with torch.no_grad():
            scale = torch.where(self.max_norm > 0, (self.max_norm / (norm + 1e-6)).clamp(max=1.0), 1.0)
            grad = grad * scale.view(-1, 1)
            self.steps += mask
            t = np.maximum(self.steps, 1)
            step_size = self._col(self.lr / (1 - self.beta1 ** t))
            bias2_sqrt = self._col(np.sqrt(1 - self.beta2 ** t))
            if mask.all():  # the common case: in place, no row selection
                self.m.lerp_(grad, self._one_minus_beta1)
                self.v.mul_(self._beta2).addcmul_(grad, grad * self._one_minus_beta2)
                self.theta.sub_(step_size * self.m / self._denominator(self.v, bias2_sqrt))
                return
            rows = torch.as_tensor(mask, device=self.device).view(-1, 1)
            grad = torch.where(rows, grad, 0.0)
            # the same expressions as the fast path above, so that an agent's arithmetic (and its
            # rounding) does not depend on whether other agents step with it
            m = torch.lerp(self.m, grad, self._one_minus_beta1)
            v = torch.addcmul(self.v * self._beta2, grad, grad * self._one_minus_beta2)
            theta = self.theta - step_size * m / self._denominator(v, bias2_sqrt)
            self.m.copy_(torch.where(rows, m, self.m))
            self.v.copy_(torch.where(rows, v, self.v))
            self.theta.copy_(torch.where(rows, theta, self.theta))

    def _denominator(self, v: torch.Tensor, bias2_sqrt: torch.Tensor) -> torch.Tensor:
        """Adam's √v̂ + ε, ``(K, P)``. ``v`` is raised to the smallest normal float first: the
        same result wherever ε ≫ 1e-19 (√tiny is below half an ulp of ε), but the CPU's square
        root of zero, which a dead unit's weights hold, is an order of magnitude slower."""
        return (v.clamp_min(_TINY).sqrt_().div_(bias2_sqrt)).add_(self.eps)

    def _col(self, values: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(values, dtype=torch.float32, device=self.device).view(-1, 1)

    def sync_target(self, mask: np.ndarray) -> None:
        """target ← τ·θ + (1 − τ)·target for agents in ``mask`` (τ = 1: a hard copy)."""
        if not mask.any():
            return
        with torch.no_grad():
            if mask.all() and self._hard_sync:
                self.target.copy_(self.theta)
                return
            rows = torch.as_tensor(mask, device=self.device).view(-1, 1)
            online = self.theta
            blended = torch.where(self.tau >= 1.0, online, torch.lerp(self.target, online, self.tau))
            self.target.copy_(torch.where(rows, blended, self.target))

    def due_for_sync(self, env_steps: np.ndarray) -> np.ndarray:
        """Agents whose target period divides their env step count ``(K,)``."""
        period = np.maximum(self.target_period, 1)
        return (self.target_period > 0) & (env_steps % period == 0)

    def state(self) -> tuple[dict[str, torch.Tensor], dict[str, list]]:
        """Tensors and counters for a checkpoint."""
        tensors = {"theta": self.theta, "target": self.target, "adam_m": self.m, "adam_v": self.v}
        return tensors, {"adam_steps": self.steps.tolist(), "diverged": self.diverged.tolist()}

    def load_state(self, tensors: dict[str, torch.Tensor], counters: dict[str, list]) -> None:
        """Restore what :meth:`state` returned."""
        with torch.no_grad():
            self.theta.copy_(tensors["theta"])
            self.target.copy_(tensors["target"])
            self.m.copy_(tensors["adam_m"])
            self.v.copy_(tensors["adam_v"])
        self.steps = np.asarray(counters["adam_steps"], dtype=np.int64)
        self.diverged = np.asarray(counters["diverged"], dtype=bool)
