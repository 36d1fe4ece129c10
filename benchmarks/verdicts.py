"""The reproduction verdicts under the committed analysis plan (``docs/analysis_plan.md``).

    python benchmarks/verdicts.py                       # every test of benchmarks/analysis_plan.yml
    python benchmarks/verdicts.py --seeds P1            # one test's table per seed
    python benchmarks/verdicts.py --plan PLAN.yml --tests P1 P2

For each test of the plan file (globs of run folders per arm, the verdict budget T, the metric,
the reference arm) it cuts every run at T and prints one row: the learned counts (at least
``learned.reaches`` goal reaches in some ``learned.span``-step span ending at or before T), each
arm's mean ± standard error of the metric (the reach rate, goal reaches per 1,000 steps over the
last ``primary_window`` steps before T; or the state variance over the first ``variance_steps``),
the difference a − b, the exact two-sided permutation test of it, Holm's correction over the
plan's ``family``, Fisher's exact test on the learned counts and the verdict's word:

- ``not testable``: a test of learning whose reference arm learned in fewer than half its runs;
- ``reproduced``: a primary test, a − b > 0, Holm-corrected p < 0.05;
- ``consistent``: a − b > 0 otherwise (secondary tests: whatever their p);
- ``not reproduced``: a − b ≤ 0; ``contradicted``: a − b < 0 with corrected p < 0.05 (primary).

``--seeds TEST`` prints that test's runs one per row: onset (the first step of the first
learned span; "–" if none), goal reaches to T, the metric and the state variance. The plan's
``comparisons`` (descriptive only, no test and no word: the authors' code against this
project's) are printed that way only. The script
stops with one line (exit 2) on a plan that names an unknown key, a test without runs, or a run
that stopped before T.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sb3_continuing.experiments.plot import Run, load_run, truncated

ROOT = Path(__file__).resolve().parents[1]
PLAN = ROOT / "benchmarks" / "analysis_plan.yml"
REACHES = "continuing/goal_reaches"
VARIANCE = "continuing/state_variance"
METRICS = ("reach_rate", "state_variance")
EXACT_LIMIT = 200_000  # relabellings enumerated; above it, this many random ones
TEST_KEYS = {"claim", "metric", "steps", "reference", "a", "b", "interim"}
PLAN_KEYS = {
    "learned",
    "primary_window",
    "variance_steps",
    "family",
    "tests",
    "comparisons",
    "references",
}


class PlanError(ValueError):
    """A plan file or its runs that cannot be tested (one line for the user)."""


def reach_count(run: Run, step: float) -> float:
    """Goal reaches up to ``step`` (the running count of the last row at or before it; 0 before
    the first row)."""
    steps, counts = run.series(REACHES)
    index = np.searchsorted(steps, step, side="right")
    return float(counts[index - 1]) if index > 0 else 0.0


def reach_rate(run: Run, last: int, window: int) -> float:
    """Goal reaches per 1,000 steps in ``(last − window, last]``.

    >>> import pandas as pd
    >>> run = Run(Path("r"), "x", np.array([1000.0, 2000.0, 3000.0]),
    ...           pd.DataFrame({REACHES: [1, 1, 7]}))
    >>> reach_rate(run, 3000, 2000)  # (7 − 1) reaches in 2,000 steps
    3.0
    """
    start = max(last - window, 0)
    return 1000.0 * (reach_count(run, last) - reach_count(run, start)) / (last - start)


def onset(run: Run, last: int, span: int, reaches: int) -> int | None:
    """The first step ``s`` (a multiple of 1,000) with at least ``reaches`` goal reaches in
    ``(s, s + span]``, ``s + span ≤ last``; None if the run never learned by ``last``.

    >>> import pandas as pd
    >>> counts = [0, 0, 5, 15, 25]  # 10 reaches in each of the windows ending at 4,000 and 5,000
    >>> run = Run(Path("r"), "x", 1000.0 * np.arange(1, 6), pd.DataFrame({REACHES: counts}))
    >>> onset(run, 5000, 2000, 20), onset(run, 5000, 2000, 21), onset(run, 4000, 2000, 20)
    (3000, None, None)
    """
    steps, counts = run.series(REACHES)
    starts = np.arange(0, last - span + 1, 1000, dtype=float)
    if not starts.size:
        return None
    grid = np.concatenate([[0.0], counts])
    before = grid[np.searchsorted(steps, starts, side="right")]
    after = grid[np.searchsorted(steps, starts + span, side="right")]
    hits = np.flatnonzero(after - before >= reaches)
    return int(starts[hits[0]]) if hits.size else None


def state_variance(run: Run, first: int) -> float:
    """Mean of the logged state-variance windows up to step ``first`` (NaN if none)."""
    steps, values = run.series(VARIANCE)
    keep = steps <= first
    return float(values[keep].mean()) if keep.any() else math.nan


def permutation_p(a: Sequence[float], b: Sequence[float], seed: int = 0) -> float:
    """Two-sided permutation test of the difference of means ``mean(a) − mean(b)``: the share of
    relabellings of the pooled values whose difference is at least as far from 0 (all of them up
    to :data:`EXACT_LIMIT`, else that many random ones, ``(1 + count) / (1 + n)``).

    >>> permutation_p([5, 6, 7], [1, 2, 3])  # 2 of the 20 splits are as extreme
    0.1
    >>> permutation_p([1, 2], [1, 2])
    1.0
    """
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    pooled = np.concatenate([x, y])
    n, k = pooled.size, x.size
    observed = abs(x.mean() - y.mean())
    tolerance = 1e-9 * max(1.0, float(np.abs(pooled).max()))
    total = pooled.sum()
    if math.comb(n, k) <= EXACT_LIMIT:
        picks = np.array(list(itertools.combinations(range(n), k)), dtype=np.int64)
        sums = pooled[picks].sum(axis=1)
        diffs = np.abs(sums / k - (total - sums) / (n - k))
        return float(np.mean(diffs >= observed - tolerance))
    rng = np.random.default_rng(seed)
    count = 0
    for _ in range(EXACT_LIMIT // 1000):
        order = rng.permuted(np.tile(np.arange(n), (1000, 1)), axis=1)[:, :k]
        sums = pooled[order].sum(axis=1)
        count += int(np.sum(np.abs(sums / k - (total - sums) / (n - k)) >= observed - tolerance))
    return (1 + count) / (1 + EXACT_LIMIT)


def holm(p_values: dict[str, float]) -> dict[str, float]:
    """Holm's step-down adjusted p-values.

    >>> holm({"a": 0.01, "b": 0.04, "c": 0.03})
    {'a': 0.03, 'c': 0.06, 'b': 0.06}
    """
    ordered = sorted(p_values.items(), key=lambda item: item[1])
    m, running, adjusted = len(ordered), 0.0, {}
    for i, (name, p) in enumerate(ordered):
        running = max(running, min(1.0, round((m - i) * p, 12)))
        adjusted[name] = running
    return adjusted


def fisher_p(learned_a: int, n_a: int, learned_b: int, n_b: int) -> float:
    """Fisher's exact two-sided test on the learned counts.

    >>> round(fisher_p(5, 5, 0, 5), 4)
    0.0079
    """
    from scipy import stats

    table = [[learned_a, n_a - learned_a], [learned_b, n_b - learned_b]]
    return float(stats.fisher_exact(table).pvalue)


@dataclass(frozen=True)
class RunNumbers:
    """One run's numbers at the verdict budget."""

    path: Path
    seed: Any
    onset: int | None
    reaches: float
    metric: float
    state_variance: float


