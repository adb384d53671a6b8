"""The import graph of epid has no circle (issue 20: "No import circle between files").

The graph is built from the ``ast`` of every ``epid/**/*.py``: an edge ``a -> b`` for each
``import b`` / ``from b import x`` anywhere in ``a`` (at the top, inside a function, or
under ``if TYPE_CHECKING:``: a lazy or a type-only import is still a dependency a reader
has to hold, and the issue counted chain <-> chain_report, type hints only, as a circle).
``from pkg import name`` is an edge to ``pkg.name`` when that is a module, else to ``pkg``;
importing ``pkg.mod`` is not counted as importing ``pkg`` (its ``__init__``) as well.

Run it as a script to print the strongly connected components:
``python tests/test_import_graph.py``.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent / "epid"


def module_names(root: Path = ROOT) -> dict[str, Path]:
    """Dotted module name -> file, for every .py under ``root`` (a package: its __init__)."""
    out = {}
    for f in sorted(root.rglob("*.py")):
        parts = list(f.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The epid modules that module ``name`` (file ``path``) imports."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")
                up = up[: len(up) - (node.level - 1)]
                base = ".".join([*up, base] if base else up)
            for a in node.names:
                sub = f"{base}.{a.name}"
                found.add(sub if sub in modules else base)
    return {m for m in found if m in modules and m != name}


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """Module -> the epid modules it imports."""
    modules = module_names(root)
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:  # recursive: the graph is a few hundred modules deep at most
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def test_cycles_finds_a_known_circle(tmp_path):
    # a two-module circle through a relative import inside a function, and a chain without
    # one: only the circle is a component (a test that cannot fail is a defect)
    pkg = tmp_path / "epid"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "a.py").write_text("def f():\n    from . import b\n")
    (pkg / "sub" / "b.py").write_text("from epid.sub.a import f\nimport epid.c\n")
    (pkg / "c.py").write_text("")
    g = import_graph(pkg)
    assert g["epid.sub.a"] == {"epid.sub.b"}
    assert g["epid.sub.b"] == {"epid.sub.a", "epid.c"}
    assert cycles(g) == [["epid.sub.a", "epid.sub.b"]]


def test_no_import_circle():
    found = cycles(import_graph())
    assert found == [], "import circles: " + "; ".join(" <-> ".join(c) for c in found)


if __name__ == "__main__":
    comps = cycles(import_graph())
    for c in comps:
        print(" <-> ".join(c))
    print(f"{len(comps)} circle(s)")
    sys.exit(1 if comps else 0)


def unresolved_imports(
    roots: tuple[Path, ...] = (ROOT, ROOT.parent / "tests", ROOT.parent / "bench"),
) -> list[str]:  # noqa: E501
    """Every absolute ``import epid...`` / ``from epid... import x`` (lazy ones inside
    functions included) whose module or name does not exist: a module that moved leaves
    such lines behind where no test runs them (a merge found four in epid/sim/reach.py)."""
    import importlib

    bad = []
    for root in roots:
        for f in sorted(root.rglob("*.py")):
            for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"), str(f))):
                if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    mods = [(node.module, [a.name for a in node.names])]
                elif isinstance(node, ast.Import):
                    mods = [(a.name, []) for a in node.names]
                else:
                    continue
                for mod, names in mods:
                    if mod != "epid" and not mod.startswith("epid."):
                        continue
                    where = f"{f.relative_to(ROOT.parent)}:{node.lineno}"
                    try:
                        m = importlib.import_module(mod)
                    except ImportError as exc:
                        bad.append(f"{where}: {mod} ({exc})")
                        continue
                    for n in names:
                        if n != "*" and not hasattr(m, n):
                            try:
                                importlib.import_module(f"{mod}.{n}")
                            except ImportError:
                                bad.append(f"{where}: {mod}.{n}")
    return bad


def test_every_epid_import_resolves():
    assert unresolved_imports() == []
