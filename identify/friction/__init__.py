"""Friction identification: the six LuGre parameters (paper eqs 7-9) from motion logs.

:func:`identify_friction` (logs -> :class:`FrictionFit`, written by :func:`write_friction`); the stages are in :mod:`.pipeline`,
the signal processing in :mod:`.segments`, the friction-velocity map in :mod:`.static`, the
simulation error in :mod:`.dynamic`, the standard errors in :mod:`.uncertainty`.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING

from servopneu._lazy import lazy_namespace

if TYPE_CHECKING:  # static checkers and IDEs see the eager imports
    from .pipeline import identify_friction  # noqa: F401
    from .result import FrictionFit, write_friction  # noqa: F401

# public name -> module (relative to this package) that defines it
_LAZY = MappingProxyType({
    "identify_friction": ".pipeline",
    "FrictionFit": ".result",
    "write_friction": ".result",
})

__all__ = sorted(_LAZY)
__getattr__, __dir__ = lazy_namespace(__name__, _LAZY)
