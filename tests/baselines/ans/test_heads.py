"""The two goal heads: the Gaussian's point decodes to the nearest reachable cell, its log-density
and entropy are distrax's, and PPO on it moves the mean towards the advantaged goal."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lab.baselines.ans import heads
from lab.baselines.ans.network import init_params, make_network
from lab.baselines.ans.ppo import make_act

from .helpers import ppo_case, tiny


def _logit(p):
    return float(np.log(p / (1 - p)))


def test_a_point_decodes_to_its_own_cell_when_that_is_reachable():
    # G = 4: cell gi * 4 + gj holds rows [gi/4, (gi+1)/4), columns [gj/4, (gj+1)/4)
    raw = jnp.array([[_logit(0.1), _logit(0.9)], [_logit(0.6), _logit(0.3)]])
    cells = heads.decode(raw, jnp.ones((2, 16), bool), 4)
    np.testing.assert_array_equal(cells, [0 * 4 + 3, 2 * 4 + 1])


def test_an_unreachable_cell_gives_way_to_the_nearest_reachable_one():
    raw = jnp.array([[_logit(0.1), _logit(0.1)]])  # in cell 0
    mask = jnp.zeros((1, 16), bool).at[0, 1].set(True).at[0, 15].set(True)
    assert int(heads.decode(raw, mask, 4)[0]) == 1


def test_centres_follow_the_env_cell_order():
    c = heads.cell_centres(2)
    np.testing.assert_allclose(c, [[0.25, 0.25], [0.25, 0.75], [0.75, 0.25], [0.75, 0.75]])


def test_gaussian_log_prob_and_entropy_are_a_diagonal_normal():
    out = {"mean": jnp.array([[0.5, -1.0]]), "log_std": jnp.log(jnp.array([[2.0, 0.5]]))}
    raw = jnp.array([[1.5, 0.0]])
    z = (np.array([1.5, 0.0]) - np.array([0.5, -1.0])) / np.array([2.0, 0.5])
    want = -0.5 * np.sum(z ** 2) - np.log(2.0 * 0.5) - np.log(2 * np.pi)
    np.testing.assert_allclose(heads.log_prob("gaussian", out, raw), [want], rtol=1e-5)
    ent = 1 + np.log(2 * np.pi) + np.log(2.0 * 0.5)
    np.testing.assert_allclose(heads.entropy("gaussian", out, None), [ent], rtol=1e-5)


@pytest.mark.parametrize("head", heads.HEADS)
def test_act_samples_reachable_cells_and_greedy_is_the_mode(head):
    cfg = tiny(head=head)
    net = make_network(cfg)
    params = init_params(cfg, jax.random.PRNGKey(0))
    maps = jnp.asarray(np.random.default_rng(0).integers(0, 2, (64, 8, 8, 8)), jnp.uint8)
    mask = jnp.asarray(np.random.default_rng(1).random((64, 16)) < 0.3).at[:, 5].set(True)
    act = make_act(cfg, net)
    cell, raw, logp, value = act(params, maps, mask, jax.random.PRNGKey(2), False)
    assert cell.shape == (64,) and bool(jnp.all(mask[jnp.arange(64), cell]))
    assert len(set(np.asarray(cell).tolist())) > 1  # drawn, not one fixed cell
    assert raw.shape == ((64,) if head == "grid" else (64, 2))
    assert bool(jnp.all(jnp.isfinite(logp))) and value.shape == (64,)
    g1 = act(params, maps, mask, jax.random.PRNGKey(3), True)
    g2 = act(params, maps, mask, jax.random.PRNGKey(4), True)
    np.testing.assert_array_equal(g1[1], g2[1])


def test_ppo_on_the_gaussian_moves_the_mean_towards_the_advantaged_point():
    B = 16
    cfg, net, params, opt_state, update, maps, mask = ppo_case("gaussian")
    good, bad = jnp.array([1.0, -1.0]), jnp.array([-1.0, 1.0])
    action = jnp.stack([good, bad] * (B // 2))
    out, _ = net.apply(params, None, maps, mask)
    batch = {"maps": maps, "mask": mask, "action": action,
             "logp": heads.log_prob("gaussian", out, action),
             "advantage": jnp.array([1.0, -1.0] * (B // 2)), "return": jnp.zeros(B)}
    key = jax.random.PRNGKey(0)
    for _ in range(5):
        key, k = jax.random.split(key)
        params, opt_state, metrics = update(params, opt_state, batch, k)
    mean = net.apply(params, None, maps, mask)[0]["mean"]
    d_good = jnp.mean(jnp.sum(jnp.square(mean - good), -1))
    d_bad = jnp.mean(jnp.sum(jnp.square(mean - bad), -1))
    assert float(d_good) < float(d_bad) and np.isfinite(metrics["entropy"])
