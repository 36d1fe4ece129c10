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


def _run(code: list[str], env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *code], capture_output=True, text=True, timeout=120, env=env, check=False
    )


def test_without_a_display_the_list_renders_headless_and_warns_of_nothing() -> None:
    """In a plain shell (no DISPLAY, MUJOCO_GL unset) ``python -m wrappers.list`` once printed
    two GLFW "DISPLAY environment variable is missing" warnings (issue 34, item 7)."""
    import os

    plain = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY")}
    plain.pop("WAYLAND_DISPLAY", None)
    listed = _run(["-m", "wrappers.list"], plain)
    assert listed.returncode == 0, listed.stderr
    assert "ContinuingReacher-noreset" in listed.stdout
    assert "GLFW" not in listed.stderr
    assert "DISPLAY" not in listed.stderr
    probe = ["-c", "import os, wrappers; print(os.environ.get('MUJOCO_GL'))"]
    assert _run(probe, plain).stdout.strip() == "egl"
    assert _run(probe, {**plain, "MUJOCO_GL": "osmesa"}).stdout.strip() == "osmesa"  # a choice
    assert _run(probe, {**plain, "DISPLAY": ":0"}).stdout.strip() == "None"  # a display
