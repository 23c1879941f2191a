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
from torch.optim.adam import adam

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
        # the fused Adam kernel's per-row views and float step counters (kept equal to steps)
        self._theta_rows = self.theta.detach().unbind(0)
        self._m_rows, self._v_rows = self.m.unbind(0), self.v.unbind(0)
        self._step_counts = [torch.zeros((), device=self.device) for _ in range(k)]
        groups: dict[tuple[float, float, float, float], list[int]] = {}
        for i, c in enumerate(configs):
            groups.setdefault((c.learning_rate, *c.adam_betas, c.adam_eps), []).append(i)
        self._adam_groups = list(groups.items())
        self.diverged = np.zeros(k, dtype=bool)
        self.gamma = column([c.gamma for c in configs])
        self.max_norm = torch.tensor([c.max_grad_norm for c in configs], device=self.device)
        self.loss_limit = np.array([c.divergence_loss for c in configs])
        self.tau = column([c.target_tau for c in configs])
        self._hard_sync = all(c.target_tau >= 1.0 for c in configs)
        self.target_period = np.array([c.target_update for c in configs], dtype=np.int64)
        self._no_target = self.target_period == 0
        self.double = configs[0].double_dqn
        self.loss_kind = configs[0].loss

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
        """Per-agent gradient clipping, then Adam (``torch.optim.Adam``'s fused kernel, the
        same arithmetic) on the rows in ``mask``; ``norm`` ``(K,)`` is each row's gradient norm.

        Agents with equal (lr, β1, β2, ε) share one kernel call over their rows; the kernel
        treats each row on its own, so an agent's result never depends on its neighbours."""
        with torch.no_grad():
            scale = torch.where(self.max_norm > 0, (self.max_norm / (norm + 1e-6)).clamp(max=1.0), 1.0)
            grad.mul_(scale.view(-1, 1))
            self.steps += mask
            grads = grad.unbind(0)
            for (lr, beta1, beta2, eps), members in self._adam_groups:
                rows = [k for k in members if mask[k]]
                if not rows:
                    continue
                adam([self._theta_rows[k] for k in rows], [grads[k] for k in rows],
                     [self._m_rows[k] for k in rows], [self._v_rows[k] for k in rows], [],
                     [self._step_counts[k] for k in rows], fused=True, amsgrad=False, beta1=beta1,
                     beta2=beta2, lr=lr, weight_decay=0.0, eps=eps, maximize=False)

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
        for count, value in zip(self._step_counts, self.steps.tolist(), strict=True):
            count.fill_(value)
        self.diverged = np.asarray(counters["diverged"], dtype=bool)
