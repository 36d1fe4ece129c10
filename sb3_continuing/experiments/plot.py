"""Paper-style figures from run folders: ``python -m sb3_continuing.plot``.

.. code-block:: bash

    python -m sb3_continuing.plot runs/sweeps/alpha_toggle-short/*/seed_* --out figures
    python -m sb3_continuing.plot runs/... --out figures --kind sensitivity --x fixed_mu
    python -m sb3_continuing.plot runs/... --out figures --kind iqm

Only ``progress.csv`` and ``config.yml`` of each run folder are read (never TensorBoard). Runs
are grouped into settings by ``config.yml`` (``extra.label``, else ``extra.setting``, else the
algorithm and task), or by the parent folder's name for folders without a config.

- ``curves`` (the paper's learning-curve style): the runs of a setting sorted by their
  whole-run average; the median run thick, the first and last runs thin, one colour per setting
  (the title says what the lines are: with one run per setting, just that).
- ``sensitivity``: whole-run average against a swept value (``--x``, a switch or
  hyper-parameter of ``config.yml``), mean over runs with standard-error bars, one line per
  setting (``--group-by`` splits further, e.g. one line per σ̃); settings whose runs have no
  such value (the baselines with and without resets) are dashed horizontal lines at their mean,
  shaded by their standard error; a log axis when the values are positive and span a decade or
  more (τ, λ, c_int).
- ``iqm``: rliable's interquartile mean of the whole-run averages per setting (a dot), with
  stratified-bootstrap 95% confidence intervals (a bar; a setting of one run has none and its
  label says so).

``--first-steps N`` keeps each run's windows up to step ``N`` only, so that runs of different
lengths (baselines run further than the settings beside them) are drawn and averaged over the
same steps, as ``benchmarks/repro_table.py --first-steps`` compares them.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import yaml

from sb3_continuing.runs.command_line import ArgumentParser, run_main, wants_verbose

PROG = "python -m sb3_continuing.plot"
STEP_KEY = "time/total_timesteps"
KINDS: tuple[str, ...] = ("curves", "sensitivity", "iqm")

#: Axis labels with units for the metrics runs log.
METRIC_LABELS: dict[str, str] = {
    "continuing/avg_reward": "average reward (per step)",
    "continuing/avg_task_reward": "average task reward, before penalties (per step)",
    "continuing/avg_original_reward": "average original reward (per step)",
    "continuing/return_original": "return between resets (original reward)",
    "continuing/state_variance": "state variance (summed over dimensions)",
    "continuing/r_bar": "average-reward estimate R̄ (per step)",
    "continuing/goal_reaches": "goal reaches (count)",
    "continuing/reach_rate": "goal reaches per 1,000 steps",
    "continuing/state_resets": "state-based resets (count)",
    "continuing/time_resets": "time-based resets (count)",
    "eval/avg_reward": "deployed average reward (per step)",
    "eval/return_original": "deployed return (original reward)",
    "train/ent_coef": "temperature α",
}


#: Metrics computed from a logged one. ``continuing/reach_rate``: goal reaches per 1,000 steps in
#: each logging window, from the running count ``continuing/goal_reaches``; the task's own
#: performance where ``continuing/avg_reward`` is the penalized learning reward (the action
#: penalties: on continuing Reacher, +100 per reach, the task's average reward is rate / 10).
DERIVED_METRICS: dict[str, str] = {"continuing/reach_rate": "continuing/goal_reaches"}


def metric_label(metric: str) -> str:
    """Axis label of a metric (its key if unknown)."""
    return METRIC_LABELS.get(metric, metric)


@dataclass
class Run:
    """One run folder's series and settings."""

    path: Path
    setting: str
    steps: np.ndarray
    data: pd.DataFrame
    config: dict[str, Any] = field(default_factory=dict)

    def series(self, metric: str) -> tuple[np.ndarray, np.ndarray]:
        """``(steps, values)`` of a metric, rows where it was logged (a derived metric of
        :data:`DERIVED_METRICS`: rows where its source was)."""
        if metric not in self.data and metric in DERIVED_METRICS:
            steps, counts = self.series(DERIVED_METRICS[metric])
            previous_steps = np.concatenate([[0.0], steps[:-1]])
            previous_counts = np.concatenate([[0.0], counts[:-1]])
            spans = steps - previous_steps
            keep = spans > 0  # a window logged twice at one step (a resume) has no rate
            rates = 1000.0 * (counts[keep] - previous_counts[keep]) / spans[keep]
            return steps[keep], rates
        if metric not in self.data:
            return np.array([]), np.array([])
        values = pd.to_numeric(self.data[metric], errors="coerce").to_numpy(dtype=float)
        keep = ~np.isnan(values)
        return self.steps[keep], values[keep]

    def whole_run_average(self, metric: str) -> float:
        """Mean of a metric over the run's windows (NaN if never logged)."""
        _, values = self.series(metric)
        return float(values.mean()) if values.size else math.nan

    def value_of(self, key: str) -> Any:
        """A swept value from ``config.yml``: a switch, a hyper-parameter, or a top-level key."""
        extra = self.config.get("extra") or {}
        for source in (extra.get("switches") or {}, extra.get("tuned") or {}):
            if key in source:
                return source[key]
        hyper = self.config.get("hyperparams") or {}
        if key in hyper:
            return hyper[key]
        return self.config.get(key)


