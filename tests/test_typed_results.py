"""Typed results (issue 20, point 6): no ``Any`` result crossing a module boundary.

From the ``ast`` of every file of the middle and core packages (:data:`PACKAGES`):

- a public function or method (a module-level ``def`` in ``__all__`` or not starting with
  ``_``; a method not starting with ``_`` of a class not starting with ``_``) is not
  annotated to return ``Any`` (bare, or ``Any | None``);
- a dataclass field named ``result``, ``info`` or ``trajectory`` is neither ``Any`` nor
  ``dict[str, Any]``: a result callers read is a dataclass of its own.

``dict[str, Any]`` as a return stays allowed: those are the JSON payloads of ``to_dict``
and the C template values. :data:`ALLOWED` names the few dynamic lookups that return
whatever the registry string names, each with its reason. Fast (parsing only, no import).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent / "epid"
PACKAGES = ("codegen", "chain", "workflow", "sim", "laws")
FIELDS = ("result", "info", "trajectory")

#: "module:qualname" -> why it may return Any
ALLOWED = {
    "epid.laws.registry:resolve": "returns the attribute a 'module:attr' string names "
    "(a class, a function or a constant): its type is the string's",
    "epid.laws.registry:Law.call": "calls the function a field names; each field's "
    "function has its own result (str, ops, Coverage, scenarios, None)",
}


def _is_any(node: ast.expr | None) -> bool:
    """``Any``, ``typing.Any``, ``"Any"``, or a union with one of them at its top."""
    if node is None:
        return False
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        try:
            node = ast.parse(node.value, mode="eval").body
        except SyntaxError:
            return False
    if isinstance(node, ast.Name):
        return node.id == "Any"
    if isinstance(node, ast.Attribute):
        return node.attr == "Any"
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.BitOr):
        return _is_any(node.left) or _is_any(node.right)
    if isinstance(node, ast.Subscript) and _name(node.value) in ("Optional", "Union"):
        inner = node.slice
        parts = inner.elts if isinstance(inner, ast.Tuple) else [inner]
        return any(_is_any(p) for p in parts)
    return False


def _is_loose(node: ast.expr | None) -> bool:
    """``Any`` or ``dict[str, Any]`` (a field a caller would read by key)."""
    if _is_any(node):
        return True
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        try:
            node = ast.parse(node.value, mode="eval").body
        except SyntaxError:
            return False
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.BitOr):
        return _is_loose(node.left) or _is_loose(node.right)
    return (
        isinstance(node, ast.Subscript)
        and _name(node.value) in ("dict", "Dict", "Mapping")
        and isinstance(node.slice, ast.Tuple)
        and _is_any(node.slice.elts[-1])
    )


def _name(node: ast.expr) -> str:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return node.attr
    if isinstance(node, ast.Call):
        return _name(node.func)
    return ""


def _exported(tree: ast.Module) -> set[str]:
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets
        ):
            try:
                return set(ast.literal_eval(node.value))
            except ValueError:
                return set()
    return set()


def findings(source: str, module: str) -> list[str]:
    """What in ``source`` (module ``module``) breaks the two rules, one line each."""
    tree = ast.parse(source)
    exported = _exported(tree)
    out = []

    def public(name: str) -> bool:
        return name in exported or not name.startswith("_")

    def check_def(node: ast.AST, qual: str) -> None:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and _is_any(node.returns):
            key = f"{module}:{qual}"
            if key not in ALLOWED:
                out.append(f"{key} (line {node.lineno}) returns Any")

    for node in tree.body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and public(node.name):
            check_def(node, node.name)
        elif isinstance(node, ast.ClassDef):
            dataclass = any(_name(d) == "dataclass" for d in node.decorator_list)
            for item in node.body:
                if public(node.name) and isinstance(item, ast.FunctionDef | ast.AsyncFunctionDef):
                    if not item.name.startswith("_"):
                        check_def(item, f"{node.name}.{item.name}")
                if (
                    dataclass
                    and isinstance(item, ast.AnnAssign)
                    and isinstance(item.target, ast.Name)
                    and item.target.id in FIELDS
                    and _is_loose(item.annotation)
                ):
                    out.append(
                        f"{module}:{node.name}.{item.target.id} (line {item.lineno}) is "
                        f"{ast.unparse(item.annotation)}"
                    )
    return out


def _module(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def test_findings_sees_each_rule():
    # each rule fires on a sample breaking it, and not on its typed twin (a test that
    # cannot fail is a defect)
    bad = (
        "from dataclasses import dataclass\n"
        "from typing import Any\n"
        "__all__ = ['f', '_g']\n"
        "def f() -> Any: ...\n"
        "def _g() -> 'Any | None': ...\n"
        "def _h() -> Any: ...\n"
        "def ok() -> dict[str, Any]: ...\n"
        "class C:\n"
        "    def m(self) -> typing.Any: ...\n"
        "    def _p(self) -> Any: ...\n"
        "@dataclass\n"
        "class D:\n"
        "    result: dict[str, Any]\n"
        "    info: Any = None\n"
        "    trajectory: 'Trajectory | None' = None\n"
        "    values: dict[str, Any] = None\n"
    )
    found = findings(bad, "epid.x")
    assert [f.split(" ")[0] for f in found] == [
        "epid.x:f", "epid.x:_g", "epid.x:C.m", "epid.x:D.result", "epid.x:D.info",
    ]  # fmt: skip


def test_no_any_result_in_the_core():
    files = [f for p in PACKAGES for f in sorted((ROOT / p).rglob("*.py"))]
    assert len(files) > 50  # the packages are where they were
    found = [x for f in files for x in findings(f.read_text(encoding="utf-8"), _module(f))]
    assert found == [], "untyped results:\n" + "\n".join(found)


def test_allowed_still_exist():
    # an allowance outliving its function is stale: drop it
    for key in ALLOWED:
        module, qual = key.split(":")
        path = ROOT.parent / (module.replace(".", "/") + ".py")
        tree = ast.parse(path.read_text(encoding="utf-8"))
        names = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
        names |= {
            f"{c.name}.{m.name}"
            for c in tree.body
            if isinstance(c, ast.ClassDef)
            for m in c.body
            if isinstance(m, ast.FunctionDef)
        }
        assert qual in names, key
