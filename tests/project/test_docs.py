"""Every code example of the documentation runs, and the docs tooling does what it says.

- Each ``python`` block of ``docs/**/*.md`` and ``README.md`` runs, the blocks of a page in
  order in one namespace (like a notebook), in a temporary folder, with ``learn()`` cut to
  ``LEARN_CAP`` steps: a page shows the real call (``model.learn(1_000_000)``), the test runs
  it small.
- Each command of a ``bash`` block is checked without running it: ``python -m MODULE ...`` and
  ``python examples/X.py ...`` are parsed by the command's own ``argparse`` parser (so a renamed
  flag fails here), ``make TARGET`` must be a Makefile target, other tools must be installed.
- A block opts out only with a visible marker on the line above it,
  ``<!-- docs-test: skip: REASON -->``; ``<!-- docs-test: storage: REASON -->`` runs the block
  with its PostgreSQL URL replaced by a reachable storage (SQLite if no server answers).
- Every docstring example (``>>>``) of ``sb3_continuing`` and ``wrappers`` runs as a doctest:
  the API reference shows them.
"""

from __future__ import annotations

import argparse
import doctest
import importlib
import importlib.util
import os
import re
import runpy
import shlex
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
LEARN_CAP = 120  # steps of every learn() call of a docs example
PAGES = sorted(p for p in DOCS.rglob("*.md"))
README = ROOT / "README.md"
# Pages whose code blocks are run or checked: the docs and README (which shows the same API).
EXAMPLE_PAGES = [*PAGES, README] if README.is_file() else PAGES
_FENCE = re.compile(r"^(?P<indent> *)```(?P<lang>[\w-]*)\s*$")
_MARKER = re.compile(r"^<!-- docs-test: (?P<kind>[\w-]+): (?P<reason>.*?) -->\s*$")


@dataclass
class Block:
    page: Path
    line: int  # 1-based line of the opening fence
    lang: str
    code: str
    marker: str | None  # "skip", "storage" or None
    reason: str

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def parse_blocks(page: Path) -> list[Block]:
    """Fenced code blocks of a Markdown page, with the docs-test marker just above each."""
    lines = page.read_text(encoding="utf-8").splitlines()
    blocks: list[Block] = []
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, lang = len(m.group("indent")), m.group("lang")
        start = i
        body = []
        i += 1
        while i < len(lines) and lines[i].strip() != "```":
            body.append(lines[i][indent:])
            i += 1
        above = lines[start - 1] if start > 0 else ""
        mark = _MARKER.match(above)
        blocks.append(
            Block(
                page=page,
                line=start + 1,
                lang=lang,
                code="\n".join(body) + "\n",
                marker=mark.group("kind") if mark else None,
                reason=mark.group("reason").strip() if mark else "",
            )
        )
        i += 1
    return blocks


def _page_id(page: Path) -> str:
    return str(page.relative_to(DOCS if page.is_relative_to(DOCS) else ROOT))


# ------------------------------------------------------------------------ the parser itself
def test_parse_blocks_reads_fences_and_markers(tmp_path: Path) -> None:
    page = tmp_path / "p.md"
    page.write_text(
        "text\n```python\nx = 1\n```\n\n<!-- docs-test: skip: needs a GPU -->\n```bash\n"
        "make demo\n```\n  ```python\n  y = 2\n  ```\n"
    )
    blocks = parse_blocks(page)
    assert [(b.lang, b.code, b.marker, b.reason, b.line) for b in blocks] == [
        ("python", "x = 1\n", None, "", 2),
        ("bash", "make demo\n", "skip", "needs a GPU", 7),
        ("python", "y = 2\n", None, "", 10),
    ]


def test_every_marker_is_known_and_gives_a_reason() -> None:
    for page in EXAMPLE_PAGES:
        text = page.read_text(encoding="utf-8")
        for line in text.splitlines():
            if "docs-test" in line:
                m = _MARKER.match(line)
                assert m, f"{page}: malformed marker {line!r} (<!-- docs-test: KIND: REASON -->)"
                assert m.group("kind") in ("skip", "storage"), f"{page}: unknown marker {line!r}"
                assert len(m.group("reason").strip()) >= 10, f"{page}: say why: {line!r}"
        for block in parse_blocks(page):
            assert block.lang, f"{block.where}: a fenced block needs a language (python, bash...)"