def load_run(path: str | Path) -> Run:
    """Read a run folder (``progress.csv``, and ``config.yml`` if present)."""
    path = Path(path)
    csv = path / "progress.csv"
    if not csv.is_file():
        raise FileNotFoundError(f"{path} has no progress.csv (is it a run folder?)")
    try:
        data = pd.read_csv(csv)
    except pd.errors.EmptyDataError:
        raise ValueError(f"{csv} is empty (the run logged no window)") from None
    config: dict[str, Any] = {}
    if (path / "config.yml").is_file():
        config = yaml.safe_load((path / "config.yml").read_text()) or {}
    extra = config.get("extra") or {}
    setting = extra.get("label") or extra.get("setting")
    if not setting:
        setting = f"{config['algo']} {config['env']}" if "env" in config else path.parent.name
    if STEP_KEY in data:
        steps = pd.to_numeric(data[STEP_KEY], errors="coerce").to_numpy(dtype=float)
    else:
        steps = np.arange(1, len(data) + 1, dtype=float)
    return Run(path=path, setting=str(setting), steps=steps, data=data, config=config)


def truncated(run: Run, last_step: int | None) -> Run:
    """``run`` with only its windows ending at or before ``last_step`` (all if None), so that runs
    stopped at different steps are compared over the same steps."""
    if last_step is None:
        return run
    keep = run.steps <= last_step
    data = run.data[keep].reset_index(drop=True)
    return Run(
        path=run.path, setting=run.setting, steps=run.steps[keep], data=data, config=run.config
    )


def group_runs(runs: Sequence[Run]) -> dict[str, list[Run]]:
    """Runs by setting, in order of first appearance."""
    groups: dict[str, list[Run]] = {}
    for run in runs:
        groups.setdefault(run.setting, []).append(run)
    return groups


def check_metric(runs: Sequence[Run], metric: str) -> None:
    """Raise ``ValueError`` naming the logged columns when no run logged ``metric`` (nor, for
    a derived metric, its source)."""
    source = DERIVED_METRICS.get(metric, metric)
    if not any(metric in r.data or source in r.data for r in runs):
        columns = sorted({c for r in runs for c in r.data.columns})
        raise ValueError(f"no run logged {metric!r}; logged: {', '.join(columns)}")


def sorted_by_average(runs: Sequence[Run], metric: str) -> list[Run]:
    """Runs in ascending order of their whole-run average (NaN last)."""
    return sorted(
        runs,
        key=lambda r: (math.isnan(r.whole_run_average(metric)), r.whole_run_average(metric)),
    )


def curves_title(groups: dict[str, list[Run]]) -> str:
    """What the thick and thin lines of :func:`plot_curves` are, for these group sizes."""
    sizes = [len(group) for group in groups.values()]
    if max(sizes) == 1:
        return "one run" if len(sizes) == 1 else "one run per setting"
    if max(sizes) == 2:
        return "thick: the lower of the two runs (by whole-run average); thin: the other"
    return "median run thick; first and last runs (by whole-run average) thin"


