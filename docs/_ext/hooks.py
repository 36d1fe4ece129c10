"""MkDocs hooks: parts of the pages that are generated from the code at build time.

A page asks for a generated part with an HTML comment on a line of its own:

- ``<!-- generated: task-table -->``: a Markdown table of every :func:`wrappers.make_env` name
  (from :func:`wrappers.list_tasks`), so the tasks page never lists a task that does not exist
  or misses one that does;
- ``<!-- generated: task-spaces -->``: the task families grouped by action and observation space;
- ``<!-- generated: wrappers-list -->``: the output of ``python -m wrappers.list``;
- ``<!-- generated: task-modules -->``: a mkdocstrings section per module of ``wrappers/tasks``
  (the module docstring is each task family's documentation);
- ``<!-- generated: include FILE -->``: a Markdown file of the repository, such as
  ``benchmarks.md``, with its headings one level down (measured tables live in one place);
- ``<!-- generated: api PACKAGE [--rooms] [FIRST ...] -->``: a mkdocstrings section per module of
  ``PACKAGE`` (with ``--rooms``, of its sub-packages too, as ``ROOM.NAME``; the ``FIRST`` ones in
  that order, then the others sorted), so that a module that lands is in the API reference
  without an edit here.

Modules are found on disk (``PACKAGE/*.py``), so a fresh clone documents exactly what is
committed.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:  # document this checkout, not another installed copy
    sys.path.insert(0, str(ROOT))
_MARKER = re.compile(r"^<!-- generated: (?P<what>[\w-]+)(?P<args>[^>]*)-->\s*$", re.MULTILINE)


def modules(package: str, rooms: bool = False) -> list[str]:
    """Public modules of a package folder: ``PACKAGE/NAME.py`` as ``NAME``; with ``rooms``, those
    of its sub-packages too, ``PACKAGE/ROOM/NAME.py`` as ``ROOM.NAME``; none with a leading
    ``_``."""
    folder = ROOT / package.replace(".", "/")
    found = []
    for path in folder.rglob("*.py") if rooms else folder.glob("*.py"):
        parts = path.relative_to(folder).with_suffix("").parts
        if not any(part.startswith("_") for part in parts):
            found.append(".".join(parts))
    return sorted(found)


def _task_table() -> str:
    from wrappers import list_tasks

    lines = [
        "| name | paper name | from | time-based reset every | reset penalty "
        "| observation | action |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in list_tasks():
        period = row["reset_period"]
        obs = row["observation_shape"]
        if isinstance(obs, dict):
            obs = ", ".join(f"{k} {v}" for k, v in obs.items())
        lines.append(
            f"| `{row['name']}` | {row['paper_name']} | {row['base_task']} "
            f"| {'never' if period is None else f'{period} steps'} | {row['reset_penalty']:g} "
            f"| {obs} | {row['action_shape']} |"
        )
    return "\n".join(lines)


def _task_spaces() -> str:
    """Task families grouped by their spaces (the "Can I use?" table of the tasks page)."""
    from wrappers import list_tasks

    groups: dict[tuple[str, str], list[str]] = {}
    for row in list_tasks():
        if row["reset_period"] is None:
            continue  # the -noreset twin has the same spaces
        obs = row["observation_shape"]
        kind = f"`Dict` ({', '.join(obs)})" if isinstance(obs, dict) else "`Box`"
        groups.setdefault(("`Box`", kind), []).append(row["name"].removesuffix("-reset"))
    lines = ["| tasks | action | observation |", "| --- | --- | --- |"]
    for (act, obs), names in groups.items():
        dmc = [n for n in names if n.startswith("DMC-")]
        shown = [f"`{n}`" for n in names if n not in dmc]
        if dmc:
            shown.append(f"`DMC-<domain>-<task>` ({len(dmc)} tasks)")
        lines.append(f"| {', '.join(shown)} | {act} | {obs} |")
    return "\n".join(lines)


def _wrappers_list() -> str:
    from wrappers import list_tasks
    from wrappers.list import format_table

    return "```text\n$ python -m wrappers.list\n" + format_table(list_tasks()) + "\n```"


def _directive(path: str, heading_level: int, **options: Any) -> str:
    opts = "".join(
        f"\n      {k}: {str(v).lower() if isinstance(v, bool) else v}" for k, v in options.items()
    )
    return f"::: {path}\n    options:\n      heading_level: {heading_level}{opts}\n"


def _included_link(match: re.Match[str]) -> str:
    """A link of an included file, seen from a page at the top of ``docs/``."""
    text, target = match.group(1), match.group(2)
    if target.startswith(("http://", "https://", "#")):
        return match.group(0)
    if target.startswith("docs/"):
        return f"[{text}]({target.removeprefix('docs/')})"
    return text


def _include(name: str) -> str:
    """A Markdown file of the repository (e.g. ``benchmarks.md``) inside a page: its title
    dropped, its headings one level down, links into ``docs/`` made relative to the docs (the
    including page is at the top of ``docs/``), anchors within the file kept, and links that
    leave the docs turned into plain text."""
    path = ROOT / name
    if not path.is_file():
        return f"`{name}` is not in this checkout."
    lines = path.read_text(encoding="utf-8").splitlines()
    if lines and lines[0].startswith("# "):
        lines = lines[1:]
    out, fence = [], False
    for line in lines:
        if line.lstrip().startswith("```"):
            fence = not fence
        elif not fence:
            line = re.sub(r"^(#{1,5}) ", r"#\1 ", line)
            line = re.sub(r"\[([^\]]+)\]\(([^)]*)\)", _included_link, line)
        out.append(line)
    return "\n".join(out)


def _task_modules() -> str:
    return "\n".join(_directive(f"wrappers.tasks.{m}", 3) for m in modules("wrappers.tasks"))


def _api(args: list[str]) -> str:
    rooms = "--rooms" in args
    package, *first = [a for a in args if a != "--rooms"]
    found = modules(package, rooms)
    order = [m for m in first if m in found] + [m for m in found if m not in first]
    return "\n".join(_directive(f"{package}.{m}", 2) for m in order)


def on_page_markdown(markdown: str, **kwargs: Any) -> str:
    """Replace each ``<!-- generated: ... -->`` marker by its generated Markdown."""
    os.environ.setdefault("MUJOCO_GL", "egl")

    def render(match: re.Match[str]) -> str:
        what, args = match.group("what"), match.group("args").split()
        if what == "task-table":
            return _task_table()
        if what == "task-spaces":
            return _task_spaces()
        if what == "wrappers-list":
            return _wrappers_list()
        if what == "task-modules":
            return _task_modules()
        if what == "api":
            return _api(args)
        if what == "include":
            return _include(args[0])
        raise ValueError(f"unknown generated part {what!r} in the docs")

    return _MARKER.sub(render, markdown)