@dataclass(frozen=True)
class Result:
    """One test's row."""

    name: str
    claim: str
    metric: str  # what a and b are, in words
    steps: int
    interim: bool
    a: str
    b: str
    runs_a: list[RunNumbers]
    runs_b: list[RunNumbers]
    reference_learned: tuple[int, int] | None  # (learned, runs); None: no reference needed
    p: float
    fisher: float | None

    @property
    def difference(self) -> float:
        return _mean([r.metric for r in self.runs_a]) - _mean([r.metric for r in self.runs_b])

    @property
    def testable(self) -> bool:
        if self.reference_learned is None:
            return True
        learned, runs = self.reference_learned
        return 2 * learned >= runs


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values))


def _mean_se(values: Sequence[float]) -> tuple[float, float]:
    arr = np.asarray(values, dtype=float)
    se = float(arr.std(ddof=1) / math.sqrt(arr.size)) if arr.size > 1 else 0.0
    return float(arr.mean()), se


def verdict(result: Result, adjusted: float | None) -> str:
    """The plan's word for a test (``adjusted``: its Holm p; None for a secondary test)."""
    if not result.testable:
        return "not testable"
    if result.difference > 0:
        if adjusted is not None and adjusted < 0.05:
            return "reproduced"
        return "consistent"
    if adjusted is not None and adjusted < 0.05 and result.difference < 0:
        return "contradicted"
    return "not reproduced"


