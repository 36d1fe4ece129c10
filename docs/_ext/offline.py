"""MkDocs hooks: a site that works without a network.

- Equations are rendered at build time: ``pymdownx.arithmatex`` (generic mode) leaves
  ``<span class="arithmatex">\\( … \\)</span>`` and ``<div class="arithmatex">\\[ … \\]</div>``,
  which a browser shows as raw TeX unless a script such as MathJax (usually from a CDN)
  typesets it. :func:`on_page_content` turns each into MathML with ``latex2mathml`` (pure
  Python, from PyPI), which every current browser draws natively: no script, no font download.
  A formula that does not convert fails the build, naming the page.
- :func:`on_post_build` fails the build if a built page or stylesheet still loads anything
  from another host (a script, a stylesheet, a font, an image, a preconnect), so a CDN that
  creeps back in (a theme option, a plugin) is caught by ``mkdocs build --strict`` in CI.
  Plain links to other sites (``<a href="https://...">``) are fine: they are not needed to
  read the page.
"""

from __future__ import annotations

import html
import re
from pathlib import Path
from typing import Any

_MATH = re.compile(
    r'<(?P<tag>span|div) class="arithmatex">(?P<tex>.*?)</(?P=tag)>', flags=re.DOTALL
)
_DELIMITERS = {"span": ("\\(", "\\)"), "div": ("\\[", "\\]")}
#: Tags and attributes through which a page loads something (``<a href>`` only links).
_LOADS = re.compile(
    r"<(?:script|img|iframe|source|video|audio|embed)\b[^>]*?\bsrc=[\"']?(?P<src>(?:https?:)?//[^\"'\s>]+)"
    r"|<link\b[^>]*?\bhref=[\"']?(?P<href>(?:https?:)?//[^\"'\s>]+)"
    r"|@import\s+(?:url\()?[\"']?(?P<imp>(?:https?:)?//[^\"')\s]+)"
    r"|url\([\"']?(?P<url>(?:https?:)?//[^\"')\s]+)",
    flags=re.IGNORECASE,
)


def tex_to_mathml(tex: str, display: bool) -> str:
    """One formula (without its ``\\( \\)`` or ``\\[ \\]``) as a MathML ``<math>`` element.

    :raises ValueError: for TeX that latex2mathml cannot read, or a command it does not know
        (it would print the command's name in the formula).
    """
    from latex2mathml.converter import convert

    mathml = str(convert(tex.strip(), display="block" if display else "inline"))
    unknown = re.search(r">(\\[A-Za-z]+)<", mathml)
    if unknown:
        raise ValueError(f"latex2mathml does not know {unknown.group(1)}")
    return mathml


def render_math(page_html: str, where: str = "a page") -> str:
    """Replace every arithmatex span and div of ``page_html`` by its MathML (same wrapper)."""

    def render(match: re.Match[str]) -> str:
        tag = match.group("tag")
        tex = html.unescape(match.group("tex")).strip()
        start, end = _DELIMITERS[tag]
        if tex.startswith(start) and tex.endswith(end):
            tex = tex[len(start) : -len(end)]
        try:
            mathml = tex_to_mathml(tex, display=tag == "div")
        except Exception as exc:
            raise ValueError(f"{where}: cannot render the formula {tex!r} ({exc})") from exc
        return f'<{tag} class="arithmatex">{mathml}</{tag}>'

    return _MATH.sub(render, page_html)


def external_loads(text: str) -> list[str]:
    """The URLs on another host that an HTML page or a stylesheet loads."""
    return [next(g for g in m.groups() if g) for m in _LOADS.finditer(text)]


def on_page_content(page_html: str, page: Any, **kwargs: Any) -> str:
    """MathML instead of raw TeX (see the module docstring)."""
    return render_math(page_html, where=str(page.file.src_path))


def on_post_build(config: Any, **kwargs: Any) -> None:
    """Fail the build if a built page or stylesheet loads anything from the network."""
    site = Path(config["site_dir"])
    found = []
    for path in sorted(site.rglob("*")):
        if path.suffix not in (".html", ".css") or not path.is_file():
            continue
        for url in external_loads(path.read_text(encoding="utf-8", errors="replace")):
            found.append(f"{path.relative_to(site)}: {url}")
    if found:
        raise ValueError(
            f"the site loads {len(found)} resource(s) from the network, it must work offline: "
            + "; ".join(found[:5])
        )