# ------------------------------------------------------------------------ python blocks
def _storage_url(tmp_path: Path) -> str:
    url = os.environ.get("SB3C_POSTGRES_URL", "postgresql://sb3c:sb3c@127.0.0.1:5432/sb3c")
    try:
        import psycopg2

        psycopg2.connect(
            re.sub(r"^postgresql\+\w+://", "postgresql://", url), connect_timeout=2
        ).close()
        # SQLAlchemy 2.1 maps a bare postgresql:// to psycopg 3; the dependency is psycopg2.
        return re.sub(r"^postgresql://", "postgresql+psycopg2://", url)
    except Exception:
        return f"sqlite:///{tmp_path / 'docs_study.db'}"


@pytest.fixture
def capped_learn(monkeypatch: pytest.MonkeyPatch) -> None:
    """Cut every off-policy ``learn()`` to LEARN_CAP steps (SAC and ContinuingSAC go through it),
    and a population's ``learn()`` too."""
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    from sb3_continuing.population.population import ContinuingSACPopulation

    for cls in (OffPolicyAlgorithm, ContinuingSACPopulation):
        original = cls.learn

        def learn(
            self: Any, total_timesteps: int, *args: Any, _original: Any = original, **kwargs: Any
        ) -> Any:
            return _original(self, min(int(total_timesteps), LEARN_CAP), *args, **kwargs)

        monkeypatch.setattr(cls, "learn", learn)


@pytest.mark.parametrize(
    "page",
    [p for p in EXAMPLE_PAGES if any(b.lang == "python" for b in parse_blocks(p))],
    ids=_page_id,
)
@pytest.mark.usefixtures("capped_learn")
def test_python_blocks_run(
    page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: Any
) -> None:
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, Any] = {"__name__": "__docs__"}
    for block in parse_blocks(page):
        if block.lang != "python" or block.marker == "skip":
            continue
        code = block.code
        if block.marker == "storage":
            code = re.sub(r"postgresql(\+\w+)?://[^\"'\s]+", _storage_url(tmp_path), code)
        exec(compile(code, block.where, "exec"), namespace)  # the docs' own examples
    capsys.readouterr()


def test_learn_cap_applies(capped_learn: None) -> None:
    from sb3_continuing import ContinuingSAC, make_env

    model = ContinuingSAC(
        "MlpPolicy",
        make_env("ContinuingReacher-noreset"),
        learning_starts=1000,
        log_interval_steps=100,
    )
    model.learn(1_000_000)
    assert model.num_timesteps == LEARN_CAP


# ------------------------------------------------------------------------ bash blocks
class _Parsed(BaseException):
    """Raised by the patched parser once a command line has been parsed (stops the command)."""


def _commands(code: str) -> list[list[str]]:
    joined = re.sub(r"\\\n\s*", " ", code)
    out = []
    for line in joined.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        out.append(shlex.split(line, comments=True))
    return out


_NOT_CHECKED = {"sudo", "pip", "git", "cd", "apt-get", "export"}


def _check_argparse(target: str, argv: list[str], run: Any) -> None:
    original = argparse.ArgumentParser.parse_args

    def parse_args(self: argparse.ArgumentParser, args: Any = None, namespace: Any = None) -> Any:
        original(self, args, namespace)
        raise _Parsed

    old_argv = sys.argv
    argparse.ArgumentParser.parse_args = parse_args  # type: ignore[method-assign]
    sys.argv = [target, *argv]
    try:
        with pytest.raises(_Parsed):
            run()
    except SystemExit as exc:  # argparse refused the documented flags
        raise AssertionError(f"`{target} {shlex.join(argv)}` is refused ({exc})") from exc
    finally:
        argparse.ArgumentParser.parse_args = original  # type: ignore[method-assign]
        sys.argv = old_argv


def _make_targets() -> set[str]:
    text = (ROOT / "Makefile").read_text()
    return set(re.findall(r"^([\w-]+):", text, flags=re.MULTILINE))


def _require_argparse(source: Path) -> None:
    """The check runs the command until it has parsed its arguments: a command that does not
    parse them with argparse would run for real, so it cannot be checked (or documented)."""
    text = source.read_text(encoding="utf-8")
    assert re.search(r"ArgumentParser|\bparse_args\(|import main\b", text), (
        f"{source.name} does not parse its command line with argparse: "
        "the docs test cannot check its flags without running it"
    )


