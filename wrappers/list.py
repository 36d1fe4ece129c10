"""``python -m wrappers.list``: every task name, base task, reset period, penalty and shapes.

Usage::

    python -m wrappers.list                 # aligned table of every make_env name
    python -m wrappers.list --filter Ant    # names containing "Ant" (case-insensitive)
    python -m wrappers.list --json          # the rows of wrappers.list_tasks() as JSON

An unknown option prints one line to stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from wrappers.registry import list_tasks

__all__ = ["format_table", "main"]

_COLUMNS = (
    ("name", "name"),
    ("base_task", "base task"),
    ("reset_period", "reset period"),
    ("reset_penalty", "reset penalty"),
    ("observation_shape", "observation"),
    ("action_shape", "action"),
    ("paper_name", "paper name"),
)


def _cell(key: str, value: Any) -> str:
    if key == "reset_period":
        return "none" if value is None else str(value)
    if key == "reset_penalty":
        return f"{value:g}"
    if isinstance(value, dict):
        return ", ".join(f"{k}={_cell(key, v)}" for k, v in value.items())
    if isinstance(value, tuple):
        return "(" + ", ".join(str(v) for v in value) + ("," if len(value) == 1 else "") + ")"
    return "" if value is None else str(value)


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """The rows of :func:`wrappers.list_tasks` as a plain table with aligned columns.

    >>> print(format_table([{"name": "X-reset", "base_task": "X-v5", "reset_period": 50,
    ...     "reset_penalty": 0.0, "observation_shape": (3,), "action_shape": (1,),
    ...     "paper_name": "x"}]))
    name     base task  reset period  reset penalty  observation  action  paper name
    X-reset  X-v5       50            0              (3,)         (1,)    x
    """
    table = [[title for _, title in _COLUMNS]]
    table += [[_cell(key, row.get(key)) for key, _ in _COLUMNS] for row in rows]
    widths = [max(len(line[i]) for line in table) for i in range(len(_COLUMNS))]
    return "\n".join(
        "  ".join(cell.ljust(width) for cell, width in zip(line, widths, strict=True)).rstrip()
        for line in table
    )


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m wrappers.list``; returns the exit status."""
    parser = _Parser(
        prog="python -m wrappers.list",
        description="List every continuing task that wrappers.make_env accepts.",
    )
    parser.add_argument("--filter", metavar="TEXT", help="only names containing TEXT")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = parser.parse_args(argv)
    rows = list_tasks(args.filter)
    if not rows:
        print(f"no task name contains {args.filter!r}", file=sys.stderr)
        return 1
    try:
        print(json.dumps(rows, indent=2) if args.json else format_table(rows))
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. piped into `head`
        sys.stderr.close()
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
