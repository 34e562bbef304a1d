"""Lazy package namespaces (PEP 562): a package's public names are imported on first use.

The subpackages' ``__init__`` modules use this so that importing one light part (errors, rig
geometry, parameters, the log reader) does not import the compiled simulator, numba or the
controller.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_namespace(package: str, exports: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of a package whose names load on first use.

    Parameters
    ----------
    package : the package's (or module's) ``__name__``
    exports : public name -> module that defines it: relative to the package (``".bundle"``), or
        absolute for a name kept where users import it though another package defines it

    Returns
    -------
    tuple
        ``(__getattr__, __dir__)`` to assign in the package's ``__init__``.
    """

    def __getattr__(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module, package), name)

    def __dir__() -> list[str]:
        return sorted(exports)

    return __getattr__, __dir__
