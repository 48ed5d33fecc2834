"""Docstring lint: every public function and method documents its parameters and result.

Public: listed in the ``__all__`` of a public module of ``tt1d_ctrl`` (not
``_generated`` or another ``_name`` module). A function that takes parameters needs
a numpydoc ``Parameters`` section naming each of them; one annotated to return
something other than None needs a ``Returns`` section.

The same holds for the public methods (names without a leading ``_``, plus
``__call__``) of the public classes, where the method is written in this package:
properties, dataclass-generated methods and methods inherited from outside the
package are skipped. ``__init__`` is not checked: classes document their
constructor parameters in the class docstring.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import tt1d_ctrl

_PACKAGE_DIR = Path(tt1d_ctrl.__file__).resolve().parent

_SECTION = re.compile(r"^(\w[\w ]*)\n-{3,}\n", re.M)


def _public_objects() -> Iterator[tuple[str, Any]]:
    # Every module of every layer folder; a ``_name`` module or folder is private.
    for info in pkgutil.walk_packages(tt1d_ctrl.__path__, "tt1d_ctrl."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        mod = importlib.import_module(info.name)
        for name in getattr(mod, "__all__", []):
            yield f"{info.name}.{name}", getattr(mod, name)


def _public_functions() -> Iterator[tuple[str, Callable[..., Any]]]:
    for qualname, obj in _public_objects():
        if inspect.isfunction(obj):
            yield qualname, obj


def _in_package(fn: Callable[..., Any]) -> bool:
    """Whether ``fn`` was written in a source file of ``tt1d_ctrl``.

    Dataclass-generated methods are compiled from strings and methods inherited from
    the standard library or third-party bases live elsewhere; both are excluded.
    """
    code = getattr(fn, "__code__", None)
    if code is None:
        return False
    return Path(code.co_filename).resolve().is_relative_to(_PACKAGE_DIR)


def _public_methods() -> Iterator[tuple[str, Callable[..., Any]]]:
    """Public methods of the public classes, each once, named where defined."""
    seen: set[int] = set()
    for _, cls in _public_objects():
        if not inspect.isclass(cls):
            continue
        for name in dir(cls):
            if name.startswith("_") and name != "__call__":
                continue
            raw = inspect.getattr_static(cls, name)
            if isinstance(raw, (staticmethod, classmethod)):
                raw = raw.__func__
            if inspect.isfunction(raw) and _in_package(raw) and id(raw) not in seen:
                seen.add(id(raw))
                yield f"{raw.__module__}.{raw.__qualname__}", raw


def _sections(doc: str) -> dict[str, str]:
    """Numpydoc sections of ``doc``: title -> body."""
    heads = list(_SECTION.finditer(doc))
    ends = [h.start() for h in heads[1:]] + [len(doc)] * bool(heads)
    return {h[1]: doc[h.end() : end] for h, end in zip(heads, ends, strict=True)}


def _documented(body: str) -> set[str]:
    """Parameter names of a ``Parameters`` section (``a, b : ...``, ``**kw : ...``)."""
    names = set()
    for line in body.splitlines():
        if line and not line[0].isspace():
            for n in line.split(":")[0].split(","):
                names.add(n.strip().lstrip("*"))
    return names


def _problems(qualname: str, fn: Callable[..., Any]) -> list[str]:
    sig = inspect.signature(fn)
    sections = _sections(inspect.getdoc(fn) or "")
    params = [p for p in sig.parameters if p not in ("self", "cls")]
    out = []
    if params:
        if "Parameters" not in sections:
            out.append(f"{qualname}: no Parameters section")
        else:
            names = _documented(sections["Parameters"])
            missing = [p for p in params if p not in names]
            if missing:
                out.append(f"{qualname}: Parameters does not document {missing}")
    returns = sig.return_annotation not in (None, "None", inspect.Signature.empty)
    if returns and "Returns" not in sections:
        out.append(f"{qualname}: no Returns section")
    return out


def test_public_functions_document_parameters_and_returns():
    functions = list(_public_functions())
    assert len(functions) > 50, "the public API was not found"
    problems = [p for name, fn in functions for p in _problems(name, fn)]
    assert not problems, "numpydoc sections missing:\n" + "\n".join(problems)


def test_public_methods_document_parameters_and_returns():
    methods = list(_public_methods())
    assert len(methods) > 20, "the public methods were not found"
    problems = [p for name, fn in methods for p in _problems(name, fn)]
    assert not problems, "numpydoc sections missing:\n" + "\n".join(problems)
