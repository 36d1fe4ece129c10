"""Experiment (dropped idea): ContinuingSAC's update split over two threads, against torch's own
two threads.

    python benchmarks/two_thread_update.py [--env ContinuingReacher-noreset] [--updates 100]

With two cores there are two ways to use them for one gradient step:

- **intra-op** (what SB3 and ContinuingSAC do with ``torch.set_num_threads(2)``): every
  operation is spread over both threads, one operation after the other;
- **inter-op** (this experiment): the independent parts of the step run side by side, each
  single-threaded, on the calling thread and one worker thread::

      calling thread                             worker thread
      a ~ π(·|s), log π, temperature step        y = r − R̄ + γ·(min_j Q̄_j(s′, a′) − α·log π(a′|s′))
      Q_1(s, a), Q_2(s, a)
      ── wait for y ───────────────────────────────────────────────────────────────────
      ½·MSE(Q_1, y) backward                     ½·MSE(Q_2, y) backward
      critic Adam, actor loss, actor backward, actor Adam, Polyak

The two-thread step computes the same update (the script checks the parameters against the
serial step after the timing: identical up to float rounding) and keeps SB3's random draws
in order (the noise of ``a ~ π(·|s)`` is drawn first, then the worker's ``π(·|s′)`` draws).
It prints the wall-clock milliseconds per update of: the serial step with one torch thread,
the serial step with two, and the two-thread step. The result on the development machine is
in ``benchmarks.md`` ("What was tried and dropped"): the two-thread step is slower than
torch's own two threads, so it is not part of ContinuingSAC.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import torch as th
import torch.nn.functional as F
from _common import build, parse_task_args, positive_int, task_parser
from stable_baselines3.common.distributions import sum_independent_dims
from torch.distributions import Normal

from sb3_continuing import ContinuingSAC
from sb3_continuing.sac.fast_update import critic_only_parameters, frozen_parameters


class Worker:
    """One thread that runs submitted functions in order, single-threaded torch ops."""

    def __init__(self) -> None:
        self.jobs: queue.SimpleQueue[tuple[Callable[..., Any], tuple, queue.SimpleQueue]] = (
            queue.SimpleQueue()
        )
        threads = th.get_num_threads()
        started: queue.SimpleQueue[bool] = queue.SimpleQueue()
        threading.Thread(target=self._loop, args=(started,), daemon=True).start()
        started.get()
        th.set_num_threads(threads)  # the worker's set_num_threads(1) changed the default

    def _loop(self, started: queue.SimpleQueue[bool]) -> None:
        th.set_num_threads(1)
        started.put(True)
        while True:
            fn, args, out = self.jobs.get()
            try:
                out.put((fn(*args), None))
            except BaseException as error:
                out.put((None, error))

    def submit(self, fn: Callable[..., Any], *args: Any) -> queue.SimpleQueue:
        out: queue.SimpleQueue = queue.SimpleQueue()
        self.jobs.put((fn, args, out))
        return out


def result(out: queue.SimpleQueue) -> Any:
    value, error = out.get()
    if error is not None:
        raise error
    return value


def sample_with_noise(actor: Any, obs: th.Tensor, noise: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """SB3's ``actor.action_log_prob(obs)`` with the Gaussian noise given (same operations)."""
    mean_actions, log_std, _ = actor.get_action_dist_params(obs)
    normal = Normal(mean_actions, th.ones_like(mean_actions) * log_std.exp())
    gaussian = normal.loc + noise * normal.scale
    actions = th.tanh(gaussian)
    log_prob = sum_independent_dims(normal.log_prob(gaussian))
    log_prob -= th.sum(th.log(1 - actions**2 + actor.action_dist.epsilon), dim=1)
    return actions, log_prob


def _no_grad(fn: Callable[..., th.Tensor], *args: Any) -> th.Tensor:
    with th.no_grad():  # grad mode is per thread
        return fn(*args)


def _backward(loss: th.Tensor) -> None:
    loss.backward()


