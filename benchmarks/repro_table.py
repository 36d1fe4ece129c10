"""Markdown tables of whole-run averages (mean ± standard error over runs) from run folders.

The numbers of ``benchmarks.md``'s reproduction section come from this script, read from the
same ``progress.csv``/``config.yml`` files the plots use (:mod:`sb3_continuing.experiments.plot`)::

    python benchmarks/repro_table.py runs/repro/norms_critic/*/seed_*
    python benchmarks/repro_table.py runs/repro/norms_critic/*/seed_* \\
        --metric continuing/state_variance
    python benchmarks/repro_table.py runs/repro/no_reset_fixed_mu_sigma/*/seed_* \\
        --pivot fixed_mu fixed_sigma

The whole-run average of a run is the mean of its logged windows (equal windows of
``log_interval_steps``: the online average over the run); ``--first-steps N`` keeps only the
windows ending at or before step ``N``, and ``--after-steps N`` only those after ``N``.

``--claim`` prints what a reproduction claim reports, per seed and per setting: the whole-run
average reward, the last-quarter average reward (windows after 3/4 of the run's last step), the
goal reaches (the run's count: ``continuing/goal_reaches`` counts so far) and the state variance
over the first ``--variance-steps`` (200,000 by default, the paper's variance panel); ``--compare A
B`` adds the test of the difference of the settings' means, ``A − B``: a bootstrap 95% interval
(resampling each setting's runs, 10,000 times, seeded) and Welch's t-test with its two-sided
p-value. With ``--claim``, ``--first-steps N`` cuts every run at step ``N`` first (runs stopped at
different steps are compared over the same steps)::

    python benchmarks/repro_table.py results/r_bar_variance_ReacherNoReset-short-paper/*/seed_* \\
        --claim --compare "with resets" "without resets" --first-steps 58000

With ``--claim``, ``--metric`` replaces the average reward in the whole-run and last-quarter
columns and their test: ``--metric continuing/reach_rate`` (goal reaches per 1,000 steps, from
the running count; :data:`~sb3_continuing.experiments.plot.DERIVED_METRICS`) compares runs whose
learning reward carries an action penalty by the task's own success.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sb3_continuing.experiments.plot import Run, check_metric, group_runs, load_run, truncated

WALL_KEY = "time/time_elapsed"


def window_average(run: Run, metric: str, first: float | None, after: float | None) -> float:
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


REWARD = "continuing/avg_reward"
REACHES = "continuing/goal_reaches"
VARIANCE = "continuing/state_variance"


@dataclass(frozen=True)
class RunSummary:
    """What a claim reports of one run."""

    setting: str
    seed: Any
    steps: int
    whole_run: float
    last_quarter: float
    goal_reaches: float
    state_variance: float


def summarize(run: Run, variance_steps: int, metric: str = REWARD) -> RunSummary:
    """The claim's numbers of one run (NaN where a metric was never logged); ``metric`` gives
    the whole-run and last-quarter columns (the average reward unless told)."""
    last = int(run.steps[-1]) if run.steps.size else 0
    steps, reaches = run.series(REACHES)
    return RunSummary(
        setting=run.setting,
        seed=run.value_of("seed"),
        steps=last,
        whole_run=window_average(run, metric, None, None),
        last_quarter=window_average(run, metric, None, 0.75 * last),
        goal_reaches=float(reaches[-1]) if steps.size else math.nan,  # a count so far
        state_variance=window_average(run, VARIANCE, variance_steps, None),
    )


def claim_tables(summaries: Sequence[RunSummary], digits: int, metric: str = REWARD) -> str:
    """A per-seed table, then a per-setting table of mean ± SE (``metric``: what the whole-run
    and last-quarter columns average)."""
    cols = ("whole_run", "last_quarter", "goal_reaches", "state_variance")
    name = "avg reward" if metric == REWARD else metric
    head = f"whole-run {name} | last-quarter {name} | goal reaches | state variance"
    lines = [
        f"| setting | seed | steps | {head} |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for s in summaries:
        values = " | ".join(f"{getattr(s, c):.{digits}f}" for c in cols)
        lines.append(f"| {s.setting} | {s.seed} | {s.steps} | {values} |")
    lines += ["", f"| setting | runs | {head} (mean ± SE each) |", "| --- | --- |" + " --- |" * 4]
    groups: dict[str, list[RunSummary]] = {}
    for s in summaries:
        groups.setdefault(s.setting, []).append(s)
    for setting, group in groups.items():
        cells = " | ".join(_fmt(*mean_se([getattr(s, c) for s in group]), digits) for c in cols)
        lines.append(f"| {setting} | {len(group)} | {cells} |")
    return "\n".join(lines)


@dataclass(frozen=True)
class Difference:
    """``mean(a) − mean(b)`` with its bootstrap interval and Welch's test."""

    diff: float
    low: float
    high: float
    t: float
    p: float


