"""Goal reaches per window of a run, and its learning onset under the analysis plan.

    python benchmarks/reach_windows.py results/authors_reference/ReacherNoReset-v5-reset/seed_1
    python benchmarks/reach_windows.py RUN_DIR --every 10000 --to 300000

From the running count ``continuing/goal_reaches`` of ``RUN_DIR/progress.csv``: one row per
``--every``-step window up to ``--to`` (default: the run's last logged step), then the run's
onset by the plan's rule (``docs/analysis_plan.md``: the first step of the first 20,000-step span
with at least 200 reaches, ``benchmarks/analysis_plan.yml``'s ``learned``) and its reaches to the
end. Exit status 2 with one line for a folder without ``progress.csv`` or a bad window.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import yaml
from verdicts import PLAN, onset, reach_count

from sb3_continuing.experiments.plot import load_run, truncated


def windows(run_dir: Path, every: int, last: int | None) -> tuple[list[tuple[int, int]], int]:
    """``([(window end, reaches in it)...], last step)`` of a run folder."""
    run = load_run(run_dir)
    end = int(run.steps[-1]) if last is None else last
    rows = []
    for stop in range(every, end + 1, every):
        rows.append((stop, int(reach_count(run, stop) - reach_count(run, stop - every))))
    return rows, end


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run_dir", type=Path, help="a run folder with a progress.csv")
    parser.add_argument("--every", type=int, default=10_000, help="window length in steps")
    parser.add_argument("--to", type=int, default=None, help="last step (default: the run's)")
    args = parser.parse_args(argv)
    if not (args.run_dir / "progress.csv").is_file():
        parser.error(f"{args.run_dir} has no progress.csv (is it a run folder?)")
    if args.every <= 0 or (args.to is not None and args.to < args.every):
        parser.error(f"--every must be positive and at most --to, got {args.every} and {args.to}")
    rows, end = windows(args.run_dir, args.every, args.to)
    learned = yaml.safe_load(PLAN.read_text())["learned"]
    run = truncated(load_run(args.run_dir), end)
    start = onset(run, end, int(learned["span"]), int(learned["reaches"]))
    print(f"| steps | goal reaches in the {args.every}-step window |")
    print("| --- | ---: |")
    for stop, reaches in rows:
        print(f"| {stop - args.every:,}–{stop:,} | {reaches} |")
    print(
        f"reaches to {end:,}: {int(reach_count(run, end))}; onset (the plan's rule): "
        f"{'none by ' + f'{end:,}' if start is None else f'{start:,}'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
