"""Public callables carry numpydoc sections (issue 7 item 13).

Every function exported in a package's ``__all__`` (or, for a module without ``__all__``, every
public function and class it defines) and every public method, classmethod and staticmethod defined
on an exported class that takes parameters besides ``self``/``cls`` needs a numpydoc ``Parameters``
section; one whose return annotation is not ``None`` (a missing annotation counts as returning
something) needs ``Returns`` (or ``Yields``).
Property getters and compiled numba functions are exempt. An override without a docstring of its
own is read with its base class's docstring, as ``help()`` (``inspect.getdoc``) and Sphinx show it.
"""

from __future__ import annotations

import importlib
import inspect
import re
from collections.abc import Callable, Iterator
from typing import Any

import pytest

MODULES = (
    "servopneu.plant",
    "servopneu.controller",
    "servopneu.datasets",
    "servopneu.identify",
    "servopneu.identify.fitting",
    "servopneu.identify.metrics",
    "servopneu.identify.valve",
    "servopneu.identify.friction",
    "servopneu.datasets.demo",
    "servopneu.identify.plan",
    "servopneu.identify.validate",
)


def _has_section(doc: str | None, *titles: str) -> bool:
    """True if ``doc`` has a numpydoc section with one of ``titles`` (the title line, then dashes)."""
    text = inspect.cleandoc(doc or "")
    return any(re.search(rf"^{title}[ \t]*\n-{{3,}}[ \t]*$", text, re.MULTILINE) for title in titles)


def _public_names(module: Any) -> list[str]:
    names = getattr(module, "__all__", None)
    if names is not None:
        return list(names)
    # no __all__: the public names the module itself defines (not what it imports)
    return [n for n, obj in vars(module).items()
            if not n.startswith("_") and getattr(obj, "__module__", None) == module.__name__]


def _is_compiled(obj: Any) -> bool:
    return hasattr(obj, "py_func")  # numba dispatchers keep the Python function here


def _method(raw: Any) -> tuple[Callable[..., Any], bool] | None:
    """(function, is bound) of a class attribute, or None for properties, constants, numba dispatchers."""
    if isinstance(raw, staticmethod):
        func, bound = raw.__func__, False
    elif isinstance(raw, classmethod):
        func, bound = raw.__func__, True
    elif inspect.isfunction(raw):
        func, bound = raw, True
    else:
        return None
    return None if _is_compiled(func) else (func, bound)


def _inherited_doc(klass: type, attr: str) -> str | None:
    """The first docstring of ``attr`` along the MRO (what ``inspect.getdoc`` shows for an override)."""
    for base in klass.__mro__:
        found = _method(vars(base).get(attr))
        if found is not None and found[0].__doc__:
            return found[0].__doc__
    return None


def _callables(module_name: str) -> Iterator[tuple[str, Callable[..., Any], bool, str | None]]:
    """(qualified name, function, is bound method, docstring) for every public callable to check."""
    module = importlib.import_module(module_name)
    for name in _public_names(module):
        obj = getattr(module, name)
        if inspect.isfunction(obj) and not _is_compiled(obj):
            yield f"{obj.__module__}.{obj.__qualname__}", obj, False, obj.__doc__
        elif inspect.isclass(obj):
            # methods defined on the class or on a servopneu base it inherits them from
            seen: set[str] = set()
            for klass in obj.__mro__:
                if not klass.__module__.startswith("servopneu."):
                    continue
                for attr, raw in vars(klass).items():
                    if attr.startswith("_") or attr in seen:
                        continue
                    seen.add(attr)
                    found = _method(raw)
                    if found is not None:
                        func, bound = found
                        yield f"{func.__module__}.{func.__qualname__}", func, bound, _inherited_doc(klass, attr)


def _problems(qualname: str, func: Callable[..., Any], bound: bool, doc: str | None) -> list[str]:
    params = list(inspect.signature(func).parameters.values())
    if bound:
        params = params[1:]
    found = []
    if params and not _has_section(doc, "Parameters"):
        found.append(f"{qualname}: no Parameters section")
    returns = func.__annotations__.get("return", inspect.Signature.empty)
    if returns not in (None, "None") and not _has_section(doc, "Returns", "Yields"):
        found.append(f"{qualname}: no Returns section")
    return found


def _failures(module_name: str) -> list[str]:
    out: list[str] = []
    done: set[str] = set()
    for qualname, func, bound, doc in _callables(module_name):
        if qualname not in done:  # re-exported twice (plant and datasets share sha256_file)
            done.add(qualname)
            out.extend(_problems(qualname, func, bound, doc))
    return out


@pytest.mark.parametrize("module_name", MODULES)
def test_public_callables_have_numpydoc_sections(module_name: str) -> None:
    failures = _failures(module_name)
    assert not failures, f"{len(failures)} public callables lack numpydoc sections:\n" + "\n".join(failures)


@pytest.mark.parametrize("module_name", MODULES)
def test_the_check_sees_the_modules_callables(module_name: str) -> None:
    """Guards the checker itself: an empty or broken collection would pass every module."""
    assert len(list(_callables(module_name))) >= 3


def test_section_detector_needs_the_underline() -> None:
    good = """Do a thing.

    Parameters
    ----------
    x : a length [m]

    Returns
    -------
    float
        The length doubled [m].
    """
    assert _has_section(good, "Parameters") and _has_section(good, "Returns")
    assert not _has_section("Parameters: x [m]\nReturns the thing.", "Parameters")
    assert not _has_section("Parameters\n\nx : a length [m]", "Parameters")
    assert not _has_section(None, "Returns")


def test_problems_flag_a_bare_method_and_spare_a_documented_one() -> None:
    class Example:
        def bare(self, x: float) -> float:
            """Twice x."""
            return 2 * x

        def nothing(self) -> None:
            """No parameters, no result: needs no section."""

    assert _problems("Example.bare", Example.bare, True, Example.bare.__doc__) == [
        "Example.bare: no Parameters section", "Example.bare: no Returns section"]
    assert _problems("Example.nothing", Example.nothing, True, Example.nothing.__doc__) == []


def test_an_override_without_docstring_reads_its_base_docstring() -> None:
    class Base:
        def run(self, x: float) -> float:
            """Run.

            Parameters
            ----------
            x : input [m]

            Returns
            -------
            float
            """
            return x

    class Child(Base):
        def run(self, x: float) -> float:
            return 2 * x

    class Redocumented(Base):
        def run(self, x: float) -> float:
            """Twice x, without sections: its own docstring hides the base's."""
            return 2 * x

    assert _inherited_doc(Child, "run") == Base.run.__doc__
    assert _inherited_doc(Redocumented, "run") == Redocumented.run.__doc__
