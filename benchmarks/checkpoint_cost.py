"""Size and time of one checkpoint with a full replay buffer (benchmarks.md, Reliability).

    python benchmarks/checkpoint_cost.py CorridorAnt-noreset 1000000

Fills the model's replay buffer with random rows (as a run of that many steps would), then
writes, verifies and loads one checkpoint.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch as th

from sb3_continuing import ContinuingSAC, make_env
from sb3_continuing.runs.checkpoint import verify_checkpoint, write_checkpoint
from sb3_continuing.runs.resume import load_checkpoint


def main(task: str, size: int) -> None:
    th.set_num_threads(1)
    model = ContinuingSAC("MlpPolicy", make_env(task), buffer_size=size, learning_starts=100)
    model.learn(200)
    buffer = model.replay_buffer
    assert buffer is not None
    rng = np.random.default_rng(0)
    for value in vars(buffer).values():
        full_size = isinstance(value, np.ndarray) and value.shape[:1] == (buffer.buffer_size,)
        if full_size and value.dtype.kind == "f":
            value[:] = rng.standard_normal(value.shape).astype(value.dtype)
    buffer.full = True
    folder = Path(tempfile.mkdtemp(prefix="sb3c_ckpt_cost_"))
    try:
        start = time.perf_counter()
        checkpoint = write_checkpoint(model, folder)
        write = time.perf_counter() - start
        megabytes = sum(p.stat().st_size for p in checkpoint.iterdir()) / 1e6
        start = time.perf_counter()
        verify_checkpoint(checkpoint)
        verify = time.perf_counter() - start
        start = time.perf_counter()
        load_checkpoint(folder, env=make_env(task))
        load = time.perf_counter() - start
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    print(
        f"{task}, buffer of {size} ({type(buffer).__name__}): {megabytes:.0f} MB, "
        f"write {write:.1f} s, verify {verify:.1f} s, load {load:.1f} s"
    )


if __name__ == "__main__":
    main(
        sys.argv[1] if len(sys.argv) > 1 else "CorridorAnt-noreset",
        int(sys.argv[2]) if len(sys.argv) > 2 else 1_000_000,
    )
