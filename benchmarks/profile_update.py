"""Where one SAC update spends its time: SB3's way against ContinuingSAC's fast path.

    python benchmarks/profile_update.py [--env ContinuingHumanoid-noreset] [--updates 100]
        [--threads 1] [--device cpu]

Runs the steps of ``ContinuingSAC.train()`` one by one (the model's own hooks, in the same
order), times each part, and prints the median milliseconds per part of one update for the
plain path (SB3's: single-tensor Adam, the actor loss back-propagated into the critics too,
a Polyak loop, SB3's float64 replay buffer) and the fast path (``fast_update=True`` and
:class:`~sb3_continuing.common.buffers.CompactReplayBuffer`), alternating the two. The clock is the
process's CPU time by default (``--clock cpu``), so that other processes on a shared machine
do not count; with ``--device cuda`` use ``--clock wall``.
"""

from __future__ import annotations

import os
import time
from collections import defaultdict
from contextlib import nullcontext

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import torch as th
from _common import build, parse_task_args, positive_int, task_parser
from stable_baselines3.common.utils import polyak_update

from sb3_continuing import ContinuingSAC
from sb3_continuing.sac.fast_update import (
    critic_only_parameters,
    frozen_parameters,
    polyak_update_foreach,
    set_fused_adam,
)

PARTS = (
    "sample",
    "actor(s)",
    "temperature",
    "target (actor(s'), Q-targets)",
    "critic forward",
    "critic backward",
    "critic Adam",
    "actor loss forward",
    "actor backward",
    "actor Adam",
    "Polyak",
)


def _sync(device: th.device) -> None:
    if device.type == "cuda":
        th.cuda.synchronize()


def _now() -> float:
    # CPU time of this process: other processes on a shared machine do not count
    return time.process_time() if CLOCK == "cpu" else time.perf_counter()


CLOCK = "cpu"


def one_update(model: ContinuingSAC, fast: bool, times: dict[str, list[float]]) -> None:
    """One gradient step of ``ContinuingSAC.train`` with a clock between its parts."""
    device = model.device
    clock = [_now()]

    def lap(part: str) -> None:
        _sync(device)
        now = _now()
        times[part].append(1e3 * (now - clock[0]))
        clock[0] = now

    set_fused_adam([model.actor.optimizer, model.critic.optimizer, model.ent_coef_optimizer], fast)
    batch = model.replay_buffer.sample(model.batch_size)  # type: ignore[union-attr]
    batch = model._process_batch(batch)
    lap("sample")
    actions_pi, log_prob = model._action_log_prob(batch.observations)
    log_prob = log_prob.reshape(-1, 1)
    lap("actor(s)")
    ent_coef = model._entropy_coef_step(log_prob)
    lap("temperature")
    with th.no_grad():
        target = model._critic_target(batch, ent_coef)
    lap("target (actor(s'), Q-targets)")
    current = model._q_values(model.critic, batch.observations, batch.actions)
    critic_loss = model._critic_loss(current, target)
    lap("critic forward")
    model.critic.optimizer.zero_grad()
    critic_loss.backward()
    lap("critic backward")
    model.critic.optimizer.step()
    lap("critic Adam")
    model._after_critic_step(batch, current, target)
    frozen = critic_only_parameters(model.critic, model.actor.optimizer)
    with frozen_parameters(frozen) if fast else nullcontext():
        actor_loss = model._actor_loss(batch, actions_pi, log_prob, ent_coef)
    lap("actor loss forward")
    model.actor.optimizer.zero_grad()
    actor_loss.backward()
    lap("actor backward")
    model.actor.optimizer.step()
    lap("actor Adam")
    update = polyak_update_foreach if fast else polyak_update
    update(model.critic.parameters(), model.critic_target.parameters(), model.tau)
    lap("Polyak")


def main(argv: list[str] | None = None) -> dict[str, dict[str, float]]:
    parser = task_parser(__doc__, env="ContinuingHumanoid-noreset", threads_default=1)
    parser.add_argument("--updates", type=positive_int, default=100)
    parser.add_argument("--device", default="cpu")
    parser.add_argument(
        "--clock", default="cpu", choices=["cpu", "wall"], help="process CPU time or wall time"
    )
    args = parse_task_args(parser, argv)
    global CLOCK
    CLOCK = args.clock
    models = {
        "plain (SB3)": build(args.env, False, args.device),
        "fast": build(args.env, True, args.device),
    }
    times: dict[str, dict[str, list[float]]] = {k: defaultdict(list) for k in models}
    for _ in range(5):  # warm-up
        for name, model in models.items():
            one_update(model, name == "fast", defaultdict(list))
    for _ in range(args.updates):  # A B A B
        for name, model in models.items():
            one_update(model, name == "fast", times[name])
    medians = {name: {p: float(np.median(t[p])) for p in PARTS} for name, t in times.items()}
    names = list(models)
    print(
        f"env={args.env} device={args.device} threads={args.threads} torch={th.__version__} "
        f"clock={args.clock} updates={args.updates}"
    )
    print(f"{'part':32s} " + " ".join(f"{n:>12s}" for n in names) + "   ms, median")
    for p in PARTS:
        print(f"{p:32s} " + " ".join(f"{medians[n][p]:12.3f}" for n in names))
    totals = {n: sum(medians[n].values()) for n in names}
    print(f"{'total':32s} " + " ".join(f"{totals[n]:12.3f}" for n in names))
    return medians


if __name__ == "__main__":
    main()
