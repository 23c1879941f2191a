"""Learning for K agents at once: TD targets, losses, per-agent clipping, Adam, target syncs.

Everything here is per agent: each row of ``theta`` ``(K, P)`` has its own learning rate (and
its schedule), Adam moments and step count, its own Polyak-averaged evaluation weights, its own
gradient-norm clip, its own γ and target period, and a mask decides which agents take a step.
An agent whose loss or gradient is not finite, or whose loss exceeds its ``divergence_loss``,
is marked diverged and never steps again; the others are untouched by it.

The gradient step is one function, :func:`gradient_step`, of (rules, state, hyperparameters,
batch, mask): forward over s and s′, TD target, loss, backward, clipping, Adam and the divergence
flags. :func:`gradient_steps` runs G of them in a row, and :class:`Learner` calls that as it is
(eager) or through ``torch.compile`` (one graph of the same body).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch.optim.adam import adam

from lunar_dqn.core.networks import Layout


def done_flags(terminated: np.ndarray, truncated: np.ndarray, truncation: str) -> np.ndarray:
    """1.0 where the TD target must not bootstrap: termination always, truncation (time
    limit) only under ``truncation: terminal`` (the old gym ``done``)."""
    stop = terminated | (truncated & (truncation == "terminal"))
    return stop.astype(np.float32)


def td_targets(reward: torch.Tensor, done: torch.Tensor, gamma: torch.Tensor,
               next_q_target: torch.Tensor, next_q_online: torch.Tensor | None = None,
               horizon: torch.Tensor | None = None) -> torch.Tensor:
    """y = r + γ (1 − done) · V(s′), all ``(K, B)``; ``gamma`` ``(K, 1)``.

    ``next_q_target`` ``(K, B, A)`` are Q(s′, ·) from the target network (the online one when
    there is none). With ``next_q_online`` given (double DQN), a′ = argmax of the online
    Q-values and V(s′) = Q_target(s′, a′); otherwise V(s′) = max Q_target(s′, ·). With
    ``horizon`` m ``(K, B)`` (n-step returns: r is then a discounted sum of m rewards and s′ the
    state m steps on), the bootstrap is discounted by γᵐ instead of γ.
    """
    if next_q_online is None:
        value = next_q_target.max(dim=2).values
    else:
        best = next_q_online.argmax(dim=2, keepdim=True)
        value = next_q_target.gather(2, best).squeeze(2)
    discount = gamma if horizon is None else gamma ** horizon
    return reward + discount * (1.0 - done) * value


def td_loss(prediction: torch.Tensor, target: torch.Tensor, kind: str) -> torch.Tensor:
    """Mean over the batch of the squared (``mse``) or Huber (δ = 1) TD error: ``(K, B)`` → ``(K,)``."""
    return _loss_and_slope(prediction - target, kind)[0]


def _loss_and_slope(error: torch.Tensor, kind: str,
                    weight: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """The loss ``(K,)`` of TD errors ``(K, B)`` (the batch mean of each sample's term, times its
    importance ``weight`` ``(K, B)`` where given) and its derivative ``(K, B)`` with respect to
    each prediction."""
    batch = error.shape[1]
    if kind == "mse":
        per, slope = error.square(), error * (2.0 / batch)
    else:
        absolute = error.abs()
        per = torch.where(absolute < 1.0, 0.5 * error.square(), absolute - 0.5)
        slope = error.clamp(-1.0, 1.0) / batch
    if weight is not None:
        per, slope = weight * per, weight * slope
    return per.mean(dim=1), slope


def learning_rate_factor(schedule: str, floor: float, fraction: float | np.ndarray) -> float | np.ndarray:
    """The learning rate's multiplier at ``fraction`` (a number or an array) of the budget done (clipped
    to [0, 1]): 1 throughout (``constant``), or from 1 down to ``floor`` along a line
    (``linear``) or a half cosine (``cosine``, Loshchilov & Hutter 2017, without restarts)."""
    f = np.clip(fraction, 0.0, 1.0)
    if schedule == "linear":
        return 1.0 - (1.0 - floor) * f
    if schedule == "cosine":
        return floor + (1.0 - floor) * 0.5 * (1.0 + np.cos(math.pi * f))
    return np.ones_like(f)


@dataclass(frozen=True)
class Rules:
    """What fixes a step's code path, shared by every agent of a population."""

    layout: Layout
    double_dqn: bool
    loss: str                 # "mse" or "huber"
    bootstrap: str            # "target", "online" (no agent has a target network) or "mixed"
    # agents with equal (lr, β1, β2, ε) share one call of PyTorch's fused Adam kernel (eager)
    adam_groups: tuple[tuple[tuple[float, float, float, float], tuple[int, ...]], ...]
    scheduled: bool = False   # some agent's learning rate follows a schedule: eager Adam reads hyper["lr"]
    average: bool = False     # some agent keeps Polyak-averaged evaluation weights (state["average"])