def compare(
    a: Sequence[float], b: Sequence[float], reps: int = 10_000, seed: int = 0
) -> Difference:
    """Difference of means ``a − b``: percentile bootstrap 95% interval (each sample resampled
    with replacement, ``reps`` times, from a seeded generator) and Welch's two-sided t-test.

    :raises ValueError: when either sample has fewer than two values (no test is possible).
    """
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.size < 2 or y.size < 2:
        raise ValueError(
            f"--compare needs at least two runs per setting, got {x.size} and {y.size}"
        )
    from scipy import stats

    rng = np.random.default_rng(seed)
    boot = rng.choice(x, (reps, x.size)).mean(1) - rng.choice(y, (reps, y.size)).mean(1)
    low, high = np.percentile(boot, [2.5, 97.5])
    if x.std() == 0 and y.std() == 0:  # Welch's t is undefined without spread
        t, p = (math.inf, 0.0) if x.mean() != y.mean() else (math.nan, math.nan)
    else:
        res = stats.ttest_ind(x, y, equal_var=False)
        t, p = float(res.statistic), float(res.pvalue)
    return Difference(float(x.mean() - y.mean()), float(low), float(high), t, p)


def compare_line(summaries: Sequence[RunSummary], a: str, b: str, field: str, digits: int) -> str:
    """One line: the difference of setting ``a``'s and ``b``'s means of ``field``."""
    names = sorted({s.setting for s in summaries})
    for name in (a, b):
        if name not in names:
            raise ValueError(f"--compare: no setting {name!r}; settings: {', '.join(names)}")
    d = compare(
        [getattr(s, field) for s in summaries if s.setting == a],
        [getattr(s, field) for s in summaries if s.setting == b],
    )
    return (
        f"{field}: {a} − {b} = {d.diff:.{digits}f}, bootstrap 95% interval "
        f"[{d.low:.{digits}f}, {d.high:.{digits}f}], Welch t = {d.t:.3f}, p = {d.p:.4f}"
    )


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dirs", nargs="+")
    p.add_argument("--metric", default="continuing/avg_reward")
    p.add_argument("--first-steps", dest="first", type=int, default=None)
    p.add_argument("--after-steps", dest="after", type=int, default=None)
    p.add_argument("--pivot", nargs=2, metavar=("ROWS", "COLS"), default=None)
    p.add_argument("--digits", type=int, default=4)
    p.add_argument("--claim", action="store_true", help="per-seed and per-setting claim tables")
    p.add_argument("--variance-steps", dest="variance_steps", type=int, default=200_000)
    p.add_argument(
        "--compare", nargs=2, metavar=("A", "B"), default=None, help="test A − B (with --claim)"
    )
    args = p.parse_args(argv)
    runs = [load_run(d) for d in args.run_dirs]
    try:
        check_metric(runs, args.metric)
    except ValueError as exc:
        print(f"repro_table: {exc}", file=sys.stderr)
        return 2
    if args.claim:
        summaries = [
            summarize(truncated(r, args.first), args.variance_steps, args.metric) for r in runs
        ]
        print(claim_tables(summaries, args.digits, args.metric))
        if args.compare:
            try:
                for field in ("whole_run", "last_quarter", "state_variance"):
                    a, b = args.compare
                    print(compare_line(summaries, a, b, field, args.digits))
            except ValueError as exc:
                print(f"repro_table: {exc}", file=sys.stderr)
                return 2
    elif args.pivot:
        rows, cols = args.pivot
        print(pivot(runs, args.metric, rows, cols, args.first, args.after, args.digits))
    else:
        print(table(runs, args.metric, args.first, args.after, args.digits))
    return 0


if __name__ == "__main__":
    sys.exit(main())
