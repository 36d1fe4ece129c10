"""The package's rooms point one way and no module imports itself round a circle.

Every import of ``sb3_continuing`` in the package's source is read with ``ast``, at the top of a
module and inside functions alike (``if TYPE_CHECKING`` blocks are left out: they never run).
The rooms, lowest first: ``common`` < ``interventions`` < ``sac`` < ``population`` < ``runs`` <
``experiments`` < ``cli``. A module imports from its own room or a lower one; the algorithm
(``common``, ``interventions``, ``sac``, ``population``) never from ``runs``, ``experiments`` or
``cli``. The package's ``__init__`` (which the commands may import, as users do) and ``_moved``
(the old module names) stand above the rooms.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "sb3_continuing"
ROOMS = ("common", "interventions", "sac", "population", "runs", "experiments", "cli")
ALGORITHM = ROOMS[:4]


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST) -> list[tuple[str, int]]:
    """``(module, line)`` of every ``sb3_continuing`` import that can run."""
    found: list[tuple[str, int]] = []

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "sb3_continuing":
                found.extend((f"sb3_continuing.{a.name}", node.lineno) for a in node.names)
            elif node.module.startswith("sb3_continuing."):
                found.append((node.module, node.lineno))
        elif isinstance(node, ast.Import):
            found.extend(
                (a.name, node.lineno) for a in node.names if a.name.startswith("sb3_continuing.")
            )
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found


def _graph() -> dict[str, list[tuple[str, int]]]:
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        edges = []
        for target, line in _imports(ast.parse(path.read_text())):
            # `from sb3_continuing.sac import policies` names a module; otherwise the module
            # (a package's names live in its __init__)
            while target not in modules and "." in target:
                target = target.rsplit(".", 1)[0]
            edges.append((target, line))
        graph[name] = edges
    return graph


def _room(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in ROOMS else None


GRAPH = _graph()


def test_every_module_of_the_package_lives_in_a_room() -> None:
    outside = [m for m in GRAPH if _room(m) is None]
    assert sorted(outside) == ["sb3_continuing", "sb3_continuing._moved"]


@pytest.mark.parametrize("module", sorted(m for m in GRAPH if _room(m) is not None))
def test_imports_go_to_the_same_room_or_a_lower_one(module: str) -> None:
    room = _room(module)
    assert room is not None
    wrong = []
    for target, line in GRAPH[module]:
        other = _room(target)
        if target == "sb3_continuing" and room == "cli":
            continue  # a command may use the package's own names, as a user does
        if other is None:
            wrong.append(f"line {line}: {target} (an old module name or the package facade)")
        elif ROOMS.index(other) > ROOMS.index(room):
            wrong.append(f"line {line}: {target} ({other} is above {room})")
    assert not wrong, f"{module} imports against the layers: " + "; ".join(wrong)


def test_the_algorithm_imports_no_run_or_experiment_code() -> None:
    wrong = [
        f"{m} -> {t}"
        for m, edges in GRAPH.items()
        if _room(m) in ALGORITHM
        for t, _ in edges
        if _room(t) not in ALGORITHM
    ]
    assert not wrong


def _cycles(graph: dict[str, list[tuple[str, int]]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), or a self-import."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w, _ in graph.get(v, []):
            if w not in graph:
                continue
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or any(t == v for t, _ in graph.get(v, [])):
                found.append(sorted(component))

    for v in graph:
        if v not in index:
            connect(v)
    return found


def test_the_cycle_finder_finds_a_circle_of_three() -> None:
    graph = {"a": [("b", 1)], "b": [("c", 1)], "c": [("a", 1)], "d": [("a", 1)]}
    assert _cycles(graph) == [["a", "b", "c"]]
    assert _cycles({"a": [("b", 1)], "b": []}) == []


def test_no_module_imports_itself_round_a_circle() -> None:
    rooms = {m: e for m, e in GRAPH.items() if _room(m) is not None}
    assert _cycles(rooms) == []