def gradient_step(rules: Rules, state: dict[str, torch.Tensor], hyper: dict[str, torch.Tensor],
                  batch: dict[str, torch.Tensor], mask: torch.Tensor) -> torch.Tensor:
    """One gradient step for the agents in ``mask`` ``(K,)`` that have not diverged, in place.

    ``state``: ``theta``, ``target``, ``adam_m``, ``adam_v`` ``(K, P)``; ``adam_step`` ``(K,)``
    float (Adam's step count, the one place it is kept); ``adam_beta1_power``,
    ``adam_beta2_power`` ``(K,)`` (β1ᵗ, β2ᵗ); ``diverged`` ``(K,)`` bool; with ``rules.average``
    also ``average`` ``(K, P)``, moved towards θ after each step by ``hyper["average_rate"]``.
    ``hyper``: ``lr``, ``beta1``, ``beta2``, ``eps``, ``gamma`` ``(K, 1)``; ``max_norm``,
    ``loss_limit`` ``(K,)``; ``no_target`` ``(K, 1)`` bool; ``average_rate`` ``(K, 1)``.
    ``batch``: ``obs``, ``next_obs`` ``(K, B, obs_dim)``; ``action`` ``(K, B)`` int64; ``reward``,
    ``done`` ``(K, B)``; with n-step returns also ``horizon`` ``(K, B)``; from a weighted replay
    (prioritized) also ``weight`` ``(K, B)``, each sample's importance in the loss.

    Returns the loss per agent ``(K,)``, NaN where the agent did not step, and the TD errors
    Q(s, a) − y ``(K, B)`` before the step (what a prioritized replay takes back). An agent whose loss or
    gradient norm is not finite, or whose loss exceeds its limit, is flagged in ``diverged`` and
    left unchanged. The same body runs eager or under ``torch.compile``: only Adam's kernel
    differs (PyTorch's fused kernel eager; the same formula fused by inductor when compiled).
    """
    layout = rules.layout
    online = layout.unpack(state["theta"])
    q, inputs = layout.forward_cached(online, batch["obs"])                    # (K, B, A)
    y = td_target(rules, state, hyper, batch, online)
    action = batch["action"].unsqueeze(2)
    error = q.gather(2, action).squeeze(2) - y                                 # (K, B)
    loss, slope = _loss_and_slope(error, rules.loss, batch.get("weight"))
    grad = layout.backward(online, inputs, torch.zeros_like(q).scatter(2, action, slope.unsqueeze(2)))
    # compiled, Adam is the formula inductor fuses; eager, PyTorch's fused kernel
    adam = adam_formula if torch.compiler.is_compiling() else fused_adam
    stepping = apply_gradient(rules, state, hyper, grad, loss, mask, adam)
    return torch.where(stepping, loss, torch.nan), error


def td_target(rules: Rules, state: dict[str, torch.Tensor], hyper: dict[str, torch.Tensor],
              batch: dict[str, torch.Tensor], online: list[tuple[torch.Tensor, ...]]) -> torch.Tensor:
    """The TD targets y ``(K, B)`` of :func:`gradient_step`'s batch, without gradients: bootstrapped
    from the target network, from θ itself (``online``, its layers) where an agent has none, with
    double DQN's argmax of θ where the rules say so."""
    layout, theta = rules.layout, state["theta"]
    with torch.no_grad():
        if rules.bootstrap == "online":     # no target network: r + γ·max Q(s′) from θ itself
            bootstrap = online
        elif rules.bootstrap == "target":
            bootstrap = layout.unpack(state["target"])
        else:
            bootstrap = layout.unpack(torch.where(hyper["no_target"], theta, state["target"]))
        next_q = layout.forward(bootstrap, batch["next_obs"])
        next_online = None
        if rules.double_dqn:                # Q(s′) of θ is next_q itself where θ is the bootstrap net
            next_online = next_q if rules.bootstrap == "online" else layout.forward(online, batch["next_obs"])
        return td_targets(batch["reward"], batch["done"], hyper["gamma"], next_q, next_online, batch.get("horizon"))


