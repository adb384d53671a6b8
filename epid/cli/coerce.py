"""Typer's coercion of the plain option values, without importing pydantic.

typer >= 0.2x coerces the value of every parameter that is not a flag through a pydantic
``TypeAdapter``, built for each parameter of the command being run (an option left out
included). Importing pydantic and building the adapters took 0.11 s of CPU at every start
of a command: ``epid fit-step`` on a 1,000,000-row log took 0.65 s of CPU with them, 0.54 s
without (medians of 9 paired runs; issue 11's speed target, bench/bench_fit_step_speed.py).

:func:`install` gives each parameter of the command about to run a :class:`PlainParam`,
which coerces here what is plain, exactly as typer does:

- no value (an option not given): None, or ``()`` for a list;
- a text for a ``str`` option: the text itself;
- a path for a ``Path`` option: ``Path(text)``, then typer's own checks
  (``typer._param_types.coerce_cli_path``: exists, file or directory, ...);
- a list of texts for a ``list[str]`` option: the list;
- a value for an option with its own ``parser=`` (epid's :class:`~epid.cli.bounds.Bounds`
  and :class:`~epid.cli.bounds.Choices`): ``parser(text)``.

Anything else (a tuple, an enum, bytes), and any value the plain route refuses, goes to
typer's own coercion (``typer._coercion.build_runtime_param``), so every error and its
message is typer's own; tests/test_cli_coerce.py holds both routes equal on every
parameter of the app. With a typer that has no such runtime parameters (typer < 0.20, on
click), :func:`install` does nothing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

try:  # typer >= 0.20 (its own click, pydantic coercion)
    from typer._coercion import build_runtime_param
    from typer._param_types import coerce_cli_path, routes_to_path
except ImportError:  # pragma: no cover - typer on click: nothing to replace
    build_runtime_param = None

__all__ = ["PlainParam", "install", "plain_route"]


def install(command: Any, ctx: Any) -> None:
    """Give every typer parameter of ``command`` (its ``--help`` included) that has no
    coercion yet a PlainParam.

    ``ctx``: the command's own context, or its parent's (a sub-command being resolved):
    the help option is then made here with the parent's help option names, which are the
    sub-command's own unless its ``context_settings`` name others (then it is left to
    typer).
    """
    if build_runtime_param is None or command is None:
        return
    params = list(getattr(command, "params", ()))
    own = ctx is not None and getattr(ctx, "command", None) is command
    if own or "help_option_names" not in (getattr(command, "context_settings", None) or {}):
        help_option = command.get_help_option(ctx)
        if help_option is not None:
            params.append(help_option)
    for p in params:
        if hasattr(p, "type_descriptor") and getattr(p, "_runtime_param", False) is None:
            try:
                plain = PlainParam(p.type_descriptor)
            except AttributeError:  # pragma: no cover - another typer: its own route
                continue
            p._runtime_param = plain


class PlainParam:
    """typer's ``RuntimeParam.coerce`` for one parameter: plain values here, the rest by
    typer (built on first need)."""

    __slots__ = ("descriptor", "plain", "_typer")

    def __init__(self, descriptor: Any) -> None:
        self.descriptor = descriptor
        self.plain = plain_route(descriptor)
        self._typer: Any = None

    def coerce(self, value: Any, param: Any, ctx: Any) -> Any:
        many = param.multiple or param.nargs == -1
        if value is None:
            return () if many else None  # as typer's RuntimeParam.coerce
        if self.plain is not None:
            try:
                return self.plain(value)
            except Exception:  # noqa: BLE001 - typer's own route gives typer's own message
                pass
        return self.typer().coerce(value, param=param, ctx=ctx)

    def typer(self) -> Any:
        """typer's own runtime parameter (imports pydantic)."""
        if self._typer is None:
            self._typer = build_runtime_param(self.descriptor)
        return self._typer


class _Refused(Exception):
    """Not a plain value: typer's route decides."""


def plain_route(descriptor: Any) -> Any:
    """The plain coercion of a parameter's values (a function of the raw value), or None
    when every value goes to typer."""
    annotation = descriptor.annotation
    info = descriptor.parameter_info
    if descriptor.file_annotation is not None:
        return None
    if info.parser is not None:
        if descriptor.is_list or descriptor.is_tuple:
            return None
        parser = info.parser

        def parsed(value: Any) -> Any:
            if type(value) is not str:
                raise _Refused
            return parser(value)

        return parsed
    if annotation is str:
        return _text
    if descriptor.is_list and annotation == list[str]:
        return _texts
    if routes_to_path(annotation, info):
        path_type = info.path_type
        if path_type is None and isinstance(annotation, type) and issubclass(annotation, Path):
            path_type = annotation
        if not (isinstance(path_type, type) and issubclass(path_type, Path)):
            return None

        def path(value: Any) -> Any:
            if type(value) is not str:
                raise _Refused
            return coerce_cli_path(path_type(value), info, path_type=path_type)

        return path
    return None


def _text(value: Any) -> str:
    if type(value) is not str:
        raise _Refused
    return value


def _texts(value: Any) -> list[str]:
    if not isinstance(value, (list, tuple)) or any(type(v) is not str for v in value):
        raise _Refused
    return list(value)