def _check_keys(where: str, found: Any, allowed: set[str]) -> None:
    if not isinstance(found, dict):
        raise PlanError(f"{where}: expected a mapping, got {type(found).__name__}")
    unknown = sorted(set(found) - allowed)
    if unknown:
        raise PlanError(
            f"{where}: unknown key {unknown[0]!r}; accepted: {', '.join(sorted(allowed))}"
        )


def load_plan(path: Path) -> dict[str, Any]:
    """The plan file, checked: known keys only, each test with its fields and a known metric."""
    try:
        plan = yaml.safe_load(path.read_text())
    except OSError as error:
        raise PlanError(f"--plan {path}: {error.strerror}") from None
    _check_keys(str(path), plan, PLAN_KEYS)
    for name, test in {**(plan.get("tests") or {}), **(plan.get("comparisons") or {})}.items():
        _check_keys(f"{path}: test {name}", test, TEST_KEYS)
        for key in ("claim", "metric", "steps", "reference", "a", "b"):
            if key not in test:
                raise PlanError(f"{path}: test {name} has no {key!r}")
        if test["metric"] not in METRICS:
            raise PlanError(
                f"{path}: test {name}: unknown metric {test['metric']!r}; "
                f"accepted: {', '.join(METRICS)}"
            )
    for name in plan.get("family", []):
        if name not in plan.get("tests", {}):
            raise PlanError(f"{path}: family names {name!r}, which is not a test")
    return plan


def _runs(globs: Sequence[str], where: str, steps: int) -> list[Run]:
    paths = sorted({p for pattern in globs for p in ROOT.glob(pattern)})
    if not paths:
        raise PlanError(f"{where}: no run folder matches {', '.join(globs)}")
    runs = []
    for path in paths:
        run = load_run(path)
        if not run.steps.size or run.steps[-1] < steps:
            last = int(run.steps[-1]) if run.steps.size else 0
            raise PlanError(
                f"{where}: {path.relative_to(ROOT)} stopped at step {last}, before {steps}"
            )
        runs.append(truncated(run, steps))
    return runs


def evaluate(plan: dict[str, Any], name: str) -> Result:
    """One test of the plan on its runs."""
    test = {**(plan.get("comparisons") or {}), **plan["tests"]}[name]
    steps = int(test["steps"])
    span, needed = int(plan["learned"]["span"]), int(plan["learned"]["reaches"])
    window, first = int(plan["primary_window"]), int(plan["variance_steps"])

    def numbers(run: Run) -> RunNumbers:
        value = (
            reach_rate(run, steps, window)
            if test["metric"] == "reach_rate"
            else state_variance(run, first)
        )
        return RunNumbers(
            path=run.path,
            seed=run.value_of("seed"),
            onset=onset(run, steps, span, needed),
            reaches=reach_count(run, steps),
            metric=value,
            state_variance=state_variance(run, first),
        )

    arms = {}
    for arm in ("a", "b"):
        runs = _runs(test[arm]["runs"], f"test {name} arm {arm}", steps)
        arms[arm] = [numbers(r) for r in runs]
    reference = test["reference"]
    learned: tuple[int, int] | None = None
    if reference in ("a", "b"):
        ref = arms[reference]
        learned = (sum(r.onset is not None for r in ref), len(ref))
    elif reference != "none":
        globs = (plan.get("references") or {}).get(reference)
        if not globs:
            raise PlanError(f"test {name}: reference {reference!r} is not in the plan's references")
        ref = [numbers(r) for r in _runs(globs, f"test {name} reference", steps)]
        learned = (sum(r.onset is not None for r in ref), len(ref))
    fisher = None
    if test["metric"] == "reach_rate":
        la = sum(r.onset is not None for r in arms["a"])
        lb = sum(r.onset is not None for r in arms["b"])
        fisher = fisher_p(la, len(arms["a"]), lb, len(arms["b"]))
    return Result(
        name=name,
        claim=str(test["claim"]),
        metric=(
            f"reach rate, last {window:,}"
            if test["metric"] == "reach_rate"
            else f"state variance, first {first:,}"
        ),
        steps=steps,
        interim=bool(test.get("interim", False)),
        a=str(test["a"]["name"]),
        b=str(test["b"]["name"]),
        runs_a=arms["a"],
        runs_b=arms["b"],
        reference_learned=learned,
        p=permutation_p([r.metric for r in arms["a"]], [r.metric for r in arms["b"]]),
        fisher=fisher,
    )