AdamFn = Callable[["Rules", dict[str, torch.Tensor], dict[str, torch.Tensor], torch.Tensor, torch.Tensor], None]


def apply_gradient(rules: Rules, state: dict[str, torch.Tensor], hyper: dict[str, torch.Tensor], grad: torch.Tensor,
                   loss: torch.Tensor, mask: torch.Tensor, adam: AdamFn) -> torch.Tensor:
    """:func:`gradient_step`'s gradient ``grad`` ``(K, P)`` of ``loss`` ``(K,)`` taken by the agents
    of ``mask`` that have not diverged: divergence flags, per-agent norm clipping, ``adam``, the
    Polyak-averaged weights; the agents that stepped ``(K,)``."""
    norm = grad.norm(dim=1)                                                    # (K,)
    finite = torch.isfinite(loss) & torch.isfinite(norm) & (loss <= hyper["loss_limit"])
    asked = mask & ~state["diverged"]
    state["diverged"].logical_or_(asked & ~finite)
    stepping = asked & finite
    max_norm = hyper["max_norm"]
    clip = torch.where(max_norm > 0, (max_norm / (norm + 1e-6)).clamp(max=1.0), 1.0)
    adam(rules, state, hyper, grad * clip.unsqueeze(1), stepping)
    if rules.average:  # ē ← ē + rate·(θ − ē) for the agents that stepped
        average = state["average"]
        average.copy_(torch.where(stepping.unsqueeze(1), torch.lerp(average, state["theta"], hyper["average_rate"]),
                                  average))
    return stepping


def fused_adam(rules: Rules, state: dict[str, torch.Tensor], hyper: dict[str, torch.Tensor], grad: torch.Tensor,
               stepping: torch.Tensor) -> None:
    """Adam on the rows of ``stepping`` ``(K,)``: m ← β1·m + (1−β1)·g, v ← β2·v + (1−β2)·g²,
    θ ← θ − lr/(1−β1ᵗ) · m / (√v/√(1−β2ᵗ) + ε), per agent.

    β1ᵗ and β2ᵗ are kept as running products (``adam_beta1_power``, ``adam_beta2_power``
    ``(K,)``), as TensorFlow's Adam does: compiled, a power of a per-row scalar would be
    recomputed for every element (inductor keeps libm's errno semantics, so the C++ compiler may
    not hoist it), about 60 µs a step at one agent. Eager (this function), PyTorch's fused kernel
    computes them from the step count; the formula run eager (:func:`adam_formula`, what the
    compiled step runs) made a paper tick at K = 12 2.4-3x slower (docs/benchmarks.md, "Backward
    pass: hand-written against autograd"). Agents of one ``rules.adam_groups`` group at one rate
    share a kernel call."""
    _advance_powers(state, hyper, stepping)
    theta, m, v, step = state["theta"], state["adam_m"], state["adam_v"], state["adam_step"]
    on = stepping.cpu().numpy()
    if not on.any():
        return
    rows = (theta.unbind(0), grad.unbind(0), m.unbind(0), v.unbind(0), step.unbind(0))
    rates = hyper["lr"].view(-1).tolist() if rules.scheduled else None  # this step's, per agent
    for (lr, b1, b2, eps), members in rules.adam_groups:
        by_rate: dict[float, list[int]] = {}
        for k in members:
            if on[k]:  # at its base rate, the exact one: not float32's, whichever agents are beside it
                by_rate.setdefault(lr if rates is None or rates[k] == float(np.float32(lr)) else rates[k], []).append(k)
        for rate, ks in by_rate.items():
            params, grads, ms, vs, steps = ([part[k] for k in ks] for part in rows)
            adam(params, grads, ms, vs, [], steps, fused=True, amsgrad=False, beta1=b1, beta2=b2, lr=rate,
                 weight_decay=0.0, eps=eps, maximize=False)


