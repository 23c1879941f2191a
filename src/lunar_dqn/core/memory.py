"""K replay memories (ring buffers of env steps) with n-step returns computed at sample time.

Each agent's memory stores every env step once, as plain NumPy writes into preallocated arrays
(host memory; a sampled batch goes to the learner's device in one copy per field). Transition t
(the agent's t-th env step, counted over its whole run) lives in row ``t mod R``, ``R =
capacity + n_step``: its observation, action, reward (float32), ``done`` (1 where the TD target
must not bootstrap: termination, or truncation under ``truncation: terminal``) and ``ended``
(its episode ended at this step). The observation the agent acts on next goes into row
``t + 1``, so a window that does not reach an episode end finds its bootstrap observation in the
rows; an episode's final observation (row ``t + 1`` receives the next episode's first one)
goes into a small side ring, ``final_obs``, that grows if ever too few of its slots are free.

What a memory "holds" are the *completed* transitions: those whose n-step window is complete
(n steps later, or their episode ended). The last n − 1 steps of a running episode are not
yet transitions, so a memory holds ``min(completed, capacity)`` of them, and slot u of
``[0, count)`` means the newest completed transition t with t ≡ u (mod capacity), exactly the
slot a ring of ``capacity`` completed transitions would have put it in. A sampled window from t
has horizon m ≤ n (m < n only where its episode ended): return Σ_{i<m} γⁱ r_{t+i} (summed in
float64 with Python's ``gamma ** i``, then float32), ``done`` of its last step, bootstrap
observation row ``t + m`` or the episode's final observation.

Memory per agent: 50 B a row (obs 4·obs_dim = 32, action 8, reward 4, done 1, ended 1, the
final-observation slot 4) over ``capacity + n_step`` rows, plus 40 B per slot of the side ring
(final observation and its step), a few hundred slots for a 50k memory of Lunar Lander.

An agent that steps E envs (``num_envs``) has E such rings, one per env, of ⌈capacity / E⌉
completed transitions each, so an n-step window follows one env's episode and never crosses into
another env's: ring ``k·E + e`` is env e of agent k (agent-major, so a population's rings split
and join along the agent axis as a memory of one env per agent does). A sample is uniform over
all the transitions the agent's E rings hold: slot u of ``[0, count)`` is slot u − (the rings
before it) of the first ring whose running total exceeds u. E = 1 is the single ring above.

The replay protocol (what the trainer uses; :class:`ReplayMemory` is uniform, and
:class:`lunar_dqn.core.prioritized.PrioritizedMemory` samples by priority): :meth:`~ReplayMemory.add`
one env step per ring; :meth:`~ReplayMemory.sample` G batches for counters ``(G, K)`` of the
memory's own REPLAY stream, as a :class:`Sample` (the batch, the indices it came from and their
importance weights: 1 here); :meth:`~ReplayMemory.update` takes the TD errors of those indices
back (nothing to do for a uniform memory); :meth:`~ReplayMemory.state` and
:meth:`~ReplayMemory.load_state` for checkpoints.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from lunar_dqn.core import rng

BUFFERS = ("obs", "action", "reward", "next_obs", "done")  # a sampled batch's fields, in order
HORIZON = "horizon"  # the extra field of n-step batches
ARRAYS = ("obs", "action", "reward", "done", "ended", "end_slot", "final_obs", "final_step")
FORMAT = 2  # 1: transitions stored as (obs, action, n-step return, next_obs, done, horizon)
FIRST_SLOTS = 16  # side-ring slots to start with (doubled whenever one still in use would be overwritten)


@dataclass
class Sample:
    """G batches drawn from a memory: ``batch`` holds the learner's fields ``(G, K, B, ...)`` on
    the memory's device (and ``weight`` ``(G, K, B)`` float32 where the memory weights its
    samples); ``indices`` ``(G, K, B)`` int64 are what :meth:`ReplayMemory.update` takes back;
    ``weights`` ``(G, K, B)`` float32 are the importance weights (all 1 for uniform sampling)."""

    batch: dict[str, torch.Tensor]
    indices: np.ndarray
    weights: np.ndarray


def free_step(rows: int) -> int:
    """The step a free side-ring slot records, ``-R - 1`` for a memory of R rows: older than any
    window still in the rows, so a free slot is never taken for one in use."""
    return -rows - 1


def widen_rings(parts: Sequence[dict[str, torch.Tensor]], prefix: str = "") -> list[dict[str, torch.Tensor]]:
    """Several memories' :meth:`ReplayMemory.state` tensors (names with ``prefix``) with their
    side rings padded to the widest one's slots (free slots), so that they join along the agent
    axis: each agent's samples are unchanged (rows point at their slots, which stay put)."""
    slots = max(int(p[prefix + "final_step"].shape[1]) for p in parts)
    out = []
    for p in parts:
        p = dict(p)
        final_obs, final_step = p[prefix + "final_obs"], p[prefix + "final_step"]
        k, have = final_step.shape
        if have < slots:
            free = free_step(p[prefix + "obs"].shape[1])
            pad_obs = torch.zeros(k, slots - have, final_obs.shape[2], dtype=final_obs.dtype)
            p[prefix + "final_obs"] = torch.cat([final_obs, pad_obs], dim=1)
            p[prefix + "final_step"] = torch.cat([final_step, torch.full((k, slots - have), free)], dim=1)
        out.append(p)
    return out


