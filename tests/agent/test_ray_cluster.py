"""Placement across nodes: a local two-node Ray cluster (`ray.cluster_utils.Cluster`, all on
loopback) runs a short `fit` end to end with one actor on each node."""

from __future__ import annotations

import functools

import gymnasium as gym
import pytest

from lab.agent import ModelConfig, MuZeroModel, SearchConfig, TrainConfig, fit
from lab.agent.actor import make_vector_env
from lab.agent.ray_acting import ActorRecipe, RayActing
from lab.agent.ray_runtime import _loopback_only

ray = pytest.importorskip("ray")
pytestmark = pytest.mark.slow
CARTPOLE = functools.partial(gym.make, "CartPole-v1")


@pytest.fixture
def two_nodes():
    from ray.cluster_utils import Cluster

    if ray.is_initialized():
        ray.shutdown()
    _loopback_only()
    cluster = Cluster(initialize_head=True,
                      head_node_args={"num_cpus": 1, "resources": {"node1": 1},
                                      "include_dashboard": False})
    cluster.add_node(num_cpus=1, resources={"node2": 1})
    ray.init(address=cluster.address, log_to_driver=False)
    try:
        yield next(n["NodeID"] for n in ray.nodes() if "node2" in n["Resources"])
    finally:
        ray.shutdown()
        cluster.shutdown()


def test_short_fit_with_an_actor_on_each_node(two_nodes):
    assert {n["NodeManagerAddress"] for n in ray.nodes()} == {"127.0.0.1"}
    assert len(ray.nodes()) == 2
    model = MuZeroModel(ModelConfig(num_actions=2, latent_dim=16, hidden_sizes=(32,)),
                        SearchConfig(num_simulations=4))
    cfg = TrainConfig(max_env_steps=300, num_envs=2, batch_size=16, warmup_env_steps=32,
                      replay_ratio=0.5,
                      eval_every=10**9, log_every=10**9, seed=1)
    recipe = ActorRecipe(model, functools.partial(make_vector_env, CARTPOLE))
    # Both actors pinned: left to SPREAD, actor 0 may take node2's only CPU first.
    acting = RayActing(recipe, 2, cfg.num_envs,
                       actor_options=lambda i: {"resources": {f"node{i + 1}": 0.5}})
    nodes = [w["node_id"] for w in acting.workers_info]
    assert nodes[1] == two_nodes and nodes[0] != two_nodes
    assert acting.info()["nodes"] == 2
    result = fit(model, CARTPOLE, cfg, acting=acting, progress=False)
    assert result.env_steps >= 300 and result.updates > 0
