"""Guard: every public name documents its parameters (numpydoc), after python-control's
``tests/docstrings_test.py``.

* every function and class in ``delaystab.__all__`` (and in the ``__all__`` of the public
  subpackages) has a numpydoc ``Parameters`` section naming each of its parameters (``name :`` at the
  start of a line; ``a, b :`` documents both), functions also a ``Returns`` (or ``Yields``) section;
* the top-level functions and classes of ``delaystab.__all__`` have an ``Examples`` section;
* public methods of the classes in ``delaystab.__all__`` document their parameters too.
"""
from __future__ import annotations

import importlib
import inspect
import re

import pytest

import delaystab as ds

SUBPACKAGES = ["systems", "spectrum", "certify", "exact", "collocation", "charts", "frequency",
               "simulate", "validate", "models", "report", "design", "sweep"]


def _public(mod):
    for name in getattr(mod, "__all__", ()):
        obj = getattr(mod, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            yield f"{mod.__name__}.{name}", obj


def _targets():
    seen, out = set(), []
    for qual, obj in _public(ds):
        seen.add(id(obj))
        out.append((qual, obj, "top"))
    for sub in SUBPACKAGES:
        for qual, obj in _public(importlib.import_module(f"delaystab.{sub}")):
            if id(obj) not in seen:
                seen.add(id(obj))
                out.append((qual, obj, "sub"))
    for qual, obj, level in list(out):
        if inspect.isclass(obj) and level == "top":
            for mname, meth in vars(obj).items():
                if mname.startswith("_") or not inspect.isfunction(meth):
                    continue
                out.append((f"{qual}.{mname}", meth, "method"))
    return out


TARGETS = _targets()


def _documented(doc: str) -> set:
    names = set()
    for line in doc.splitlines():
        m = re.match(r"\s*(\*{0,2}[A-Za-z_][\w, *]*?)\s*:(\s|$)", line)
        if m:
            for part in m.group(1).split(","):
                names.add(part.strip().lstrip("*"))
    return names


def _params(obj):
    fn = obj.__init__ if inspect.isclass(obj) else obj
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return []
    return [p.name for p in sig.parameters.values()
            if p.name not in ("self", "cls") and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]


@pytest.mark.parametrize("qual, obj, level", TARGETS, ids=[t[0] for t in TARGETS])
def test_numpydoc(qual, obj, level):
    doc = inspect.getdoc(obj) or ""
    assert doc, f"{qual} has no docstring"
    params = _params(obj)
    if inspect.isclass(obj) and obj.__init__ is object.__init__:
        params = []
    if params:
        assert re.search(r"^Parameters\n-+$", doc, re.M), f"{qual}: no 'Parameters' section"
        missing = [p for p in params if p not in _documented(doc)]
        assert not missing, f"{qual}: parameters not documented: {missing}"
    if inspect.isfunction(obj) and level != "method":
        assert re.search(r"^(Returns|Yields)\n-+$", doc, re.M), f"{qual}: no 'Returns' section"
    if level == "top":
        assert re.search(r"^Examples\n-+$", doc, re.M), f"{qual}: no 'Examples' section"
