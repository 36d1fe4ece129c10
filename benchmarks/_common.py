"""What the benchmark scripts share: the timed model and the checks of their arguments.

The scripts run as ``python benchmarks/NAME.py``, so this folder is on ``sys.path`` and they
import this module as ``_common``.
"""

from __future__ import annotations

import argparse
from typing import Any

import torch as th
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


def task_parser(
    doc: str,
    env: str = "ContinuingReacher-noreset",
    threads: bool = True,
    threads_default: int | None = None,
) -> argparse.ArgumentParser:
    """The parser of a script that times one task: ``--env`` and (with ``threads``) ``--threads``.

    :param doc: the script's ``__doc__`` (its first line is the description).
    :param threads_default: ``None``: torch's own thread count.
    """
    parser = argparse.ArgumentParser(description=doc.split("\n")[0])
    parser.add_argument("--env", default=env)
    if threads:
        parser.add_argument(
            "--threads",
            type=positive_int,
            default=threads_default,
            help="torch threads" + (" (default: torch's)" if threads_default is None else ""),
        )
    return parser


def parse_task_args(parser: argparse.ArgumentParser, argv: list[str] | None) -> argparse.Namespace:
    """Parse, refuse an unknown ``--env`` (exit 2, one line), then set ``--threads`` if given."""
    args = parser.parse_args(argv)
    check_tasks(parser, [args.env])
    if getattr(args, "threads", None) is not None:
        th.set_num_threads(args.threads)
    return args


def build(
    env_id: str,
    fast: bool = True,
    device: str = "cpu",
    seed: int = 0,
    warm: bool = False,
    **keywords: Any,
) -> ContinuingSAC:
    """ContinuingSAC with the benchmarks' settings (256×256, batch 256) and 600 collected
    transitions to sample from; no learning during collection.

    :param fast: ``fast_update`` and the compact buffer (``False``: SB3's update and buffer).
    :param warm: one gradient step already taken (optimizer state, fused Adam switched on).
    :param keywords: further ContinuingSAC keywords (``rnd_coef=1.0``...).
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
        **keywords,
    )
    model.learn(600)  # random actions: something to sample
    model.set_logger(configure(None, []))
    if warm:
        model.train(1, 256)
    return model
