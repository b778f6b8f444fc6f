"""`MuZeroModel`: representation / prediction / dynamics (+ extra heads) and mctx planning."""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable, Mapping, NamedTuple

import haiku as hk
import jax
import jax.numpy as jnp
import mctx

from lab.agent import networks, support
from lab.agent.search import run_search
from lab.agent.types import (
    AgentError,
    Batch,
    ModelConfig,
    Params,
    PlanOutput,
    SearchConfig,
    Unrolled,
)
from lab.jit_init import jit_init

Factory = Callable[[], Callable[..., Any]]
"""A zero-argument callable returning a haiku module (or closure over modules). It is called
once inside the model's transform, so its parameters are shared by every call."""


class Inference(NamedTuple):
    """hidden [B, ...] (scaled), policy_logits [B, A], value [B], value_logits [B, V],
    reward [B] (0 for initial inference), reward_logits [B, R] or None."""

    hidden: Any
    policy_logits: Any
    value: Any
    value_logits: Any
    reward: Any
    reward_logits: Any


def _merge(leading: int, x: jax.Array) -> jax.Array:
    return jnp.reshape(x, (-1,) + x.shape[leading:])


class MuZeroModel:
    """A MuZero model whose three networks and extra heads are pluggable haiku factories.

    Args:
      config: sizes, backbone and supports.
      search: default search settings for `plan`.
      representation / prediction / dynamics: factories overriding the backbone's modules
        (signatures in `lab.agent.networks`).
      heads: name -> factory of a module applied to hidden states [B, ...] (e.g. a SLAM
        decoder); used by custom losses through `unroll(...).extras` or `apply_head`.
      scale_hidden: applied to every hidden state the representation and dynamics return
        (default: MuZero's per-sample min-max scaling to [0, 1]); a model whose hidden state
        holds parts on a fixed scale (NTS's map memory) scales only the rest.
    """

    def __init__(
        self,
        config: ModelConfig,
        search: SearchConfig = SearchConfig(),
        representation: Factory | None = None,
        prediction: Factory | None = None,
        dynamics: Factory | None = None,
        heads: Mapping[str, Factory] | None = None,
        scale_hidden: Callable[[jax.Array], jax.Array] = networks.min_max_scale,
    ):
        self.config = config
        self.search = search
        self.head_names = tuple(sorted(heads or {}))
        self.scale_hidden = scale_hidden
        factories = dict(heads or {})

        def forward():
            rep, pred, dyn = networks.default_networks(config)
            rep = representation() if representation else rep
            pred = prediction() if prediction else pred
            dyn = dynamics() if dynamics else dyn
            head_mods = {}
            for name in self.head_names:
                with hk.name_scope(f"head_{name}"):
                    head_mods[name] = factories[name]()

            def represent(obs):
                return scale_hidden(rep(obs))

            def predict(h):
                return pred(h)

            def dynamic(h, action):
                nxt, reward_logits = dyn(h, action)
                return scale_hidden(nxt), reward_logits

            def head(h):
                return {name: m(h) for name, m in head_mods.items()}

            def init(obs):
                h = represent(obs)
                predict(h)
                nxt, _ = dynamic(h, jnp.zeros((h.shape[0],), jnp.int32))
                head(nxt)

            return init, (represent, predict, dynamic, head)

        self._net = hk.without_apply_rng(hk.multi_transform(forward))
        self._init = jit_init(self._net.init)
        self._plan_cache: dict[SearchConfig, Callable] = {}
        self.value = jax.jit(self._value)

    # --- raw networks ------------------------------------------------------------------------

    def init(self, rng: jax.Array, obs: Any) -> Params:
        """Parameters from an example observation pytree with a batch axis (`lab.jit_init`:
        haiku's values, compiled in one program at XLA's level 1)."""
        return self._init(rng, obs)

    def represent(self, params: Params, obs: Any) -> jax.Array:
        return self._net.apply[0](params, obs)

    def predict(self, params: Params, hidden: jax.Array) -> tuple[jax.Array, jax.Array]:
        return self._net.apply[1](params, hidden)

    def dynamics(self, params: Params, hidden: jax.Array, action: jax.Array):
        return self._net.apply[2](params, hidden, action)

    def apply_heads(self, params: Params, hidden: jax.Array) -> dict:
        """All extra heads on hidden [B, ...] -> dict name -> [B, ...]."""
        return self._net.apply[3](params, hidden)

    def apply_head(self, params: Params, name: str, hidden: jax.Array) -> Any:
        if name not in self.head_names:
            raise AgentError(f"no extra head {name!r}; heads: {list(self.head_names)}")
        return self.apply_heads(params, hidden)[name]

    # --- inference ---------------------------------------------------------------------------

    def initial_inference(self, params: Params, obs: Any) -> Inference:
        h = self.represent(params, obs)
        policy_logits, value_logits = self.predict(params, h)
        value = self.to_scalar(value_logits, self.config.value_support)
        return Inference(h, policy_logits, value, value_logits, jnp.zeros_like(value), None)

    def recurrent_inference(
        self, params: Params, hidden: jax.Array, action: jax.Array
    ) -> Inference:
        nxt, reward_logits = self.dynamics(params, hidden, action)
        # Predict from the NEW hidden state (muax issue #10 read the parent's).
        policy_logits, value_logits = self.predict(params, nxt)
        cfg = self.config
        return Inference(
            nxt,
            policy_logits,
            self.to_scalar(value_logits, cfg.value_support),
            value_logits,
            self.to_scalar(reward_logits, cfg.reward_support),
            reward_logits,
        )

    def to_scalar(self, logits: jax.Array, support_size: int) -> jax.Array:
        """Support logits [..., 2S+1] -> raw scalars [...] under the config's transform."""
        cfg = self.config
        return support.logits_to_scalar(logits, support_size, cfg.value_transform, cfg.bound())

    def to_support(self, x: jax.Array, support_size: int) -> jax.Array:
        """Raw scalars [...] -> two-hot targets [..., 2S+1] under the config's transform."""
        cfg = self.config
        return support.scalar_to_support(x, support_size, cfg.value_transform, cfg.bound())

    def adapt_support(self, reward_scale: float) -> float:
        """Fix an auto (None) symlog bound from the task's reward scale; returns the bound.

        Replaces `config` and drops every compiled search, so call it before training (fit
        does). A set bound, or the h transform, is left as it is."""
        cfg = self.config
        if cfg.auto_support:
            self.config = dataclasses.replace(cfg, support_bound=cfg.bound(reward_scale))
            self._plan_cache.clear()
            self.value = jax.jit(self._value)
        return self.config.bound()

    def _value(self, params: Params, obs: Any) -> jax.Array:
        return self.initial_inference(params, obs).value  # [B]

    def root_fn(self, params: Params, obs: Any) -> mctx.RootFnOutput:
        out = self.initial_inference(params, obs)
        return mctx.RootFnOutput(
            prior_logits=out.policy_logits, value=out.value, embedding=out.hidden
        )

    def recurrent_fn(self, params: Params, rng: jax.Array, action: jax.Array, embedding: Any):
        del rng
        out = self.recurrent_inference(params, embedding, action)
        discount = jnp.full_like(out.value, self.config.discount)
        return mctx.RecurrentFnOutput(
            reward=out.reward, discount=discount, prior_logits=out.policy_logits, value=out.value
        ), out.hidden

    # --- planning ----------------------------------------------------------------------------

    def plan(
        self,
        params: Params,
        rng: jax.Array,
        obs: Any,
        invalid_actions: Any = None,
        *,
        temperature: float = 1.0,
        dirichlet_fraction: float | None = None,
        search: SearchConfig | None = None,
        prior_bias: Any = None,
    ) -> PlanOutput:
        """Search from a batch of observations (jitted; one compile per SearchConfig and shape).

        invalid_actions: [B, A] bool, True = not allowed (masks the root).
        prior_bias: [B, A] float added to the root's prior logits (an acting heuristic's
          knowledge; the tree below the root keeps the model's own priors).
        temperature: muzero: visit-count sampling temperature (0 = most visited);
          gumbel: scale of the Gumbel noise (0 = greedy).
        dirichlet_fraction: root noise share (muzero); None = the search config's; 0 to evaluate.
        """
        search = search or self.search
        fn = self._plan_cache.get(search)
        if fn is None:
            fn = jax.jit(functools.partial(self._plan, search=search))
            self._plan_cache[search] = fn
        if dirichlet_fraction is None:
            dirichlet_fraction = search.dirichlet_fraction
        if invalid_actions is not None:
            invalid_actions = jnp.asarray(invalid_actions, bool)
        if prior_bias is not None:
            prior_bias = jnp.asarray(prior_bias, jnp.float32)
        return fn(
            params,
            rng,
            obs,
            invalid_actions,
            jnp.float32(temperature),
            jnp.float32(dirichlet_fraction),
            prior_bias,
        )

    def _plan(
        self,
        params,
        rng,
        obs,
        invalid_actions,
        temperature,
        dirichlet_fraction,
        prior_bias=None,
        *,
        search: SearchConfig,
    ) -> PlanOutput:
        root = self.root_fn(params, obs)
        if prior_bias is not None:
            root = root.replace(prior_logits=root.prior_logits + prior_bias)
        return run_search(
            params,
            rng,
            root,
            self.recurrent_fn,
            search,
            invalid_actions,
            temperature,
            dirichlet_fraction,
        )

    # --- training ----------------------------------------------------------------------------

    def unroll(self, params: Params, batch: Batch, heads: bool = True) -> Unrolled:
        """Unroll K steps along batch.actions; gradients entering dynamics are halved.

        heads=False leaves ``extras`` empty: a loss that decodes only some of the K+1 hidden
        states applies `apply_heads` to those itself.
        """
        h = self.represent(params, batch.obs)
        hidden, policies, values, rewards = [h], [], [], []
        p, v = self.predict(params, h)
        policies.append(p)
        values.append(v)
        for k in range(batch.actions.shape[1]):
            h, r = self.dynamics(params, h, batch.actions[:, k])
            p, v = self.predict(params, h)
            hidden.append(h)
            policies.append(p)
            values.append(v)
            rewards.append(r)
            h = scale_gradient(h, 0.5)
        hidden = jnp.stack(hidden, axis=1)  # [B, K+1, ...]
        extras = {}
        if self.head_names and heads:
            b, k1 = hidden.shape[:2]
            outs = self.apply_heads(params, _merge(2, hidden))
            extras = jax.tree_util.tree_map(lambda x: jnp.reshape(x, (b, k1) + x.shape[1:]), outs)
        return Unrolled(
            hidden, jnp.stack(policies, 1), jnp.stack(values, 1), jnp.stack(rewards, 1), extras
        )


def scale_gradient(x: jax.Array, scale: float) -> jax.Array:
    """Identity forward; multiplies the gradient by `scale` backward."""
    return x * scale + jax.lax.stop_gradient(x) * (1.0 - scale)
