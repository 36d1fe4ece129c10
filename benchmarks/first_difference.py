"""The first logged step at which two sets of runs of the same seeds stop being the same numbers.

    python benchmarks/first_difference.py \\
        results/r_bar_variance_ReacherNoReset-medium-authors_code \\
        results/r_bar_variance_ReacherNoReset-paper-authors_code --seeds 0 1 2 3 4

For each ``{setting}/seed_{n}`` folder that both ``A`` and ``B`` hold, the two ``progress.csv``
files are compared row by row at the steps both logged (``time/total_timesteps``) on the average
reward, the state variance and the goal reaches (exact float equality: a run that repeats
another on the same CPU repeats it bit for bit). One row per run: the steps compared and the
first step whose numbers differ ("–": none differ, the runs are the same so far). Exit status 2
with one line when the folders share no run.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

STEP = "time/total_timesteps"
COMPARED = ("continuing/avg_reward", "continuing/state_variance", "continuing/goal_reaches")


def first_difference(a: pd.DataFrame, b: pd.DataFrame) -> tuple[int, int | None]:
    """``(steps compared, first step that differs or None)`` of two ``progress.csv`` tables.

    >>> x = pd.DataFrame({STEP: [1000, 2000, 3000], COMPARED[0]: [0.0, 0.1, 0.2]})
    >>> first_difference(x, x.assign(**{COMPARED[0]: [0.0, 0.1, 0.3]}))
    (3, 3000)
    >>> first_difference(x, x.iloc[:2])
    (2, None)
    """
    a, b = a.drop_duplicates(STEP, keep="last"), b.drop_duplicates(STEP, keep="last")
    merged = a.merge(b, on=STEP, suffixes=("_a", "_b")).sort_values(STEP)
    columns = [c for c in COMPARED if f"{c}_a" in merged and f"{c}_b" in merged]
    for _, row in merged.iterrows():
        if any(row[f"{c}_a"] != row[f"{c}_b"] for c in columns):
            return len(merged), int(row[STEP])
    return len(merged), None


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("a", type=Path, help="a folder of {setting}/seed_{n} run folders")
    parser.add_argument("b", type=Path, help="another, with runs of the same seeds")
    parser.add_argument("--seeds", type=int, nargs="+", default=None, help="only these seeds")
    args = parser.parse_args(argv)
    pairs = []
    for run in sorted(args.a.glob("*/seed_*")):
        other = args.b / run.parent.name / run.name
        seed = int(run.name.removeprefix("seed_"))
        both = (other / "progress.csv").is_file() and (run / "progress.csv").is_file()
        if both and (args.seeds is None or seed in args.seeds):
            pairs.append((run.parent.name, seed, run, other))
    if not pairs:
        parser.error(
            f"{args.a} and {args.b} share no {{setting}}/seed_N run folder with a progress.csv"
        )
    print("| setting | seed | steps compared | first step that differs |")
    print("| --- | --- | ---: | ---: |")
    for setting, seed, run, other in pairs:
        n, step = first_difference(
            pd.read_csv(run / "progress.csv"), pd.read_csv(other / "progress.csv")
        )
        print(f"| {setting} | {seed} | {n} | {'–' if step is None else step} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
