"""The house's figures (issue 20's "Done when") hold: no Python module of epid/ over 600
lines, no function over 120 lines or above cyclomatic complexity 25, at most 12 modules at
epid/'s top level. The import circles have their own test (test_import_graph.py), the
docstrings theirs (test_docstrings.py).

The complexity is McCabe's, counted on the AST as radon counts it (1, plus one for each
if / elif, for, while, except, assert, conditional expression, comprehension and its ifs,
match case, and each extra operand of and / or); on epid it gives radon's figure for every
function radon grades C or worse (checked when the test was written: largest 25 both).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

EPID = Path(__file__).resolve().parents[1] / "epid"
MODULE_LINES_MAX = 600
FUNCTION_LINES_MAX = 120
COMPLEXITY_MAX = 25
TOP_LEVEL_MAX = 12

_BRANCHES = (ast.If, ast.For, ast.AsyncFor, ast.While, ast.IfExp, ast.ExceptHandler, ast.Assert)


def complexity(fn: ast.AST) -> int:
    """McCabe's cyclomatic complexity of a function's AST node (module docstring)."""
    n = 1
    for node in ast.walk(fn):
        if isinstance(node, _BRANCHES):
            n += 1
        elif isinstance(node, ast.BoolOp):
            n += len(node.values) - 1
        elif isinstance(node, ast.comprehension):
            n += 1 + len(node.ifs)
        elif isinstance(node, ast.match_case):
            n += 1
    return n


def _functions(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            yield node


def _modules() -> list[Path]:
    return sorted(EPID.rglob("*.py"))


def test_the_counter_counts_as_mccabe():
    src = """
def f(x, ys):
    if x and ys or not x:        # if +1, and/or +2
        return [y for y in ys if y]  # comprehension +1, its if +1
    for y in ys:                 # +1
        while y:                 # +1
            y -= 1
    try:
        pass
    except ValueError:           # +1
        pass
    return 1 if x else 2         # +1
"""
    (fn,) = _functions(ast.parse(src))
    assert complexity(fn) == 1 + 1 + 2 + 2 + 1 + 1 + 1 + 1


def test_no_module_over_600_lines():
    big = {str(p.relative_to(EPID)): n for p in _modules()
           if (n := p.read_text().count("\n")) > MODULE_LINES_MAX}  # fmt: skip
    assert not big, f"modules over {MODULE_LINES_MAX} lines: {big}"


@pytest.mark.parametrize("what", ["lines", "complexity"])
def test_no_function_too_long_or_too_complex(what):
    found = {}
    for p in _modules():
        for fn in _functions(ast.parse(p.read_text())):
            if what == "lines":
                n, limit = fn.end_lineno - fn.lineno + 1, FUNCTION_LINES_MAX
            else:
                n, limit = complexity(fn), COMPLEXITY_MAX
            if n > limit:
                found[f"{p.relative_to(EPID)}:{fn.lineno} {fn.name}"] = n
    assert not found, f"functions over {what} limit: {found}"


def test_at_most_12_modules_at_the_top_level():
    top = [p.stem for p in EPID.glob("*.py") if p.stem not in ("__init__", "__main__")]
    assert len(top) <= TOP_LEVEL_MAX, sorted(top)