def _run_script(script: Path) -> None:
    """Run ``script`` as ``python script`` does: its folder first on ``sys.path``."""
    sys.path.insert(0, str(script.parent))
    try:
        runpy.run_path(str(script), run_name="__main__")
    finally:
        sys.path.remove(str(script.parent))


def check_command(argv: list[str]) -> None:
    """Check one documented command without running it (see the module docstring)."""
    exe, rest = argv[0], argv[1:]
    if exe in _NOT_CHECKED:
        return
    if exe == "make":
        missing = [t for t in rest if not t.startswith("-") and t not in _make_targets()]
        assert not missing, f"no Makefile target {missing}"
        return
    if exe in ("python", "python3"):
        if rest[:1] == ["-m"]:
            module, args = rest[1], rest[2:]
            spec = importlib.util.find_spec(module)
            assert spec is not None, f"no module {module}"
            source = Path(str(spec.origin))
            if source.name == "__init__.py":
                source = source.with_name("__main__.py")
            _require_argparse(source)
            _check_argparse(
                module, args, lambda: runpy.run_module(module, run_name="__main__", alter_sys=True)
            )
            return
        script = ROOT / rest[0]
        assert script.is_file(), f"no script {rest[0]}"
        _require_argparse(script)
        _check_argparse(rest[0], rest[1:], lambda: _run_script(script))
        return
    venv_bin = Path(sys.executable).parent
    if exe.startswith(".venv/bin/"):  # `make install`'s environment: this one's scripts
        exe = exe.removeprefix(".venv/bin/")
        assert (venv_bin / exe).exists(), f"{exe} is not installed in this environment"
        return
    assert (venv_bin / exe).exists() or shutil.which(exe), f"{exe} is not installed"


def test_check_command_catches_a_bad_flag() -> None:
    check_command(["python", "-m", "wrappers.list", "--filter", "Ant"])
    with pytest.raises(AssertionError, match="refused"):
        check_command(["python", "-m", "wrappers.list", "--no-such-flag"])
    with pytest.raises(AssertionError, match="no Makefile target"):
        check_command(["make", "no-such-target"])
    with pytest.raises(AssertionError, match="not installed"):
        check_command(["surely-not-a-tool-sb3c"])
    check_command([".venv/bin/tensorboard", "--logdir", "runs"])
    with pytest.raises(AssertionError, match="not installed in this environment"):
        check_command([".venv/bin/surely-not-a-tool-sb3c"])
    with pytest.raises(AssertionError, match="no module"):
        check_command(["python", "-m", "sb3_continuing.no_such_module"])


def test_check_command_does_not_run_a_script_without_argparse(tmp_path: Path) -> None:
    script = tmp_path / "side_effect.py"
    marker = tmp_path / "ran"
    script.write_text(f"import pathlib\npathlib.Path({str(marker)!r}).write_text('x')\n")
    with pytest.raises(AssertionError, match="does not parse its command line"):
        check_command(["python", str(script)])
    assert not marker.exists()


@pytest.mark.parametrize(
    "page",
    [p for p in EXAMPLE_PAGES if any(b.lang == "bash" for b in parse_blocks(p))],
    ids=_page_id,
)
@pytest.mark.filterwarnings(
    "ignore:.*found in sys.modules:RuntimeWarning"
)  # runpy of a loaded module
def test_bash_commands_are_valid(page: Path, capsys: Any) -> None:
    for block in parse_blocks(page):
        if block.lang != "bash" or block.marker == "skip":
            continue
        for argv in _commands(block.code):
            try:
                check_command(argv)
            except AssertionError as exc:
                raise AssertionError(f"{block.where}: {exc}") from exc
    capsys.readouterr()


# ------------------------------------------------------------------------ site structure
def _nav_files(nav: Any) -> list[str]:
    if isinstance(nav, str):
        return [nav]
    if isinstance(nav, list):
        return [f for item in nav for f in _nav_files(item)]
    if isinstance(nav, dict):
        return [f for v in nav.values() for f in _nav_files(v)]
    return []


def _mkdocs_config() -> Any:
    class Loader(yaml.SafeLoader):
        pass

    # mkdocs.yml may use python-specific tags (e.g. !!python/name for pymdownx); ignore them.
    Loader.add_multi_constructor("tag:yaml.org,2002:python/", lambda *_: None)
    return yaml.load((ROOT / "mkdocs.yml").read_text(), Loader=Loader)


