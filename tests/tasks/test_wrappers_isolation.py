"""`wrappers` is Gymnasium-only: importing it (and making a task) loads neither SB3 nor torch."""

from __future__ import annotations

import subprocess
import sys
import textwrap


def test_import_wrappers_loads_neither_sb3_nor_torch() -> None:
    code = textwrap.dedent(
        """
        import sys
        import wrappers
        import wrappers.list, wrappers.state
        env = wrappers.make_env("ContinuingReacher-noreset")
        env.reset(seed=0)
        env.step(env.action_space.sample())
        bad = sorted(m for m in sys.modules if m.split(".")[0] in ("stable_baselines3", "torch"))
        print("LOADED", bad)
        sys.exit(1 if bad else 0)
        """
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "LOADED []" in proc.stdout
