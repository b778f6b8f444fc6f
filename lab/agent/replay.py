"""Prioritised replay of K-step windows with n-step value targets.

An episode of T decisions has T+1 observations and `values[T]` = the bootstrap value of the
final observation (0 after a termination, the model's value after a time-limit truncation).
The n-step target at position j (0 <= j, any j past the end included) is

    z_j = sum_{i < m} discount^i r_{j+i} + discount^m values[j+m],   m = min(n, T - j)_+,

so positions past the end are absorbing: reward 0, target values[T].
"""

from __future__ import annotations

import collections
import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from lab.agent.types import AgentError, Batch, Episode

PRIORITY_EPS = 1e-6


def n_step_returns(rewards: np.ndarray, discount: float, n: int, horizon: int):
    """Partial n-step sums, bootstrap indices and discounts for positions 0..horizon-1.

    rewards [T]; returns (ret [H], boot [H] int index into values (<= T), disc [H]).
    """
    t = len(rewards)
    j = np.arange(horizon)
    m = np.clip(t - j, 0, n)  # [H]
    ret = np.zeros(horizon, np.float64)
    for i in range(n):
        idx = np.minimum(j + i, max(t - 1, 0))
        ret += np.where(i < m, discount**i * (rewards[idx] if t else 0.0), 0.0)
    boot = np.minimum(j + m, t)
    return ret, boot, discount ** m.astype(np.float64)


def n_step_targets(
    rewards: np.ndarray, values: np.ndarray, discount: float, n: int, horizon: int | None = None
) -> np.ndarray:
    """z [H] (default H = T+1) from rewards [T] and values [T+1]."""
    horizon = len(rewards) + 1 if horizon is None else horizon
    ret, boot, disc = n_step_returns(np.asarray(rewards, np.float64), discount, n, horizon)
    return (ret + disc * np.asarray(values, np.float64)[boot]).astype(np.float32)


def importance_weights(probs: np.ndarray, total: int, beta: float) -> np.ndarray:
    """(N * P(i))^-beta normalised by the batch maximum; probs [..., B] -> [..., B]."""
    w = (total * np.asarray(probs, np.float64)) ** (-beta)
    return (w / w.max(axis=-1, keepdims=True)).astype(np.float32)


def _edge_pad(x: np.ndarray, length: int) -> np.ndarray:
    """Repeat the last row of x [L, ...] up to [length, ...]."""
    if len(x) >= length:
        return x[:length]
    return np.concatenate([x, np.repeat(x[-1:], length - len(x), axis=0)], axis=0)


@dataclasses.dataclass
class _Stored:
    episode: Episode
    actions: np.ndarray  # [T+K] padded with random actions
    rewards: np.ndarray  # [T+K]
    ret: np.ndarray  # [T+K+1] partial n-step sums
    boot: np.ndarray  # [T+K+1] bootstrap index into values
    disc: np.ndarray  # [T+K+1]
    policies: np.ndarray  # [T+K+1, A]
    legal: np.ndarray  # [T+K+1, A]
    extras: dict  # name -> [T+K+1, ...]
    priorities: np.ndarray  # [T] per window start

    def targets(self, start: int, k1: int, values: np.ndarray | None = None) -> np.ndarray:
        v = self.episode.values if values is None else values
        s = slice(start, start + k1)
        return (self.ret[s] + self.disc[s] * v[self.boot[s]]).astype(np.float32)


