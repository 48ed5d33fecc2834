"""Docstring lint: every public function documents its parameters and its result.

Public: listed in the ``__all__`` of a public module of ``tt1d_ctrl`` (not
``_generated`` or another ``_name`` module). A function that takes parameters needs
a numpydoc ``Parameters`` section naming each of them; one annotated to return
something other than None needs a ``Returns`` section.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
from collections.abc import Callable, Iterator
from typing import Any

import tt1d_ctrl

_SECTION = re.compile(r"^(\w[\w ]*)\n-{3,}\n", re.M)


def _public_functions() -> Iterator[tuple[str, Callable[..., Any]]]:
    for info in pkgutil.iter_modules(tt1d_ctrl.__path__):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"tt1d_ctrl.{info.name}")
        for name in getattr(mod, "__all__", []):
            obj = getattr(mod, name)
            if inspect.isfunction(obj):
                yield f"tt1d_ctrl.{info.name}.{name}", obj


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