def two_thread_step(model: ContinuingSAC, batch: Any, worker: Worker) -> None:
    """One gradient step of ``model`` (plain ContinuingSAC settings) on two threads."""
    actor, critic = model.actor, model.critic
    threads = th.get_num_threads()
    th.set_num_threads(1)
    try:
        first = next(actor.parameters())
        noise = th.empty(batch.actions.shape, dtype=first.dtype, device=first.device).normal_()
        assert model.log_ent_coef is not None
        ent_coef_before = th.exp(model.log_ent_coef.detach())
        target_out = worker.submit(_no_grad, model._critic_target, batch, ent_coef_before)
        actions_pi, log_prob = sample_with_noise(actor, batch.observations, noise)
        log_prob = log_prob.reshape(-1, 1)
        ent_coef = model._entropy_coef_step(log_prob)
        with th.no_grad():
            features = critic.extract_features(batch.observations, critic.features_extractor)
        q_input = th.cat([features, batch.actions], dim=1)
        q_values = [q_net(q_input) for q_net in critic.q_networks]
        target = result(target_out)
        losses = [0.5 * F.mse_loss(q, target) for q in q_values]  # ×0.5 is exact
        critic.optimizer.zero_grad()
        backward_out = worker.submit(_backward, losses[1])
        losses[0].backward()
        result(backward_out)
        critic.optimizer.step()
        with frozen_parameters(critic_only_parameters(critic, actor.optimizer)):
            actor_loss = model._actor_loss(batch, actions_pi, log_prob, ent_coef)
        actor.optimizer.zero_grad()
        actor_loss.backward()
        actor.optimizer.step()
        model._update_targets()
    finally:
        th.set_num_threads(threads)


def serial_step(model: ContinuingSAC, batch: Any) -> None:
    """``ContinuingSAC.train``'s gradient step on ``batch`` (the same hooks, one thread)."""
    actions_pi, log_prob = model.actor.action_log_prob(batch.observations)
    log_prob = log_prob.reshape(-1, 1)
    ent_coef = model._entropy_coef_step(log_prob)
    with th.no_grad():
        target = model._critic_target(batch, ent_coef)
    current = model.critic(batch.observations, batch.actions)
    critic_loss = model._critic_loss(current, target)
    model.critic.optimizer.zero_grad()
    critic_loss.backward()
    model.critic.optimizer.step()
    with frozen_parameters(critic_only_parameters(model.critic, model.actor.optimizer)):
        actor_loss = model._actor_loss(batch, actions_pi, log_prob, ent_coef)
    model.actor.optimizer.zero_grad()
    actor_loss.backward()
    model.actor.optimizer.step()
    model._update_targets()


def ms_per_update(step: Callable[[], None], updates: int) -> tuple[float, float]:
    """Wall-clock and process-CPU milliseconds per call of ``step``."""
    for _ in range(5):
        step()
    start, start_cpu = time.perf_counter(), time.process_time()
    for _ in range(updates):
        step()
    wall, cpu = time.perf_counter() - start, time.process_time() - start_cpu
    return 1e3 * wall / updates, 1e3 * cpu / updates


def same_update(env_id: str, worker: Worker) -> float:
    """Largest parameter difference after one serial and one two-thread step from one state."""
    model, twin = build(env_id, warm=True), build(env_id, warm=True)  # same seed: the same state
    batch = model.replay_buffer.sample(256)  # type: ignore[union-attr]
    rng = th.get_rng_state()
    serial_step(model, batch)
    th.set_rng_state(rng)
    two_thread_step(twin, batch, worker)
    a, b = model.policy.state_dict(), twin.policy.state_dict()
    return max(float((a[k] - b[k]).abs().max()) for k in a)


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = task_parser(__doc__, threads=False)  # it sets the threads of each run itself
    parser.add_argument("--updates", type=positive_int, default=100)
    parser.add_argument("--repeats", type=positive_int, default=3)
    args = parse_task_args(parser, argv)
    model = build(args.env, warm=True)
    batch = model.replay_buffer.sample(256)  # type: ignore[union-attr]
    worker = Worker()
    runs: dict[str, list[tuple[float, float]]] = {"serial, 1 thread": [], "serial, 2 threads": []}
    runs["two-thread step (1 + 1)"] = []
    for _ in range(args.repeats):  # in turns, so that drifts hit all three alike
        th.set_num_threads(1)
        runs["serial, 1 thread"].append(
            ms_per_update(lambda: serial_step(model, batch), args.updates)
        )
        th.set_num_threads(2)
        runs["serial, 2 threads"].append(
            ms_per_update(lambda: serial_step(model, batch), args.updates)
        )
        th.set_num_threads(1)
        runs["two-thread step (1 + 1)"].append(
            ms_per_update(lambda: two_thread_step(model, batch, worker), args.updates)
        )
    th.set_num_threads(1)
    diff = same_update(args.env, worker)
    medians = {k: float(np.median([wall for wall, _ in v])) for k, v in runs.items()}
    cpu = {k: float(np.median([c for _, c in v])) for k, v in runs.items()}
    print(f"env={args.env} torch={th.__version__} cores={os.cpu_count()} updates={args.updates}")
    print("| update | ms per update (wall, median of turns) | turns | CPU ms per update |")
    print("| --- | ---: | --- | ---: |")
    for name, values in runs.items():
        turns = ", ".join(f"{wall:.2f}" for wall, _ in values)
        print(f"| {name} | {medians[name]:.2f} | {turns} | {cpu[name]:.2f} |")
    print(f"max_parameter_difference={diff:.3g}")
    return medians


if __name__ == "__main__":
    main()
