"""Documentation test in the style of python-control's ``docstrings_test``.

Every public function and class of the public modules (their ``__all__``) has a numpydoc
docstring, and every parameter of every public function and method (``self``, ``cls``,
``*args``, ``**kwargs`` and private ``_name`` fields aside) is listed in its ``Parameters`` section (for a class: in
the class's ``Parameters`` or ``Attributes`` section, or in ``__init__``'s ``Parameters``).
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import inspect
import pkgutil
import re
from pathlib import Path

import pytest

import mpcgraph_lib

#: every module of the package (``plotting`` needs matplotlib, an optional extra: tested when present)
PUBLIC_MODULES = sorted(
    m.name.removeprefix("mpcgraph_lib.")
    for m in pkgutil.walk_packages([str(Path(mpcgraph_lib.__file__).parent)], "mpcgraph_lib.")
    if not m.name.startswith("mpcgraph_lib.plotting")
)
OPTIONAL_MODULES = [
    "plotting",
    "plotting.style",
    "plotting.maps",
    "plotting.panels",
    "plotting.graphs",
    "plotting.runs",
    "plotting.terminal",
    "plotting.montecarlo",
]  # tested when present

SECTION = re.compile(r"^(?P<title>[A-Z][A-Za-z ]+)\n-{3,}\s*$", re.M)
ENTRY = re.compile(r"^(?P<names>\*{0,2}[A-Za-z_]\w*(?:\s*,\s*\*{0,2}[A-Za-z_]\w*)*)\s*:(?:\s|$)")


def modules() -> list:
    names = PUBLIC_MODULES + [n for n in OPTIONAL_MODULES if importlib.util.find_spec(f"mpcgraph_lib.{n}")]
    return [importlib.import_module(f"mpcgraph_lib.{n}") for n in names]


def sections(doc: str) -> dict[str, str]:
    """numpydoc sections of a (dedented) docstring: title -> body."""
    heads = list(SECTION.finditer(doc))
    out = {}
    for k, h in enumerate(heads):
        end = heads[k + 1].start() if k + 1 < len(heads) else len(doc)
        out[h.group("title").strip()] = doc[h.end() : end]
    return out


def documented(doc: str, titles: tuple[str, ...] = ("Parameters", "Other Parameters")) -> set[str]:
    """Names listed as ``name :`` or ``name1, name2 :`` lines (not indented) in the given sections."""
    names: set[str] = set()
    for title, body in sections(doc).items():
        if title not in titles:
            continue
        for line in body.splitlines():
            m = ENTRY.match(line)
            if m:
                names.update(n.strip().lstrip("*") for n in m.group("names").split(","))
    return names


def parameters(func) -> list[str]:
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return []
    return [
        p.name
        for p in sig.parameters.values()
        if p.name not in ("self", "cls")
        and not p.name.startswith("_")
        and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ]


def public_objects() -> list[tuple[str, object]]:
    out = []
    for mod in modules():
        assert hasattr(mod, "__all__"), f"{mod.__name__} has no __all__"
        for name in mod.__all__:
            obj = getattr(mod, name)
            if inspect.isfunction(obj) or inspect.isclass(obj):
                out.append((f"{mod.__name__.split('.')[-1]}.{name}", obj))
    return out


def public_methods(cls) -> list[tuple[str, object]]:
    out = []
    for name, attr in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(attr, (staticmethod, classmethod)):
            attr = attr.__func__
        if inspect.isfunction(attr):
            out.append((name, attr))
    return out


OBJECTS = public_objects()


def test_every_module_has_a_docstring_and_all():
    for mod in modules():
        assert inspect.getdoc(mod), mod.__name__
        missing = [n for n in mod.__all__ if not hasattr(mod, n)]
        assert not missing, (mod.__name__, missing)


@pytest.mark.parametrize("qualname,obj", OBJECTS, ids=[q for q, _ in OBJECTS])
def test_public_object_has_a_numpydoc_docstring(qualname, obj):
    doc = inspect.getdoc(obj)
    assert doc and doc.strip(), f"{qualname}: no docstring"
    summary = doc.strip().splitlines()[0]
    assert summary.strip() and not SECTION.match(doc.strip()), f"{qualname}: no one-line summary"
    for title in sections(doc):
        assert title in (
            "Parameters",
            "Other Parameters",
            "Returns",
            "Yields",
            "Raises",
            "Warns",
            "Attributes",
            "Methods",
            "See Also",
            "Notes",
            "References",
            "Examples",
        ), f"{qualname}: section {title!r}"


def undocumented_function_parameters(qualname: str, func) -> list[str]:
    params = parameters(func)
    if not params:
        return []
    doc = inspect.getdoc(func) or ""
    have = documented(doc)
    return [f"{qualname}({p})" for p in params if p not in have]


@pytest.mark.parametrize("qualname,obj", OBJECTS, ids=[q for q, _ in OBJECTS])
def test_every_parameter_is_documented(qualname, obj):
    missing: list[str] = []
    if inspect.isfunction(obj):
        missing += undocumented_function_parameters(qualname, obj)
    else:
        cls = obj
        if not issubclass(cls, BaseException):
            init_params = parameters(cls)
            cls_doc = inspect.getdoc(cls) or ""
            have = documented(cls_doc, ("Parameters", "Other Parameters", "Attributes"))
            if "__init__" in vars(cls) and not dataclasses.is_dataclass(cls):
                have |= documented(inspect.getdoc(vars(cls)["__init__"]) or "")
            missing += [f"{qualname}({p})" for p in init_params if p not in have]
        for name, meth in public_methods(cls):
            doc = inspect.getdoc(meth)
            if not doc:
                missing.append(f"{qualname}.{name}: no docstring")
                continue
            missing += undocumented_function_parameters(f"{qualname}.{name}", meth)
    assert not missing, "undocumented: " + "; ".join(missing)


def test_the_checker_itself():
    """The section parser finds what it should and nothing else."""

    def f(a, b, c, *args, d=1, **kw):
        """Summary.

        Parameters
        ----------
        a, b : int
            Two.
        d : float, optional
            Not c.

        Returns
        -------
        c : int
            A return value is not a parameter.
        """

    assert documented(inspect.getdoc(f)) == {"a", "b", "d"}
    assert undocumented_function_parameters("f", f) == ["f(c)"]