def test_every_page_is_in_the_nav_and_every_nav_entry_exists() -> None:
    config = _mkdocs_config()
    in_nav = set(_nav_files(config["nav"]))
    on_disk = {str(p.relative_to(DOCS)) for p in PAGES if "_ext" not in p.parts}
    assert on_disk - in_nav == set(), "pages missing from mkdocs.yml nav"
    assert in_nav - on_disk == set(), "nav entries without a page"


def test_continuing_sac_parameters_are_documented() -> None:
    import inspect

    from stable_baselines3 import SAC

    from sb3_continuing import ContinuingSAC

    text = (DOCS / "continuing_sac.md").read_text()
    table = text.split("## Parameters", 1)[1].split("\n\n")[2]  # the table after the intro
    documented = set(re.findall(r"^\| `(\w+)` \|", table, flags=re.MULTILINE))
    signature = set(inspect.signature(ContinuingSAC.__init__).parameters)
    new = signature - set(inspect.signature(SAC.__init__).parameters)
    assert documented - signature == set(), "documented parameters that ContinuingSAC lacks"
    core = {"r_bar_step_size", "r_bar_estimator", "log_interval_steps", "critic_learning_rate"}
    assert core <= documented
    # Every keyword that ContinuingSAC adds to SAC's is documented on some page.
    pages = "".join(p.read_text() for p in PAGES)
    undocumented = sorted(k for k in new - {"_init_setup_model"} if f"`{k}`" not in pages)
    assert undocumented == [], "ContinuingSAC keywords that no docs page mentions"


# ------------------------------------------------------------------------ griffe extension
def _griffe_rst() -> Any:
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        return importlib.import_module("griffe_rst")
    finally:
        sys.path.pop(0)


def test_docstring_rewrite_fences_doctests_and_converts_roles_and_tables() -> None:
    to_markdown = _griffe_rst().to_markdown
    text = (
        "See :class:`~pkg.mod.Name` and :func:`pkg.f`.\n"
        "\n"
        ">>> sorted({'b': 1, 'a': 2})\n"
        "['a', 'b']\n"
        "\n"
        "===== =========\n"
        "key   value\n"
        "===== =========\n"
        "``a`` first row\n"
        "      continued\n"
        "``bb`` second\n"
        "===== =========\n"
        "\n"
        ".. code-block:: bash\n"
        "\n"
        "    make demo\n"
        "\n"
        "Usage::\n"
        "\n"
        "    python -m wrappers.list\n"
    )
    assert to_markdown(text).splitlines() == [
        "See `Name` and `pkg.f`.",
        "",
        "```pycon",
        ">>> sorted({'b': 1, 'a': 2})",
        "['a', 'b']",
        "```",
        "",
        "| key | value |",
        "|---|---|",
        "| ``a`` | first row continued |",
        "| ``bb`` | second |",
        "",
        "```bash",
        "make demo",
        "```",
        "",
        "Usage:",
        "",
        "    python -m wrappers.list",
    ]


def test_hooks_generate_tables_and_api_sections(monkeypatch: pytest.MonkeyPatch) -> None:
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        hooks = importlib.import_module("hooks")
    finally:
        sys.path.pop(0)
    import wrappers

    rows = [
        {"name": "A-noreset", "paper_name": "a", "base_task": "A-v5", "reset_period": None,
         "reset_penalty": 50.0, "observation_shape": (3,), "action_shape": (1,)},
        {"name": "A-reset", "paper_name": "a", "base_task": "A-v5", "reset_period": 1000,
         "reset_penalty": 50.0, "observation_shape": (3,), "action_shape": (1,)},
        {"name": "B-reset", "paper_name": "b", "base_task": "B-v1", "reset_period": 50,
         "reset_penalty": 0.0, "observation_shape": {"image": (8, 8, 3), "proprio": (4,)},
         "action_shape": (2,)},
    ]  # fmt: skip
    monkeypatch.setattr(wrappers, "list_tasks", lambda pattern=None: rows)
    md = hooks.on_page_markdown("x\n<!-- generated: task-table -->\ny\n")
    assert "| `A-noreset` | a | A-v5 | never | 50 | (3,) | (1,) |" in md
    assert "| `A-reset` | a | A-v5 | 1000 steps | 50 | (3,) | (1,) |" in md
    assert "| `B-reset` | b | B-v1 | 50 steps | 0 | image (8, 8, 3), proprio (4,) | (2,) |" in md
    assert md.startswith("x\n| name |")
    assert md.endswith("|\ny\n")
    spaces = hooks.on_page_markdown("<!-- generated: task-spaces -->\n")
    assert "| `A` | `Box` | `Box` |" in spaces
    assert "| `B` | `Box` | `Dict` (image, proprio) |" in spaces
    api = hooks.on_page_markdown("<!-- generated: api wrappers state registry -->\n")
    assert api.startswith("::: wrappers.state\n")
    assert api.index("::: wrappers.registry") < api.index("::: wrappers.list")
    with pytest.raises(ValueError, match="unknown generated part"):
        hooks.on_page_markdown("<!-- generated: nothing -->\n")


