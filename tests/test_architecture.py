"""The shape of the package, read from its source with ``ast`` (nothing is imported).

* No import loops: the graph of ua_env modules, every ``import`` counted (also those inside
  functions), has no cycle. An import under ``if TYPE_CHECKING:`` never runs and only names
  a type, so it is no edge.
* The physics core stays a core: no module of ``ua_env/physics`` imports gymnasium, pymunk or
  matplotlib (or pygame), and importing one loads none of them through other ua_env modules
  (module-level imports followed transitively; ``model_for`` loads scenario files, and with
  them pymunk, only when it is called with a name).
* No module is much over 500 lines, unless its docstring says why it reads better whole.
* No module imports another module's private (underscored) name: what is shared is public.
* The scenarios package, the data, imports nothing of the physics core (which reads it).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "ua_env"
HEAVY = ("gymnasium", "pymunk", "matplotlib", "pygame")


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(path: Path, module: str, *, top_level_only: bool = False) -> set[str]:
    """Every module ``path`` imports at run time (absolute names, from-imports resolved);
    with ``top_level_only``, only those its import runs (none inside functions)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_package = path.name == "__init__.py"
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if top_level_only and isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            return
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base[: len(base) - node.level + (1 if is_package else 0)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            found.add(source)
            # ``from ua_env.physics import model`` imports the module ua_env.physics.model.
            found.update(f"{source}.{alias.name}" for alias in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found


def _graph(*, top_level_only: bool = False) -> dict[str, set[str]]:
    paths = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in paths.items():
        found = _imports(path, name, top_level_only=top_level_only)
        graph[name] = {m for m in found if m in paths and m != name}
    return graph


def _external(name: str, *, top_level_only: bool = False) -> set[str]:
    path = next(p for p in PACKAGE.rglob("*.py") if _module_name(p) == name)
    return {m.split(".")[0] for m in _imports(path, name, top_level_only=top_level_only)}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of modules, or None (depth-first search)."""
    state: dict[str, int] = {}  # 1 = on the current path, 2 = done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def _reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, todo = {start}, [start]
    while todo:
        for nxt in graph[todo.pop()]:
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_the_import_reader_sees_function_level_imports(tmp_path):
    source = tmp_path / "mod.py"
    source.write_text(
        "from typing import TYPE_CHECKING\n"
        "import numpy\n"
        "if TYPE_CHECKING:\n"
        "    from ua_env.scenarios.definition import Scenario\n"
        "def f():\n"
        "    from ua_env.physics import integrator\n"
        "    from .model import compile_model\n"
    )
    found = _imports(source, "ua_env.physics.mod")
    assert {"numpy", "ua_env.physics.integrator", "ua_env.physics.model"} <= found
    assert "ua_env.scenarios.definition" not in found
    assert _imports(source, "ua_env.physics.mod", top_level_only=True) == {
        "typing",
        "typing.TYPE_CHECKING",
        "numpy",
    }
    assert "ua_env.envs.env" in _graph()["ua_env"]


def test_no_import_loops():
    cycle = _cycle(_graph())
    assert cycle is None, "import loop: " + " -> ".join(cycle or [])


@pytest.mark.parametrize("module", sorted(m for m in _graph() if m.startswith("ua_env.physics.")))
def test_physics_imports_no_gym_pymunk_or_plotting(module):
    direct = {lib for lib in _external(module) if lib in HEAVY}
    assert not direct, f"{module} imports {sorted(direct)}"
    graph = _graph(top_level_only=True)
    # The package __init__ files run on import but are no part of the physics layering.
    reached = {m for m in _reachable(graph, module) if m.count(".") >= 2}
    heavy = {lib for m in reached for lib in _external(m, top_level_only=True) if lib in HEAVY}
    assert not heavy, f"importing {module} loads {sorted(heavy)} through {sorted(reached)}"


#: Modules allowed past the size limit: each says why in its docstring.
WHOLE = {"viz/arm_renderer.py"}
MAX_LINES = 520  # "about 500"


def test_modules_stay_under_the_size_limit():
    sizes = {
        p.relative_to(PACKAGE).as_posix(): len(p.read_text(encoding="utf-8").splitlines())
        for p in PACKAGE.rglob("*.py")
    }
    too_big = {name: n for name, n in sizes.items() if n > MAX_LINES and name not in WHOLE}
    assert not too_big, f"modules over {MAX_LINES} lines: {too_big}"
    for name in WHOLE:
        docstring = ast.get_docstring(ast.parse((PACKAGE / name).read_text(encoding="utf-8")))
        assert "500 lines on purpose" in " ".join(docstring.split()), name


def _private_imports() -> list[str]:
    """Every ``from ua_env.x import _name`` across modules, as "module: source._name"."""
    found = []
    for path in PACKAGE.rglob("*.py"):
        module = _module_name(path)
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom) or node.level:
                continue
            source = node.module or ""
            if not source.startswith("ua_env") or source == module:
                continue
            found += [f"{module}: {source}.{a.name}" for a in node.names if a.name.startswith("_")]
    return sorted(found)


def test_the_private_import_finder_finds_one(tmp_path, monkeypatch):
    package = tmp_path / "ua_env"
    package.mkdir()
    (package / "a.py").write_text("from ua_env.b import _hidden, shown\n")
    (package / "b.py").write_text("_hidden = shown = 1\n")
    monkeypatch.setitem(globals(), "PACKAGE", package)
    assert _private_imports() == ["ua_env.a: ua_env.b._hidden"]


def test_no_private_name_is_imported_across_modules():
    private = _private_imports()
    assert not private, "private names imported across modules: " + ", ".join(private)


def test_the_scenarios_import_nothing_of_the_physics_core():
    graph = _graph()
    edges = sorted(
        f"{m} -> {d}"
        for m, deps in graph.items()
        if m.startswith("ua_env.scenarios.")
        for d in deps
        if d.startswith("ua_env.physics")
    )
    assert not edges, "scenarios import the physics core: " + ", ".join(edges)
