"""What the benchmark scripts share: the timed model and the checks of their arguments.

The scripts run as ``python benchmarks/NAME.py``, so this folder is on ``sys.path`` and they
import this module as ``_common``.
"""

from __future__ import annotations

import argparse

from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.logger import configure

from sb3_continuing import ContinuingSAC, make_env
from wrappers.registry import task_names


def positive_int(text: str) -> int:
    """``argparse`` type: an int above 0 (``--updates 0`` is refused with a one-line error)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def check_tasks(parser: argparse.ArgumentParser, names: list[str]) -> None:
    """Stop with ``parser.error`` (exit 2, one line) on a name ``make_env`` does not know."""
    valid = task_names()
    for name in names:
        if name not in valid:
            parser.error(f"unknown task {name!r}; `python -m wrappers.list` prints the valid names")


def build(
    env_id: str, fast: bool = True, device: str = "cpu", seed: int = 0, warm: bool = False
) -> ContinuingSAC:
    """ContinuingSAC with the benchmarks' settings (256×256, batch 256) and 600 collected
    transitions to sample from; no learning during collection.

    :param fast: ``fast_update`` and the compact buffer (``False``: SB3's update and buffer).
    :param warm: one gradient step already taken (optimizer state, fused Adam switched on).
    """
    model = ContinuingSAC(
        "MlpPolicy",
        make_env(env_id),
        learning_starts=10**9,
        buffer_size=10_000,
        batch_size=256,
        policy_kwargs=dict(net_arch=[256, 256]),
        replay_buffer_class=None if fast else ReplayBuffer,
        fast_update=fast,
        device=device,
        seed=seed,
    )
    model.learn(600)  # random actions: something to sample
    model.set_logger(configure(None, []))
    if warm:
        model.train(1, 256)
    return model