def plot_curves(runs: Sequence[Run], metric: str, out: Path, title: str = "") -> Path:
    """The paper's curves: per setting, median run thick, first and last runs thin.

    The title says what the lines are: with one run per setting there is no median to pick.
    """
    check_metric(runs, metric)
    fig, ax = plt.subplots(figsize=(6.4, 4.2), layout="constrained")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    groups = group_runs(runs)
    for i, (setting, group) in enumerate(groups.items()):
        color = colors[i % len(colors)]
        ordered = sorted_by_average(group, metric)
        median = ordered[(len(ordered) - 1) // 2]  # the 5th of 10, as in the paper
        steps, values = median.series(metric)
        label = setting if len(group) == 1 else f"{setting} (n={len(group)})"
        ax.plot(steps, values, color=color, linewidth=2.2, label=label)
        for thin in {id(ordered[0]): ordered[0], id(ordered[-1]): ordered[-1]}.values():
            if thin is median:
                continue
            steps, values = thin.series(metric)
            ax.plot(steps, values, color=color, linewidth=0.7, alpha=0.8)
    ax.set_xlabel("time step")
    ax.set_ylabel(metric_label(metric))
    ax.set_title(title or curves_title(groups), fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def _to_float(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def plot_sensitivity(
    runs: Sequence[Run],
    metric: str,
    x: str,
    out: Path,
    group_by: str | None = None,
    log_x: bool | None = None,
) -> Path:
    """Whole-run average against a swept value, mean ± standard error over runs; the settings
    without the value (the baselines: with and without resets) as horizontal reference lines."""
    check_metric(runs, metric)
    lines: dict[str, dict[float, list[float]]] = {}
    references: dict[str, list[float]] = {}
    for run in runs:
        xv = _to_float(run.value_of(x))
        if math.isnan(xv):
            references.setdefault(run.setting, []).append(run.whole_run_average(metric))
            continue
        base = run.setting.split(f", {x}=")[0]
        if group_by is not None:
            base = f"{base.split(f', {group_by}=')[0]}, {group_by}={run.value_of(group_by)}"
        lines.setdefault(base, {}).setdefault(xv, []).append(run.whole_run_average(metric))
    if not lines:
        raise ValueError(f"no run has a value for {x!r} in its config.yml")
    xs_all = sorted({v for line in lines.values() for v in line})
    if log_x is None:
        log_x = min(xs_all) > 0 and max(xs_all) / min(xs_all) >= 10  # a decade or more
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for name, points in lines.items():
        xs = sorted(points)
        means = np.array([np.nanmean(points[v]) for v in xs])
        sems = np.array(
            [
                np.nanstd(points[v], ddof=1) / np.sqrt(len(points[v]))
                if len(points[v]) > 1
                else 0.0
                for v in xs
            ]
        )
        ax.plot(xs, means, marker="o", label=name)
        ax.fill_between(xs, means - sems, means + sems, alpha=0.25)
    for j, (name, values) in enumerate(references.items()):
        mean = float(np.nanmean(values))
        se = float(np.nanstd(values, ddof=1) / np.sqrt(len(values))) if len(values) > 1 else 0.0
        color = f"C{(len(lines) + j) % 10}"
        ax.axhline(mean, color=color, linestyle="--", label=f"{name} (no {x})")
        ax.axhspan(mean - se, mean + se, color=color, alpha=0.12)
    if log_x:
        ax.set_xscale("log")
    ax.set_xlabel(x)
    ax.set_ylabel(f"whole-run {metric_label(metric)}")
    ax.set_title("mean over runs; shaded: standard error")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def iqm_scores(
    runs: Sequence[Run], metric: str, reps: int = 2000, seed: int = 0
) -> dict[str, tuple[float, float, float]]:
    """Per setting: ``(IQM, CI low, CI high)`` of the whole-run averages (rliable)."""
    from rliable import library as rly
    from rliable import metrics

    scores = {
        setting: np.array([[r.whole_run_average(metric)] for r in group])
        for setting, group in group_runs(runs).items()
    }
    # rliable's bootstrap draws from numpy's global generator: seeded here, given back after
    state = np.random.get_state()  # noqa: NPY002
    np.random.seed(seed)  # noqa: NPY002
    try:
        point, interval = rly.get_interval_estimates(
            scores, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=reps
        )
    finally:
        np.random.set_state(state)  # noqa: NPY002
    return {
        k: (float(point[k][0]), float(interval[k][0, 0]), float(interval[k][1, 0])) for k in scores
    }


def plot_iqm(runs: Sequence[Run], metric: str, out: Path, reps: int = 2000) -> Path:
    """rliable's interquartile mean per setting with 95% bootstrap confidence intervals.

    Each setting is a black mark at its IQM on a bar that spans its interval; a setting of a
    single run (no interval to bootstrap) keeps its mark and says so. The x range always leaves
    a margin around every interval, and the title is the figure's, above long setting names.
    """
    check_metric(runs, metric)
    estimates = iqm_scores(runs, metric, reps=reps)
    counts = {setting: len(group) for setting, group in group_runs(runs).items()}
    names = list(estimates)
    fig, ax = plt.subplots(figsize=(6.4, 0.6 * len(names) + 1.8), layout="constrained")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    lows = [estimates[name][1] for name in names]
    highs = [estimates[name][2] for name in names]
    span = max(highs) - min(lows) or max(abs(max(highs)), 1.0)
    for i, name in enumerate(names):
        iqm, low, high = estimates[name]
        color = colors[i % len(colors)]
        if high > low:
            ax.barh(i, high - low, left=low, height=0.6, color=color, alpha=0.6)
        ax.plot([iqm, iqm], [i - 0.3, i + 0.3], color="black", linewidth=2)
        ax.plot([iqm], [i], marker="o", color=color, markeredgecolor="black", markersize=6)
    ax.set_xlim(min(lows) - 0.15 * span, max(highs) + 0.15 * span)
    ax.set_ylim(-0.6, len(names) - 0.4)
    labels = [
        f"{name} (n={counts[name]}{', no interval' if counts[name] == 1 else ''})" for name in names
    ]
    ax.set_yticks(range(len(names)), labels)
    ax.set_xlabel(f"IQM of whole-run {metric_label(metric)}")
    ax.grid(axis="x", alpha=0.3)
    fig.suptitle("interquartile mean (dot); bars: 95% stratified-bootstrap CI", fontsize=10)
    # long setting names take their own width: the axes keep theirs, nothing is cut off
    fig.canvas.draw()
    label_width = max(t.get_window_extent().width for t in ax.get_yticklabels()) / fig.dpi
    fig.set_size_inches(max(6.4, label_width + 4.4), fig.get_size_inches()[1])
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text).strip("_")


def make_plots(
    run_dirs: Sequence[str | Path],
    out: str | Path,
    kind: str = "curves",
    metrics: Sequence[str] = ("continuing/avg_reward",),
    x: str | None = None,
    group_by: str | None = None,
    reps: int = 2000,
    first_steps: int | None = None,
) -> list[Path]:
    """Write one PNG per metric into ``out`` and return their paths; with ``first_steps``,
    of each run's windows up to that step only (runs of different lengths over the same
    steps: the whole-run averages of ``sensitivity`` and ``iqm`` too)."""
    if kind not in KINDS:
        raise ValueError(f"unknown --kind {kind!r}; accepted: {', '.join(KINDS)}")
    if kind == "sensitivity" and not x:
        raise ValueError("--kind sensitivity needs --x (the swept switch or hyper-parameter)")
    if not run_dirs:
        raise ValueError("give at least one run folder")
    if first_steps is not None and first_steps <= 0:
        raise ValueError(f"--first-steps must be a positive number of steps, got {first_steps}")
    runs = [truncated(load_run(d), first_steps) for d in run_dirs]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for metric in metrics:
        path = out / f"{kind}_{_slug(metric)}{'_' + _slug(x) if x else ''}.png"
        if kind == "curves":
            written.append(plot_curves(runs, metric, path))
        elif kind == "sensitivity":
            assert x is not None  # checked above
            written.append(plot_sensitivity(runs, metric, x, path, group_by=group_by))
        else:
            written.append(plot_iqm(runs, metric, path, reps=reps))
    return written


def build_parser() -> ArgumentParser:
    p = ArgumentParser(prog=PROG, description="Paper-style PNGs from run folders.")
    p.add_argument("run_dirs", nargs="+", help="run folders (each with a progress.csv)")
    p.add_argument("--out", required=True, help="folder for the PNGs")
    p.add_argument("--kind", default="curves", choices=KINDS)
    p.add_argument(
        "--metric",
        action="append",
        default=None,
        help="metric key (repeatable; default continuing/avg_reward)",
    )
    p.add_argument("--x", default=None, help="swept value for --kind sensitivity")
    p.add_argument("--group-by", dest="group_by", default=None)
    p.add_argument("--reps", type=int, default=2000, help="bootstrap repetitions for --kind iqm")
    p.add_argument(
        "--first-steps",
        dest="first_steps",
        type=int,
        default=None,
        metavar="N",
        help="only each run's windows up to step N (runs of different lengths over the same steps)",
    )
    p.add_argument("--verbose", action="store_true", help="tracebacks for errors")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m sb3_continuing.plot``."""

    def body() -> int:
        args = build_parser().parse_args(argv)
        for path in make_plots(
            args.run_dirs,
            args.out,
            kind=args.kind,
            metrics=args.metric or ["continuing/avg_reward"],
            x=args.x,
            group_by=args.group_by,
            reps=args.reps,
            first_steps=args.first_steps,
        ):
            print(path)
        return 0

    return run_main(PROG, body, wants_verbose(argv))


if __name__ == "__main__":
    sys.exit(main())