class ReplayBuffer:
    """Episodes in, fixed-shape prioritised `Batch`es out (no recompiles downstream).

    Windows start anywhere in [0, T), episodes shorter than K included. Capacity is in steps;
    the oldest episodes go first. Priorities are (|v - z| + eps)^alpha per window start.
    """

    def __init__(
        self,
        num_actions: int,
        unroll_steps: int,
        td_steps: int,
        discount: float,
        capacity: int = 100_000,
        alpha: float = 1.0,
        beta: float = 1.0,
        seed: int = 0,
        next_obs: bool = False,
    ):
        self.num_actions = num_actions
        self.k = unroll_steps
        self.n = td_steps
        self.next_obs = next_obs  # batches carry extras["next_obs"]: obs at t+1..t+K
        self.discount = discount
        self.capacity = capacity
        self.alpha = alpha
        self.beta = beta
        self._rng = np.random.default_rng(seed)
        self._store: collections.OrderedDict[int, _Stored] = collections.OrderedDict()
        self._next_id = 0
        self.num_steps = 0
        self._flat: tuple | None = None  # cached (ids, offsets, flat priorities)
        self._offset_of: dict[int, int] = {}

    def __len__(self) -> int:
        return self.num_steps

    @property
    def num_episodes(self) -> int:
        return len(self._store)

    def latest(self) -> Episode | None:
        """The episode added last (None while empty)."""
        return next(reversed(self._store.values())).episode if self._store else None

    def add(self, ep: Episode) -> int:
        """Store an episode; returns its id."""
        t, k, a = ep.length, self.k, self.num_actions
        if t < 1:
            raise AgentError("an episode needs at least one decision")
        if ep.values.shape != (t + 1,) or ep.policies.shape != (t, a):
            raise AgentError(
                f"episode arrays mismatch: T={t}, values {ep.values.shape}, "
                f"policies {ep.policies.shape}, expected [T+1] and [T, {a}]"
            )
        if ep.terminated:
            ep.values = ep.values.copy()
            ep.values[t] = 0.0
        pad_actions = self._rng.integers(0, a, size=k)
        ret, boot, disc = n_step_returns(
            ep.rewards.astype(np.float64), self.discount, self.n, t + k + 1
        )
        uniform = np.full((k + 1, a), 1.0 / a, np.float32)
        legal = ep.legal if ep.legal is not None else np.ones((t, a), bool)
        extras = {name: _edge_pad(np.asarray(x), t + k + 1) for name, x in ep.extras.items()}
        z = ret[:t] + disc[:t] * ep.values[boot[:t]]
        prio = (np.abs(ep.values[:t] - z) + PRIORITY_EPS) ** self.alpha
        stored = _Stored(
            episode=ep,
            actions=np.concatenate([ep.actions.astype(np.int32), pad_actions.astype(np.int32)]),
            rewards=np.concatenate([ep.rewards.astype(np.float32), np.zeros(k, np.float32)]),
            ret=ret,
            boot=boot,
            disc=disc,
            policies=np.concatenate([ep.policies.astype(np.float32), uniform]),
            legal=np.concatenate([legal.astype(bool), np.ones((k + 1, a), bool)]),
            extras=extras,
            priorities=prio.astype(np.float64),
        )
        uid = self._next_id
        self._next_id += 1
        self._store[uid] = stored
        self._flat = None
        self.num_steps += t
        while self.num_steps > self.capacity and len(self._store) > 1:
            _, old = self._store.popitem(last=False)
            self.num_steps -= old.episode.length
        return uid

    def _flat_priorities(self) -> tuple[list[int], np.ndarray, np.ndarray]:
        """(episode ids, window-start offsets [E+1], flat priorities [N]); rebuilt only after
        an add or an eviction (priority updates write into it in place)."""
        if self._flat is None:
            uids = list(self._store)
            sizes = np.array([len(self._store[u].priorities) for u in uids], np.int64)
            offsets = np.concatenate([[0], np.cumsum(sizes)])
            flat = np.concatenate([self._store[u].priorities for u in uids])
            self._offset_of = {u: int(o) for u, o in zip(uids, offsets[:-1])}
            self._flat = (uids, offsets, flat)
        return self._flat

    def sample(
        self,
        batch_size: int,
        value_fn: Callable[[Any], Any] | None = None,
        reanalyse_fraction: float = 0.0,
    ) -> Batch:
        """A prioritised batch of windows.

        value_fn: obs pytree [R*(K+1), ...] -> values [R*(K+1)] with recent params; when given,
        R*(K+1) distinct bootstrap values, R = round(reanalyse_fraction * B), are recomputed
        (reanalysis: those of the first R windows, then of the next ones, `_reanalyse`) and
        written back into the stored episodes before the batch's targets are read.
        """
        return self.sample_many(1, batch_size, value_fn, reanalyse_fraction, _squeeze=True)

    def sample_many(
        self,
        num_batches: int,
        batch_size: int,
        value_fn: Callable[[Any], Any] | None = None,
        reanalyse_fraction: float = 0.0,
        *,
        _squeeze: bool = False,
    ) -> Batch:
        """U = num_batches prioritised batches at once, leaves [U, B, ...] (index [U, B, 2]),
        for `Learner.update_many`. Every batch is drawn from the same priorities, and its
        importance weights are normalised by its own maximum. Reanalysis as in `sample`, with
        U*R*(K+1) values in one value_fn call, starting from the first R windows of each batch."""
        if not self._store:
            raise AgentError("cannot sample from an empty replay buffer")
        if num_batches < 1 or batch_size < 1:
            raise AgentError("num_batches and batch_size must be >= 1")
        uids, offsets, flat = self._flat_priorities()
        n = num_batches * batch_size
        cdf = np.cumsum(flat)
        total = cdf[-1]
        picks = np.minimum(np.searchsorted(cdf, self._rng.random(n) * total, side="right"),
                           len(flat) - 1)
        probs = flat[picks] / total
        ep_idx = np.searchsorted(offsets, picks, side="right") - 1
        starts = picks - offsets[ep_idx]
        chosen = [self._store[uids[e]] for e in ep_idx]
        k1 = self.k + 1
        n_re = round(reanalyse_fraction * batch_size) if value_fn is not None else 0
        if n_re:
            rows = (np.arange(num_batches)[:, None] * batch_size + np.arange(n_re)).ravel()
            self._reanalyse(chosen, starts, rows, value_fn)
        values = [s.targets(int(t), k1) for s, t in zip(chosen, starts)]
        lengths = np.array([s.episode.length for s in chosen])
        pos = starts[:, None] + np.arange(k1)  # [n, K+1]
        names = sorted(chosen[0].extras)
        extras = {
            name: np.stack([s.extras[name][t : t + k1] for s, t in zip(chosen, starts)])
            for name in names
        }
        if self.next_obs:
            # obs at t+1..t+K; past the episode's end its final obs (masked by state_mask)
            ahead = [np.minimum(np.arange(t + 1, t + k1), s.episode.length)
                     for s, t in zip(chosen, starts)]
            extras["next_obs"] = jax.tree_util.tree_map(
                lambda *xs: np.stack(xs),
                *[jax.tree_util.tree_map(lambda x, i=i: x[i], s.episode.obs)
                  for s, i in zip(chosen, ahead)],
            )
        weights = importance_weights(probs.reshape(num_batches, batch_size), len(flat), self.beta)
        index = np.stack([np.asarray(uids, np.int64)[ep_idx], starts], axis=1).astype(np.int64)
        batch = Batch(
            obs=jax.tree_util.tree_map(
                lambda *xs: np.stack(xs),
                *[jax.tree_util.tree_map(lambda x, t=int(t): x[t], s.episode.obs)
                  for s, t in zip(chosen, starts)],
            ),
            actions=np.stack([s.actions[t : t + self.k] for s, t in zip(chosen, starts)]),
            rewards=np.stack([s.rewards[t : t + self.k] for s, t in zip(chosen, starts)]),
            values=np.stack(values),
            policies=np.stack([s.policies[t : t + k1] for s, t in zip(chosen, starts)]),
            step_mask=(pos < lengths[:, None]).astype(np.float32),
            state_mask=(pos <= lengths[:, None]).astype(np.float32),
            legal=np.stack([s.legal[t : t + k1] for s, t in zip(chosen, starts)]),
            extras=extras,
            weights=weights.reshape(n),
            index=index,
        )
        lead = (batch_size,) if _squeeze else (num_batches, batch_size)
        return jax.tree_util.tree_map(lambda x: x.reshape(lead + x.shape[1:]), batch)

    def _reanalyse(self, chosen, starts, rows, value_fn) -> None:
        """Recompute stored bootstrap values in place, S = len(rows) x (K+1) observations at
        once (a fixed shape: no recompiles): the distinct bootstrap positions that exist (before
        the episode's end, whose final value stays) of the windows in ``rows``, then of the other
        windows in order until S are found, so no slot goes to a clipped or repeated position;
        repeats of the first fill any rest. Every window sampled after sees the fresh values."""
        k1 = self.k + 1
        slots = len(rows) * k1
        picked: dict[int, tuple[_Stored, list[int]]] = {}  # id(store) -> (store, positions)
        seen: set[tuple[int, int]] = set()
        found = 0
        rest = np.setdiff1d(np.arange(len(chosen)), rows)
        for r in np.concatenate([rows, rest]):
            s, t = chosen[r], int(starts[r])
            for i in s.boot[t : t + k1]:
                key = (id(s), int(i))
                if i >= s.episode.length or key in seen:
                    continue
                seen.add(key)
                picked.setdefault(id(s), (s, []))[1].append(int(i))
                found += 1
                if found == slots:
                    break
            if found == slots:
                break
        if not found:
            return
        groups = list(picked.values())
        obs = [jax.tree_util.tree_map(lambda x, i=np.asarray(i): x[i], s.episode.obs)
               for s, i in groups]
        stacked = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *obs)
        if found < slots:
            stacked = jax.tree_util.tree_map(
                lambda x: np.concatenate([x, np.repeat(x[:1], slots - found, axis=0)]), stacked)
        fresh = np.asarray(value_fn(stacked), np.float64).reshape(slots)
        at = 0
        for s, idx in groups:
            vals = s.episode.values.astype(np.float64)
            vals[idx] = fresh[at : at + len(idx)]
            s.episode.values = vals.astype(np.float32)
            at += len(idx)

    def update_priorities(self, index: np.ndarray, priorities: np.ndarray) -> None:
        """index [..., 2] (episode id, start) from a Batch; priorities [...] = |v - z|."""
        index = np.asarray(index).reshape(-1, 2)
        prios = (np.abs(np.asarray(priorities, np.float64).ravel()) + PRIORITY_EPS) ** self.alpha
        flat = self._flat[2] if self._flat is not None else None
        for (uid, t), p in zip(index, prios):
            s = self._store.get(int(uid))
            if s is not None:
                s.priorities[int(t)] = p
                if flat is not None:
                    flat[self._offset_of[int(uid)] + int(t)] = p