def _advance_powers(state: dict[str, torch.Tensor], hyper: dict[str, torch.Tensor],
                    stepping: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """β1ᵗ and β2ᵗ ``(K,)`` one step on for the rows of ``stepping``, in place; returned ``(K, 1)``."""
    row = stepping.unsqueeze(1)
    power1 = torch.where(row, state["adam_beta1_power"].unsqueeze(1) * hyper["beta1"],
                         state["adam_beta1_power"].unsqueeze(1))
    power2 = torch.where(row, state["adam_beta2_power"].unsqueeze(1) * hyper["beta2"],
                         state["adam_beta2_power"].unsqueeze(1))
    state["adam_beta1_power"].copy_(power1.squeeze(1))
    state["adam_beta2_power"].copy_(power2.squeeze(1))
    return power1, power2


def adam_formula(rules: Rules, state: dict[str, torch.Tensor], hyper: dict[str, torch.Tensor], grad: torch.Tensor,
                 stepping: torch.Tensor) -> None:
    """:func:`fused_adam`'s formula in tensor ops (what inductor fuses when the step is compiled; it runs
    eager too): the rows of ``stepping`` take one Adam step of ``grad`` ``(K, P)``, in place."""
    theta, m, v, step = state["theta"], state["adam_m"], state["adam_v"], state["adam_step"]
    beta1, beta2 = hyper["beta1"], hyper["beta2"]
    row = stepping.unsqueeze(1)
    power1, power2 = _advance_powers(state, hyper, stepping)
    step.add_(stepping.to(step.dtype))
    new_m = torch.lerp(m, grad, 1.0 - beta1)
    new_v = v * beta2 + (1.0 - beta2) * grad * grad
    denom = new_v.sqrt() / (1.0 - power2).sqrt() + hyper["eps"]
    new_theta = theta - hyper["lr"] / (1.0 - power1) * new_m / denom
    theta.copy_(torch.where(row, new_theta, theta))
    m.copy_(torch.where(row, new_m, m))
    v.copy_(torch.where(row, new_v, v))


def gradient_steps(rules: Rules, state: dict[str, torch.Tensor], hyper: dict[str, torch.Tensor],
                   batches: dict[str, torch.Tensor], mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """G gradient steps in a row (:func:`gradient_step` on batch g with ``mask[g]``): ``batches``
    hold G batches stacked in front (``obs`` ``(G, K, B, obs_dim)``, ...), ``mask`` is ``(G, K)``.
    Returns the losses ``(G, K)`` and the TD errors ``(G, K, B)``. Compiled, the G steps are one
    graph: one call's overhead (about 50 µs here) instead of G."""
    steps = [gradient_step(rules, state, hyper, {name: value[g] for name, value in batches.items()}, mask[g])
             for g in range(mask.shape[0])]
    return torch.stack([loss for loss, _ in steps]), torch.stack([error for _, error in steps])


# the tensors of a checkpoint (the step count and divergence flags go as counters)
CHECKPOINTED = ("theta", "target", "adam_m", "adam_v", "adam_beta1_power", "adam_beta2_power")

StepFn = Callable[[Rules, dict[str, torch.Tensor], dict[str, torch.Tensor], dict[str, torch.Tensor], torch.Tensor],
                  tuple[torch.Tensor, torch.Tensor]]


@dataclass(frozen=True, eq=False)
class LearnerSpec:
    """What the learner takes, per agent ``(K,)`` unless said: the builder
    (:func:`lunar_dqn.training.population.learner_spec`) reads it off the configs."""

    seeds: np.ndarray            # (K,) int: each agent's initial weights
    learning_rate: np.ndarray    # (K,) the base rate
    lr_schedule: tuple[tuple[str, float], ...]  # (K,) of (schedule, floor): learning_rate_factor's
    adam_betas: np.ndarray       # (K, 2) β1, β2
    adam_eps: np.ndarray         # (K,)
    gamma: np.ndarray            # (K,)
    max_grad_norm: np.ndarray    # (K,) 0: no clip
    divergence_loss: np.ndarray  # (K,) a loss above it marks the agent diverged
    target_update: np.ndarray    # (K,) int env steps between target syncs; 0: no target network
    target_tau: np.ndarray       # (K,) 1: a hard copy
    eval_average: np.ndarray     # (K,) Polyak rate of the evaluated weights; 0: θ itself
    double_dqn: bool
    loss: str                    # "mse" or "huber"

    @property
    def k(self) -> int:
        """The number of agents."""
        return len(self.seeds)


class Learner:
    """Online and target parameters of K agents, their Adam state, and the gradient step.

    Args:
        layout: the network's layout.
        spec: the agents' values (:class:`LearnerSpec`).
        device: where the tensors live.
        step_fn: :func:`gradient_steps` itself (eager) or its compiled form
            (:func:`lunar_dqn.training.compiling.compiled_step`).
    """

    def __init__(self, layout: Layout, spec: LearnerSpec, device: torch.device | str = "cpu",
                 step_fn: StepFn = gradient_steps):
        self.layout = layout
        self.device = torch.device(device)
        k = spec.k

        def column(values: np.ndarray) -> torch.Tensor:
            return torch.tensor(np.asarray(values, dtype=np.float64), dtype=torch.float32,
                                device=self.device).view(k, 1)

        theta = layout.init(spec.seeds.tolist(), self.device)
        # Adam's step count is a float tensor: the fused kernel counts in it; exact to 2^24 steps
        self.tensors = {"theta": theta, "target": theta.clone(), "adam_m": torch.zeros_like(theta),
                        "adam_v": torch.zeros_like(theta), "adam_step": torch.zeros(k, device=self.device),
                        "adam_beta1_power": torch.ones(k, device=self.device),
                        "adam_beta2_power": torch.ones(k, device=self.device),
                        "diverged": torch.zeros(k, dtype=torch.bool, device=self.device)}
        self.target_period = np.asarray(spec.target_update, dtype=np.int64)
        no_target = self.target_period == 0
        groups: dict[tuple[float, float, float, float], list[int]] = {}
        for i, key in enumerate(zip(spec.learning_rate.tolist(), spec.adam_betas[:, 0].tolist(),
                                    spec.adam_betas[:, 1].tolist(), spec.adam_eps.tolist(), strict=True)):
            groups.setdefault(key, []).append(i)
        self.schedules = spec.lr_schedule
        self.base_lr = np.asarray(spec.learning_rate, dtype=np.float64)
        scheduled = any(kind != "constant" for kind, _ in self.schedules)
        average = bool((spec.eval_average > 0).any())
        if average:
            self.tensors["average"] = theta.clone()
        self.rules = Rules(layout, spec.double_dqn, spec.loss,
                           "online" if no_target.all() else "target" if not no_target.any() else "mixed",
                           tuple((key, tuple(rows)) for key, rows in groups.items()), scheduled, average)
        self.hyper = {
            "lr": column(spec.learning_rate),
            "beta1": column(spec.adam_betas[:, 0]),
            "beta2": column(spec.adam_betas[:, 1]),
            "eps": column(spec.adam_eps),
            "gamma": column(spec.gamma),
            "max_norm": column(spec.max_grad_norm).view(k),
            "loss_limit": column(spec.divergence_loss).view(k),
            "no_target": torch.as_tensor(no_target, device=self.device).view(k, 1),
        }
        if average:
            self.hyper["average_rate"] = column(spec.eval_average)
        self._averaged = torch.as_tensor(spec.eval_average > 0, device=self.device).view(k, 1)
        self.tau = column(spec.target_tau)
        self._hard_sync = bool((spec.target_tau >= 1.0).all())
        self.step_fn = step_fn

    @property
    def theta(self) -> torch.Tensor:
        """Online weights ``(K, P)``."""
        return self.tensors["theta"]

    @property
    def target(self) -> torch.Tensor:
        """Target weights ``(K, P)`` (unused by agents without a target network)."""
        return self.tensors["target"]

    @property
    def evaluated(self) -> torch.Tensor:
        """The weights ``(K, P)`` that evaluations, the test and the model file use: an agent's
        Polyak-averaged weights where its ``eval_average`` > 0, else θ itself."""
        if not self.rules.average:
            return self.theta
        return torch.where(self._averaged, self.tensors["average"], self.theta)

    def set_learning_rates(self, fraction: np.ndarray) -> None:
        """Each agent's learning rate at ``fraction`` ``(K,)`` of its budget done, by its schedule
        (:func:`learning_rate_factor`); nothing to do when no agent has one."""
        if not self.rules.scheduled:
            return
        factor = np.array([learning_rate_factor(kind, floor, f) for (kind, floor), f in zip(self.schedules, fraction,
                                                                                           strict=True)])
        self.hyper["lr"].copy_(torch.as_tensor(self.base_lr * factor, dtype=torch.float32).view(-1, 1))

    @property
    def steps(self) -> np.ndarray:
        """Adam steps taken per agent ``(K,)``."""
        return self.tensors["adam_step"].cpu().numpy().astype(np.int64)

    @property
    def diverged(self) -> np.ndarray:
        """Agents marked diverged ``(K,)`` bool."""
        return self.tensors["diverged"].cpu().numpy()

    def q_values(self, obs: torch.Tensor) -> torch.Tensor:
        """Online Q-values ``(K, B, A)`` for ``obs`` ``(K, B, obs_dim)``, without gradients."""
        with torch.no_grad():
            return self.layout.forward(self.layout.unpack(self.theta), obs)

    def learn(self, batches: dict[str, torch.Tensor], mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """G gradient steps in one call: step g trains the agents in ``mask[g]`` on batch g.

        ``batches`` hold G batches stacked in front (``obs`` ``(G, K, B, obs_dim)``, ...; with
        ``weight`` from a weighted replay); ``mask`` is ``(G, K)``. Returns the losses ``(G, K)``,
        NaN where an agent did not step, and the TD errors ``(G, K, B)`` of each step's batch
        before it (NaN for steps no agent took).
        """
        losses = np.full(mask.shape, np.nan)
        taken = mask.any(axis=1)  # steps no agent takes are left out
        if not taken.any():
            return losses, np.full(batches["reward"].shape, np.nan, np.float32)
        every = taken.all()
        if not every:
            batches, mask = {name: value[taken] for name, value in batches.items()}, mask[taken]
        with torch.no_grad():
            loss, error = self.step_fn(self.rules, self.tensors, self.hyper, batches,
                                       torch.as_tensor(mask, device=self.device))
        losses[taken] = loss.cpu().numpy()
        if every:
            return losses, error.cpu().numpy()
        errors = np.full((len(taken), *error.shape[1:]), np.nan, np.float32)
        errors[taken] = error.cpu().numpy()
        return losses, errors

    def warm_up(self, batches: dict[str, torch.Tensor]) -> None:
        """Run :meth:`learn`'s step once on copies of the state, so that a compiled step is built
        (or fails) now rather than at the first learning phase; changes nothing. ``batches`` must
        look like the real ones (shapes, dtypes and key order: the compiled graph is specialised
        to them), e.g. a sample of the still empty replay memory."""
        steps, k = batches["obs"].shape[:2]
        scratch = {name: value.clone() for name, value in self.tensors.items()}
        with torch.no_grad():
            self.step_fn(self.rules, scratch, self.hyper, batches,
                         torch.zeros(steps, k, dtype=torch.bool, device=self.device))

    def step(self, batch: dict[str, torch.Tensor], mask: np.ndarray) -> np.ndarray:
        """One gradient step (:meth:`learn` with G = 1): ``batch`` ``(K, B, ...)``, ``mask`` ``(K,)``."""
        return self.learn({name: value.unsqueeze(0) for name, value in batch.items()}, mask[None])[0][0]

    def sync_target(self, mask: np.ndarray) -> None:
        """target ← τ·θ + (1 − τ)·target for agents in ``mask`` (τ = 1: a hard copy)."""
        if not mask.any():
            return
        with torch.no_grad():
            if mask.all() and self._hard_sync:
                self.target.copy_(self.theta)
                return
            rows = torch.as_tensor(mask, device=self.device).view(-1, 1)
            blended = torch.where(self.tau >= 1.0, self.theta, torch.lerp(self.target, self.theta, self.tau))
            self.target.copy_(torch.where(rows, blended, self.target))

    def due_for_sync(self, env_steps: np.ndarray, before: np.ndarray | None = None) -> np.ndarray:
        """Agents ``(K,)`` whose env step count passed a multiple of their target period since
        ``before`` ``(K,)`` (default one step earlier: the period divides ``env_steps``)."""
        period = np.maximum(self.target_period, 1)
        before = env_steps - 1 if before is None else before
        return (self.target_period > 0) & (env_steps // period > before // period)

    def state(self) -> tuple[dict[str, torch.Tensor], dict[str, list]]:
        """Tensors and counters for a checkpoint."""
        tensors = {name: self.tensors[name] for name in (*CHECKPOINTED, "average") if name in self.tensors}
        return tensors, {"adam_steps": self.steps.tolist(), "diverged": self.diverged.tolist()}

    def load_state(self, tensors: dict[str, torch.Tensor], counters: dict[str, list]) -> None:
        """Restore what :meth:`state` returned. A checkpoint from before β1ᵗ and β2ᵗ were kept
        (an eager run, whose fused kernel never reads them) gets them from the step count."""
        with torch.no_grad():
            self.tensors["adam_step"].copy_(torch.as_tensor(counters["adam_steps"], dtype=torch.float32))
            for name in CHECKPOINTED:
                if name in tensors:
                    self.tensors[name].copy_(tensors[name])
                else:
                    beta = self.hyper["beta1" if name == "adam_beta1_power" else "beta2"].squeeze(1)
                    self.tensors[name].copy_(beta ** self.tensors["adam_step"])
            if "average" in self.tensors:
                self.tensors["average"].copy_(tensors.get("average", self.tensors["theta"]))
            self.tensors["diverged"].copy_(torch.as_tensor(counters["diverged"], dtype=torch.bool))