class ReplayMemory:
    """Ring buffers of env steps for ``num_agents`` = K agents of ``num_envs`` = E envs each:
    arrays ``(K·E, ⌈capacity / E⌉ + n_step, ...)``, an agent's E rings holding ``capacity``
    completed transitions (``memory_size``, rounded up to a multiple of E) of ``obs_dim``
    observations; sampled batches go to ``device``. ``n_step``: the return's horizon n, with each
    agent's γ in ``gammas`` ``(K,)`` (n-step returns only). ``seeds`` ``(K,)`` and ``batch_size``
    give the REPLAY stream that :meth:`sample` draws from (needed by it only)."""

    weighted = False  # whether sampled batches carry importance weights for the learner
    arrays = ARRAYS   # the names of state()'s tensors

    def __init__(self, num_agents: int, capacity: int, obs_dim: int, device: torch.device | str = "cpu",
                 n_step: int = 1, gammas: Sequence[float] | None = None, num_envs: int = 1,
                 seeds: Sequence[int] | None = None, batch_size: int | None = None):
        self.num_envs = e = num_envs
        self.capacity = capacity
        self.ring_capacity = -(-capacity // e)  # completed transitions per env's ring
        self.n_step, self.rows = n_step, self.ring_capacity + n_step
        k = num_agents * e  # rings
        self.device = torch.device(device)
        self.fields = BUFFERS + ((HORIZON,) if n_step > 1 else ())
        r = self.rows
        self.obs = np.zeros((k, r, obs_dim), np.float32)
        self.action = np.zeros((k, r), np.int64)
        self.reward = np.zeros((k, r), np.float32)
        self.done = np.zeros((k, r), np.bool_)
        self.ended = np.zeros((k, r), np.bool_)
        self.end_slot = np.zeros((k, r), np.int32)
        self._ring(FIRST_SLOTS, obs_dim)
        self.steps = np.zeros(k, np.int64)      # env steps stored per agent
        self.ep_start = np.zeros(k, np.int64)   # the step at which each agent's running episode began
        self.next_slot = np.zeros(k, np.int64)  # side-ring slot the next episode end writes
        # Python's gamma ** i, the factors today's float64 sums used: (K, n)
        gammas = [1.0] * num_agents if gammas is None else list(gammas)
        discounts = np.array([[g ** i for i in range(n_step)] for g in gammas], np.float64)
        self.discounts = np.repeat(discounts, e, axis=0)  # per ring (K·E, n)
        self._agents = np.arange(num_agents)
        self.batch_size = batch_size
        # the REPLAY stream, read in blocks of counters (the same numbers as rng.bits)
        self.stream = None if seeds is None or batch_size is None else rng.Block(
            np.asarray(seeds, np.int64), rng.REPLAY, max(64, 2**16 // batch_size), np.arange(batch_size))

    def _ring(self, slots: int, obs_dim: int) -> None:
        k = self.obs.shape[0]
        self.final_obs = np.zeros((k, slots, obs_dim), np.float32)
        self.final_step = np.full((k, slots), free_step(self.rows), np.int64)  # step of the end held there

    @property
    def count(self) -> np.ndarray:
        """Completed transitions held per agent ``(K,)``, over its E rings."""
        held = self.held
        return held if self.num_envs == 1 else held.reshape(-1, self.num_envs).sum(axis=1)

    @property
    def held(self) -> np.ndarray:
        """Completed transitions held per ring ``(K·E,)``, at most ``ring_capacity`` each."""
        return np.minimum(self.completed, self.ring_capacity)

    @property
    def completed(self) -> np.ndarray:
        """Completed transitions per ring ``(K·E,)`` since the start: all steps but the running
        episode's last n − 1."""
        return self.steps - np.minimum(self.steps - self.ep_start, self.n_step - 1)

    def add(self, agents: np.ndarray, obs: np.ndarray, action: np.ndarray, reward: np.ndarray,
            next_obs: np.ndarray, done: np.ndarray, ended: np.ndarray) -> None:
        """Store one env step for each ring in ``agents`` ``(J,)`` (no ring twice; ring k·E + e is
        env e of agent k, the agent itself when E = 1):
        ``obs``, ``next_obs`` ``(J, obs_dim)`` float32 (the observation acted on, and the one
        the step returned), ``action`` ``(J,)`` int, ``reward`` ``(J,)`` float32, ``done``
        ``(J,)`` (no bootstrap), ``ended`` ``(J,)`` bool (termination or truncation)."""
        t = self.steps[agents]
        row = t % self.rows
        self.obs[agents, row] = obs
        self.obs[agents, (t + 1) % self.rows] = next_obs
        self.action[agents, row] = action
        self.reward[agents, row] = reward
        self.done[agents, row] = done
        self.ended[agents, row] = ended
        self.steps[agents] = t + 1
        if ended.any():
            self._store_final(agents[ended], t[ended], row[ended], next_obs[ended])

    def _store_final(self, agents: np.ndarray, t: np.ndarray, row: np.ndarray, final: np.ndarray) -> None:
        slot = self.next_slot[agents]
        # a slot may be overwritten once its end is older than every row: else grow the ring
        while np.any(t - self.final_step[agents, slot] < self.rows):
            old_obs, old_step = self.final_obs, self.final_step
            self._ring(2 * old_step.shape[1], old_obs.shape[2])
            self.final_obs[:, :old_step.shape[1]], self.final_step[:, :old_step.shape[1]] = old_obs, old_step
            slot = np.where(t - old_step[agents, slot] < self.rows, old_step.shape[1], slot)
        self.final_obs[agents, slot] = final
        self.final_step[agents, slot] = t
        self.end_slot[agents, row] = slot
        self.next_slot[agents] = (slot + 1) % self.final_step.shape[1]
        self.ep_start[agents] = t + 1

    def indices(self, bits: np.ndarray) -> np.ndarray:
        """Slots ``(..., K, B)`` in ``[0, count)`` from random bits ``(..., K, B)`` uint64 (the
        REPLAY stream, :func:`lunar_dqn.core.rng.integers`'s modulo). When an agent's memory is full
        and holds exactly B transitions (the paper's "no replay": the last 32 transitions), the
        batch is those transitions, each once."""
        idx = rng.to_integers(bits, np.maximum(self.count, 1)[:, None])
        batch_size = bits.shape[-1]
        if batch_size == self.capacity and self.num_envs == 1:
            whole = self.count == self.capacity
            idx[..., whole, :] = np.arange(batch_size)
        return idx

    def sample(self, counters: np.ndarray, fraction: np.ndarray | None = None) -> Sample:
        """G batches, batch g of agent k drawn uniformly (with replacement) with the REPLAY stream's
        counter ``counters[g, k]`` ``(G, K)``; ``fraction`` ``(K,)`` of each agent's budget done is
        for memories whose sampling anneals (not this one)."""
        if self.stream is None:
            raise ValueError("this memory was built without seeds and batch_size: it has no stream to sample with")
        idx = self.indices(self.stream(counters))
        return Sample(self.gather(idx), idx, np.broadcast_to(np.float32(1.0), idx.shape))  # weights of 1, no copy

    def update(self, indices: np.ndarray, td_errors: np.ndarray, mask: np.ndarray) -> None:
        """Take back the TD errors ``(G, K, B)`` of a :meth:`sample`'s ``indices`` where ``mask``
        ``(G, K)`` says the agent stepped: a uniform memory has nothing to do with them."""

    def warm_up_sample(self, steps: int) -> dict[str, torch.Tensor]:
        """A batch ``(steps, K, batch_size, ...)`` shaped as :meth:`sample`'s (for building the
        compiled step before any transition is stored)."""
        batch = self.gather(np.zeros((steps, len(self._agents), self.batch_size), np.int64))
        if self.weighted:
            batch["weight"] = torch.ones(batch["reward"].shape, device=self.device)
        return batch

    def gather(self, idx: np.ndarray) -> dict[str, torch.Tensor]:
        """Batches for slots ``(..., K, B)``: ``obs``/``next_obs`` ``(..., K, B, obs_dim)``,
        ``action`` (int64), ``reward``, ``done`` (float32) and, with n > 1, ``horizon`` m
        (float32) ``(..., K, B)``, on this memory's device."""
        return self._gather(*self._locate(idx))

    def _gather(self, k: np.ndarray, idx: np.ndarray) -> dict[str, torch.Tensor]:
        """:meth:`gather` of slot ``idx`` of ring ``k`` (both broadcast to ``(..., K, B)``)."""
        newest = (self.completed - 1)[k]                   # (K, 1) or (..., K, B)
        t = newest - (newest - idx) % self.ring_capacity   # transition of each slot (..., K, B)
        row = t % self.rows
        if self.n_step == 1:
            ended = self.ended[k, row]
            reward, done = self.reward[k, row], self.done[k, row]
            bootstrap = np.where(ended[..., None], self.final_obs[k, self.end_slot[k, row]],
                                 self.obs[k, (t + 1) % self.rows])
        else:
            reward, done, bootstrap, horizon = self._windows(k, t)
        batch = {"obs": self.obs[k, row], "action": self.action[k, row], "reward": reward,
                 "next_obs": bootstrap, "done": done.astype(np.float32)}
        if self.n_step > 1:
            batch[HORIZON] = horizon
        return {name: torch.from_numpy(np.ascontiguousarray(batch[name])).to(self.device) for name in self.fields}

    def _locate(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The ring and the slot within it of each agent slot ``idx`` ``(..., K, B)`` in
        ``[0, count)``: with one env the agent's ring ``(K, 1)`` and ``idx`` itself."""
        agent = self._agents[:, None]
        if self.num_envs == 1:
            return agent, idx
        held = self.held.reshape(-1, self.num_envs)                          # (K, E)
        before = np.cumsum(held, axis=1) - held                               # (K, E)
        env = (idx[..., None] >= (before + held)[:, None, :]).sum(axis=-1)    # (..., K, B)
        env = np.minimum(env, self.num_envs - 1)  # an empty memory (the warm-up's sample)
        return agent * self.num_envs + env, idx - before[agent, env]

    def _windows(self, k: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """n-step windows from transitions ``t`` ``(..., K, B)``: return (float32), done,
        bootstrap observation and horizon m (float32)."""
        n = self.n_step
        rows = (t[..., None] + np.arange(n)) % self.rows                     # (..., K, B, n)
        ends = self.ended[k[..., None], rows]
        stop = ends.any(axis=-1)
        m = np.where(stop, ends.argmax(axis=-1) + 1, n)                       # (..., K, B)
        terms = self.discounts[k] * self.reward[k[..., None], rows]           # float64 (..., K, B, n)
        total = np.zeros(t.shape, np.float64)
        for i in range(n):  # in order, as a Python sum of the same terms would
            total = np.where(i < m, total + terms[..., i], total)
        last = (t + m - 1) % self.rows
        done = np.where(stop, self.done[k, last], False)
        bootstrap = np.where(stop[..., None], self.final_obs[k, self.end_slot[k, last]],
                             self.obs[k, (t + m) % self.rows])
        return total.astype(np.float32), done, bootstrap, m.astype(np.float32)

    def state(self) -> tuple[dict[str, torch.Tensor], dict[str, object]]:
        """Tensors (named as :attr:`arrays`) and counters for a checkpoint."""
        return ({name: torch.from_numpy(getattr(self, name)) for name in ARRAYS},
                {"format": FORMAT, "steps": self.steps.tolist(), "ep_start": self.ep_start.tolist(),
                 "next_slot": self.next_slot.tolist()})

    def load_state(self, tensors: dict[str, torch.Tensor], counters: dict[str, object]) -> None:
        """Restore what :meth:`state` returned."""
        self._ring(tensors["final_step"].shape[1], self.obs.shape[2])
        for name in ARRAYS:
            getattr(self, name)[...] = tensors[name].numpy()
        self.steps = np.asarray(counters["steps"], np.int64)
        self.ep_start = np.asarray(counters["ep_start"], np.int64)
        self.next_slot = np.asarray(counters["next_slot"], np.int64)