def _learned(runs: Sequence[RunNumbers]) -> str:
    return f"{sum(r.onset is not None for r in runs)}/{len(runs)}"


def summary_table(results: Sequence[Result], family: Sequence[str], digits: int) -> str:
    """One row per test, with Holm's correction over the family's tests."""
    adjusted = holm({r.name: r.p for r in results if r.name in family})
    lines = [
        "| test | claim | T | metric | a − b | learned a, b | a | b | difference "
        "| permutation p | Holm p | Fisher p | verdict |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in results:
        holm_p = adjusted.get(r.name)
        a_mean, a_se = _mean_se([x.metric for x in r.runs_a])
        b_mean, b_se = _mean_se([x.metric for x in r.runs_b])
        word = verdict(r, holm_p)
        if r.reference_learned is not None and not r.testable:
            word += f" (reference learned {r.reference_learned[0]}/{r.reference_learned[1]})"
        if r.interim:
            word += ", interim"
        lines.append(
            f"| {r.name} | {r.claim} | {r.steps} | {r.metric} | {r.a} − {r.b} | "
            f"{_learned(r.runs_a)}, {_learned(r.runs_b)} | "
            f"{a_mean:.{digits}f} ± {a_se:.{digits}f} | {b_mean:.{digits}f} ± {b_se:.{digits}f} | "
            f"{r.difference:+.{digits}f} | {r.p:.4f} | "
            f"{'–' if holm_p is None else f'{holm_p:.4f}'} | "
            f"{'–' if r.fisher is None else f'{r.fisher:.4f}'} | {word} |"
        )
    return "\n".join(lines)


def seed_table(result: Result, metric: str, digits: int) -> str:
    """One row per run of a test: onset, reaches to T, the metric, the state variance."""
    lines = [
        f"| arm | seed | onset | reaches to {result.steps} | {metric} | state variance |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for arm, runs in ((result.a, result.runs_a), (result.b, result.runs_b)):
        for r in runs:
            start = "–" if r.onset is None else str(r.onset)
            lines.append(
                f"| {arm} | {r.seed} | {start} | {r.reaches:.0f} | {r.metric:.{digits}f} | "
                f"{r.state_variance:.{digits}f} |"
            )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--plan", type=Path, default=PLAN, help="plan file (default: the committed one)"
    )
    parser.add_argument("--tests", nargs="+", default=None, help="only these tests (default: all)")
    parser.add_argument("--seeds", default=None, metavar="TEST", help="one test's table per run")
    parser.add_argument("--digits", type=int, default=3)
    args = parser.parse_args(argv)
    try:
        plan = load_plan(args.plan)
        names = list(plan["tests"])
        comparisons = list(plan.get("comparisons") or {})
        for name in args.tests or []:
            if name not in names:
                parser.error(f"unknown test {name!r}; the plan has: {', '.join(names)}")
        if args.seeds and args.seeds not in names + comparisons:
            parser.error(
                f"unknown test {args.seeds!r}; the plan has: {', '.join(names + comparisons)}"
            )
        if args.seeds:
            result = evaluate(plan, args.seeds)
            metric = {**(plan.get("comparisons") or {}), **plan["tests"]}[args.seeds]["metric"]
            label = (
                f"reaches per 1,000 steps, last {plan['primary_window']}"
                if metric == "reach_rate"
                else f"state variance, first {plan['variance_steps']}"
            )
            print(seed_table(result, label, args.digits))
            return 0
        family = list(plan.get("family", []))
        # Holm covers the whole family even when --tests shows only some of it.
        wanted = args.tests or names
        results = {n: evaluate(plan, n) for n in dict.fromkeys(family + wanted)}
        table = summary_table(
            [results[n] for n in dict.fromkeys(family + wanted)], family, args.digits
        )
        keep = {f"| {n} |" for n in wanted}
        lines = table.splitlines()
        print(
            "\n".join(
                lines[:2] + [line for line in lines[2:] if line.split(" |")[0] + " |" in keep]
            )
        )
    except PlanError as error:
        parser.error(str(error))
    return 0


if __name__ == "__main__":
    sys.exit(main())
