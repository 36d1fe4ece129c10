"""Populations on a GPU: buffers, networks and updates stay on the device (marked ``gpu``).

Every test here is skipped, with the reason, where ``torch.cuda.is_available()`` is False; run
them on a GPU machine with ``pytest -m gpu tests/population/test_population_gpu.py``.
"""

from __future__ import annotations

import pytest
import torch as th
from benchmark_scripts import load_benchmark

from sb3_continuing import ContinuingSACPopulation

pytestmark = [
    pytest.mark.gpu,
    pytest.mark.skipif(
        not th.cuda.is_available(), reason="no CUDA device (torch.cuda.is_available() is False)"
    ),
]
ENV = "ContinuingReacher-noreset"
SMALL = dict(learning_starts=50, batch_size=32, buffer_size=500, policy_kwargs=dict(net_arch=[32]))


def test_population_keeps_its_buffer_networks_and_update_on_the_gpu() -> None:
    population = ContinuingSACPopulation(
        "MlpPolicy",
        ENV,
        seeds=[0, 1, 2],
        per_agent=dict(reward_action_penalty=[0.0, 1e-3, 1e-2]),
        device="cuda",
        **SMALL,
    )
    population.learn(120)
    buffer = population.replay_buffer
    for t in (buffer.observations, buffer.next_observations, buffer.actions, buffer.rewards):
        assert t.device.type == "cuda"
    assert all(p.device.type == "cuda" for p in population.stacked.actor_params)
    assert all(p.device.type == "cuda" for p in population.stacked.critic_params)
    assert population.stacked.log_ent_coef.device.type == "cuda"
    stats = population._last_stats
    assert stats
    assert all(v.device.type == "cuda" for v in stats.values())
    agent = population.agent(2)
    assert agent.num_timesteps == 120
    assert next(agent.policy.parameters()).device.type == "cuda"
    assert agent.reward_action_penalty == 1e-2


def test_a_population_of_one_on_the_gpu_learns_finite_values() -> None:
    population = ContinuingSACPopulation("MlpPolicy", ENV, seeds=[0], device="cuda", **SMALL)
    population.learn(200)
    assert all(th.isfinite(p).all() for p in population.stacked.actor_params)
    assert population.online_average_rewards()[0] == population.agents[0].online_average_reward


def test_population_benchmark_runs_on_the_gpu(capsys: pytest.CaptureFixture) -> None:
    module = load_benchmark("population")
    argv = ["--agents", "1", "8", "--steps", "2", "--sb3-steps", "2", "--warmup", "1"]
    module.main([*argv, "--learning-starts", "5", "--threads", "1", "--device", "cuda"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert f"cuda: {th.cuda.get_device_name()}" in lines[0]
    assert lines[-1].startswith("aggregate_speedup=")