# ------------------------------------------------------------------------ offline site
def _offline() -> Any:
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        return importlib.import_module("offline")
    finally:
        sys.path.pop(0)


def test_equations_are_mathml_at_build_time() -> None:
    offline = _offline()
    page = (
        '<p>R̄ <span class="arithmatex">\\(\\bar R_{t+1}\\)</span> and</p>\n'
        '<div class="arithmatex">\\[\nx &lt; y\n\\]</div>'
    )
    out = offline.render_math(page, where="x.md")
    assert "\\(" not in out
    assert "\\[" not in out
    assert out.count("<math") == 2
    mathml = '<math xmlns="http://www.w3.org/1998/Math/MathML"'
    assert f'<span class="arithmatex">{mathml} display="inline">' in out
    assert 'display="block"><mrow><mi>x</mi><mo>&#x0003C;</mo><mi>y</mi>' in out  # &lt; read as <
    assert "&#x000AF;" in out  # the bar of R̄
    with pytest.raises(ValueError, match=r"x\.md: cannot render the formula '\\\\frac\{'"):
        offline.render_math('<span class="arithmatex">\\(\\frac{\\)</span>', where="x.md")
    with pytest.raises(ValueError, match=r"does not know \\nosuchcommand"):
        offline.render_math('<span class="arithmatex">\\(\\nosuchcommand x\\)</span>', where="x.md")


def test_the_site_loads_nothing_from_the_network() -> None:
    offline = _offline()
    page = (
        '<script src="https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js"></script>'
        '<link rel="preconnect" href="https://fonts.gstatic.com" crossorigin>'
        '<link rel="stylesheet" href="//cdn.example.org/x.css">'
        '<img src="http://example.org/a.png">'
        '<a href="https://optuna.org/">a link is fine</a>'
        '<script src="../assets/javascripts/bundle.js"></script>'
    )
    assert offline.external_loads(page) == [
        "https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js",
        "https://fonts.gstatic.com",
        "//cdn.example.org/x.css",
        "http://example.org/a.png",
    ]
    assert offline.external_loads("@import url('https://fonts.googleapis.com/css');") == [
        "https://fonts.googleapis.com/css"
    ]
    # the configuration: no script from a CDN, system fonts instead of Google Fonts, the hook on
    config = _mkdocs_config()
    assert not [u for u in config.get("extra_javascript", []) if "//" in str(u)]
    assert config["theme"]["font"] is False
    assert "docs/_ext/offline.py" in config["hooks"]
    for css in config.get("extra_css", []):
        assert (DOCS / css).is_file()
        assert offline.external_loads((DOCS / css).read_text()) == []


# ------------------------------------------------------------------------ docstring examples
def _modules() -> list[str]:
    names = []
    for package in ("sb3_continuing", "wrappers"):
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            if rel.name == "__main__":
                continue
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            names.append(".".join(parts))
    return names


@pytest.mark.parametrize("module", _modules())
def test_docstring_examples(module: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    mod = importlib.import_module(module)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(
        optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False
    )
    report: list[str] = []
    start = time.time()
    for test in finder.find(mod, module):
        if test.filename and Path(test.filename).resolve() != Path(str(mod.__file__)).resolve():
            continue  # an object imported from elsewhere: tested in its own module
        runner.run(test, out=report.append)
    results = runner.summarize(verbose=False)
    assert results.failed == 0, f"{module}: docstring examples fail:\n" + "".join(report)[:4000]
    assert time.time() - start < 60, f"{module}: docstring examples take over a minute"
