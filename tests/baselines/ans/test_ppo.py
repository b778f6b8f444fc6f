"""GAE against a hand-computed case; PPO updates move the policy and the value the right way."""

import jax
import jax.numpy as jnp
import numpy as np

from lab.baselines.ans.heads import entropy
from lab.baselines.ans.ppo import advantages

from .helpers import ppo_case


def test_gae_by_hand():
    # one env, 3 decisions, the episode ends at the last (discount 0 there), lambda 0.8:
    # d2 = 2 - 1.5 = 0.5;              A2 = 0.5
    # d1 = 0 + 0.9 * 1.5 - 1 = 0.35;   A1 = 0.35 + 0.9 * 0.8 * 0.5 = 0.71
    # d0 = 1 + 0.9 * 1 - 0.5 = 1.4;    A0 = 1.4 + 0.9 * 0.8 * 0.71 = 1.9112
    r = jnp.array([[1.0], [0.0], [2.0]])
    d = jnp.array([[0.9], [0.9], [0.0]])
    v = jnp.array([[0.5], [1.0], [1.5], [9.0]])
    # a second env: everything doubled (GAE is linear in rewards and values together)
    adv, ret = advantages(jnp.concatenate([r, 2 * r], 1), jnp.concatenate([d, d], 1),
                          jnp.concatenate([v, 2 * v], 1), 0.8)
    np.testing.assert_allclose(adv[:, 0], [1.9112, 0.71, 0.5], rtol=1e-5)
    np.testing.assert_allclose(adv[:, 1], [3.8224, 1.42, 1.0], rtol=1e-5)
    np.testing.assert_allclose(ret[:, 0], [2.4112, 1.71, 2.0], rtol=1e-5)


def test_updates_follow_the_advantage_and_the_return():
    B = 16
    cfg, net, params, opt_state, update, maps, mask = ppo_case()
    action = jnp.array([3, 7] * (B // 2), jnp.int32)  # 3 is advantaged, 7 is not
    adv = jnp.array([1.0, -1.0] * (B // 2))
    returns = jnp.full((B,), 0.8)

    def probs(p):
        out, value = net.apply(p, None, maps, mask)
        return jax.nn.softmax(out["logits"])[:, [3, 7]].mean(0), value

    (p3, p7), v0 = probs(params)
    logp = jnp.log(jax.nn.softmax(net.apply(params, None, maps, mask)[0]["logits"]))
    old = jnp.take_along_axis(logp, action[:, None], 1)[:, 0]
    batch = {"maps": maps, "mask": mask, "action": action, "logp": old, "advantage": adv,
             "return": returns}
    key = jax.random.PRNGKey(0)
    for _ in range(5):
        key, k = jax.random.split(key)
        params, opt_state, metrics = update(params, opt_state, batch, k)
    (q3, q7), v1 = probs(params)
    assert q3 > p3 and q7 < p7
    assert float(jnp.mean(jnp.abs(v1 - 0.8))) < float(jnp.mean(jnp.abs(v0 - 0.8)))
    assert set(metrics) >= {"loss", "policy_loss", "value_loss", "entropy", "approx_kl",
                            "clip_frac", "grad_norm"}


def test_entropy_counts_legal_actions_only():
    logits = jnp.array([[0.0, 0.0, -1e9, -1e9]])
    mask = jnp.array([[True, True, False, False]])
    np.testing.assert_allclose(entropy("grid", {"logits": logits}, mask), [np.log(2)],
                               rtol=1e-5)
