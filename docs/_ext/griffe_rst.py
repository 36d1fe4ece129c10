"""Griffe extension: render this project's Sphinx-flavoured docstrings as Markdown.

The package's docstrings follow SB3 (``:param x:`` fields, ``:class:`` roles, ``>>>`` doctests,
RST simple tables, ``.. code-block::``), but mkdocstrings renders docstring text as Markdown.
Without this, a doctest's output such as ``['a', 'b']`` is read as a Markdown reference link
(an unresolved cross-reference: a warning, so ``mkdocs build --strict`` fails) and tables and
roles come out as raw text. Each object's docstring is rewritten before rendering:

- a doctest block (``>>>`` lines, their ``...`` continuations and output, up to a blank line)
  becomes a fenced ``pycon`` block;
- ``.. code-block:: LANG`` (or ``.. code:: LANG``) with its indented body becomes a fenced block;
- an RST simple table (``=== ===`` rules) becomes a Markdown table;
- a paragraph ending in ``::`` (RST's literal-block marker) ends in ``:``;
- a role such as ``:class:`~pkg.mod.Name``` becomes the code span ``Name`` (``pkg.mod.Name``
  without the ``~``).

The source files are not changed; ``python -m doctest`` and Sphinx still read them as written.
"""

from __future__ import annotations

import re
import textwrap
from typing import Any

import griffe

_ROLE = re.compile(
    r":(?:py:)?(?:class|func|meth|mod|data|attr|obj|exc|const|ref|doc):`(~?)([^`]+)`"
)
_RULE = re.compile(r"^(\s*)(=+)( +=+)+\s*$")
_CODE_BLOCK = re.compile(r"^(\s*)\.\. code(?:-block)?::\s*(\S*)\s*$")


def _role(match: re.Match[str]) -> str:
    tilde, target = match.groups()
    target = re.sub(r"^.*<(.+)>$", r"\1", target)  # :ref:`text <target>` -> target
    if tilde:
        target = target.rsplit(".", 1)[-1]
    return f"`{target}`"


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _table(lines: list[str], start: int) -> tuple[list[str], int] | None:
    """Convert the simple table whose top rule is ``lines[start]``; ``None`` if it is not one."""
    rule = lines[start]
    pad = _RULE.match(rule).group(1)  # type: ignore[union-attr]
    cols = [(m.start(), m.end()) for m in re.finditer(r"=+", rule)]
    rules = [start]
    end = start + 1
    while end < len(lines) and (lines[end].strip() or len(rules) < 3):
        if lines[end].strip() == rule.strip():
            rules.append(end)
        end += 1
    if len(rules) < 2:
        return None
    header_end = rules[1] if len(rules) >= 3 else start
    last = rules[-1]

    def cells(line: str) -> list[str]:
        out = []
        a = 0
        for i in range(len(cols)):
            b = cols[i + 1][0] if i + 1 < len(cols) else len(line)
            while 0 < b < len(line) and line[b - 1] != " " and line[b] != " ":
                b += 1  # a cell that overflows its rule: cut at the next space
            b = max(a, b)
            out.append(line[a:b].strip())
            a = b
        return out

    rows: list[list[str]] = []
    for i in range(header_end + 1, last):
        if not lines[i].strip():
            continue
        parts = cells(lines[i])
        if rows and not parts[0]:  # continuation line of the previous row
            rows[-1] = [f"{p} {q}".strip() for p, q in zip(rows[-1], parts, strict=True)]
        else:
            rows.append(parts)
    header = (
        [
            " ".join(cells(lines[i])[j] for i in range(start + 1, header_end)).strip()
            for j in range(len(cols))
        ]
        if header_end > start
        else [""] * len(cols)
    )
    md = [pad + "| " + " | ".join(h.replace("|", "\\|") for h in header) + " |"]
    md.append(pad + "|" + "|".join("---" for _ in cols) + "|")
    md += [pad + "| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
    return md, last + 1


def to_markdown(text: str) -> str:
    """Rewrite one docstring (see the module docstring)."""
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    in_fence = False
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if stripped.startswith("```"):
            in_fence = not in_fence
            out.append(line)
            i += 1
            continue
        if in_fence:
            out.append(line)
            i += 1
            continue
        if stripped.startswith(">>>"):
            pad = line[: _indent(line)]
            block = []
            while i < len(lines) and lines[i].strip():
                block.append(lines[i][len(pad) :] if lines[i].startswith(pad) else lines[i])
                i += 1
            out += [pad + "```pycon", *(pad + b for b in block), pad + "```"]
            continue
        m = _CODE_BLOCK.match(line)
        if m:
            pad, lang = m.group(1), m.group(2)
            i += 1
            body = []
            while i < len(lines) and (not lines[i].strip() or _indent(lines[i]) > len(pad)):
                body.append(lines[i])
                i += 1
            while body and not body[-1].strip():
                body.pop()
            code = textwrap.dedent("\n".join(body)).strip("\n").splitlines()
            out += [pad + "```" + lang, *(pad + c for c in code), pad + "```", ""]
            continue
        if _RULE.match(line):
            converted = _table(lines, i)
            if converted is not None:
                md, i = converted
                if out and out[-1].strip():
                    out.append("")
                out += md
                continue
        if stripped.endswith("::") and not stripped.startswith(".."):
            # RST's "text::" introduces the indented literal block below: Markdown shows the
            # indented block as code already, so keep "text:" (a lone "::" disappears).
            line = line.rstrip()[:-1] if stripped != "::" else ""
        out.append(_ROLE.sub(_role, line))
        i += 1
    return "\n".join(out)


class SphinxToMarkdown(griffe.Extension):
    """Rewrite every docstring with :func:`to_markdown` once it is loaded."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = to_markdown(obj.docstring.value)
