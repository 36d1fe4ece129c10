"""Markdown tables of whole-run averages (mean ± standard error over runs) from run folders.

The numbers of ``benchmarks.md``'s reproduction section come from this script, read from the
same ``progress.csv``/``config.yml`` files the plots use (:mod:`sb3_continuing.plot`)::

    python benchmarks/repro_table.py runs/repro/norms_critic/*/seed_*
    python benchmarks/repro_table.py runs/repro/norms_critic/*/seed_* \\
        --metric continuing/state_variance
    python benchmarks/repro_table.py runs/repro/no_reset_fixed_mu_sigma/*/seed_* \\
        --pivot fixed_mu fixed_sigma

The whole-run average of a run is the mean of its logged windows (equal windows of
``log_interval_steps``: the online average over the run); ``--first-steps N`` keeps only the
windows ending at or before step ``N``, and ``--after-steps N`` only those after ``N``.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

import numpy as np

from sb3_continuing.plot import Run, group_runs, load_run

WALL_KEY = "time/time_elapsed"


def window_average(run: Run, metric: str, first: int | None, after: int | None) -> float:
    """Mean of ``metric`` over the windows of ``run`` in ``(after, first]`` (NaN if none)."""
    steps, values = run.series(metric)
    keep = np.ones_like(values, dtype=bool)
    if first is not None:
        keep &= steps <= first
    if after is not None:
        keep &= steps > after
    return float(values[keep].mean()) if keep.any() else math.nan


def mean_se(values: Sequence[float]) -> tuple[float, float]:
    """Mean and standard error (sample std / sqrt(n); 0 for one value)."""
    arr = np.asarray(values, dtype=float)
    se = float(arr.std(ddof=1) / math.sqrt(arr.size)) if arr.size > 1 else 0.0
    return float(arr.mean()), se


def _fmt(mean: float, se: float, digits: int) -> str:
    return f"{mean:.{digits}f} ± {se:.{digits}f}"


def table(
    runs: Sequence[Run], metric: str, first: int | None, after: int | None, digits: int
) -> str:
    """One row per setting: runs, mean ± SE, the per-run values, steps and wall time."""
    lines = [
        f"| setting | runs | {metric} (mean ± SE) | per run | steps | wall s per run |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for setting, group in group_runs(runs).items():
        values = [window_average(r, metric, first, after) for r in group]
        mean, se = mean_se(values)
        steps = sorted({int(r.steps[-1]) for r in group})
        wall = [
            r.data["time/time_elapsed"].iloc[-1] for r in group if "time/time_elapsed" in r.data
        ]
        per_run = ", ".join(f"{v:.{digits}f}" for v in values)
        wall_txt = f"{np.mean(wall):.0f}" if wall else "?"
        lines.append(
            f"| {setting} | {len(group)} | {_fmt(mean, se, digits)} | {per_run} | "
            f"{'/'.join(map(str, steps))} | {wall_txt} |"
        )
    return "\n".join(lines)


def pivot(
    runs: Sequence[Run],
    metric: str,
    rows: str,
    cols: str,
    first: int | None,
    after: int | None,
    digits: int,
) -> str:
    """A ``rows`` × ``cols`` grid of mean ± SE over the runs of each cell."""
    cells: dict[tuple[float, float], list[float]] = {}
    for r in runs:
        key = (float(r.value_of(rows)), float(r.value_of(cols)))
        cells.setdefault(key, []).append(window_average(r, metric, first, after))
    row_values = sorted({k[0] for k in cells})
    col_values = sorted({k[1] for k in cells})
    lines = [
        f"| {rows} \\ {cols} | " + " | ".join(f"{c:g}" for c in col_values) + " |",
        "| --- |" + " --- |" * len(col_values),
    ]
    for rv in row_values:
        parts = []
        for cv in col_values:
            vals = cells.get((rv, cv))
            parts.append(f"{_fmt(*mean_se(vals), digits)} (n={len(vals)})" if vals else "–")
        lines.append(f"| {rv:g} | " + " | ".join(parts) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dirs", nargs="+")
    p.add_argument("--metric", default="continuing/avg_reward")
    p.add_argument("--first-steps", dest="first", type=int, default=None)
    p.add_argument("--after-steps", dest="after", type=int, default=None)
    p.add_argument("--pivot", nargs=2, metavar=("ROWS", "COLS"), default=None)
    p.add_argument("--digits", type=int, default=4)
    args = p.parse_args(argv)
    runs = [load_run(d) for d in args.run_dirs]
    if args.pivot:
        rows, cols = args.pivot
        print(pivot(runs, args.metric, rows, cols, args.first, args.after, args.digits))
    else:
        print(table(runs, args.metric, args.first, args.after, args.digits))
    return 0


if __name__ == "__main__":
    sys.exit(main())
