"""numpydoc sections on epid's public functions (issue 20: "numpydoc Parameters / Returns on
at least 80 % of public functions").

Public: a module-level function a module exports in its ``__all__`` (the API a caller is
meant to use; private helpers and CLI command callbacks, which typer documents through
``--help``, are not counted). Documented: its docstring has a ``Parameters`` section when
it takes arguments, and a ``Returns`` (or ``Yields``) section when it returns something
(annotated other than ``None``), each underlined as numpydoc writes them.

Run as a script to list the functions that lack them: ``python tests/test_docstrings.py``.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent / "epid"
#: the share the issue asks for
FLOOR = 0.80


def _exported(tree: ast.Module) -> set[str]:
    for node in tree.body:
        if isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(getattr(t, "id", None) == "__all__" for t in targets):
                try:
                    return set(ast.literal_eval(node.value))
                except ValueError:
                    return set()
    return set()


def _has(doc: str, section: str) -> bool:
    lines = doc.splitlines()
    return any(
        a.strip() == section and set(b.strip()) == {"-"}
        for a, b in zip(lines, lines[1:], strict=False)
    )


def _documented(fn: ast.FunctionDef) -> bool:
    doc = ast.get_docstring(fn) or ""
    a = fn.args
    takes = bool(a.posonlyargs or a.args or a.kwonlyargs or a.vararg or a.kwarg)
    ret = fn.returns
    returns = ret is not None and not (isinstance(ret, ast.Constant) and ret.value is None)
    ok = (not takes or _has(doc, "Parameters")) and (
        not returns or _has(doc, "Returns") or _has(doc, "Yields")
    )
    return ok


def public_functions(root: Path = ROOT) -> list[tuple[str, bool]]:
    """(``module:function``, documented) for every public function under ``root``."""
    out = []
    for f in sorted(root.rglob("*.py")):
        if f.relative_to(root).parts[0] == "cli":  # commands: documented by --help
            continue
        tree = ast.parse(f.read_text(encoding="utf-8"), str(f))
        names = _exported(tree)
        for node in tree.body:
            if isinstance(node, ast.FunctionDef) and node.name in names:
                out.append((f"{f.relative_to(root.parent)}:{node.name}", _documented(node)))
    return out


def test_public_functions_carry_numpydoc_sections():
    found = public_functions()
    share = sum(ok for _, ok in found) / len(found)
    missing = [name for name, ok in found if not ok]
    assert share >= FLOOR, f"{share:.0%} of {len(found)} documented; first missing: {missing[:10]}"


def test_the_measure_sees_a_section_and_a_missing_one():
    good = ast.parse(
        'def f(x: int) -> int:\n    """One.\n\n    Parameters\n    ----------\n    x : int\n'
        '        A number.\n\n    Returns\n    -------\n    int\n        Twice x.\n    """\n'
    ).body[0]
    bad = ast.parse('def f(x: int) -> int:\n    """Twice x."""\n').body[0]
    none = ast.parse('def f() -> None:\n    """Nothing."""\n').body[0]
    assert _documented(good) and not _documented(bad) and _documented(none)


if __name__ == "__main__":
    found = public_functions()
    for name, ok in found:
        if not ok:
            print(name)
    done = sum(ok for _, ok in found)
    print(f"{done}/{len(found)} = {done / len(found):.0%} documented", file=sys.stderr)
