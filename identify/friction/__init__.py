"""Friction identification: the six LuGre parameters (paper eqs 7-9) from motion logs.

:func:`identify_friction` (logs -> :class:`FrictionFit`, written by :func:`write_friction`); the stages are in :mod:`.pipeline`,
the signal processing in :mod:`.segments`, the friction-velocity map in :mod:`.static`, the
simulation error in :mod:`.dynamic`, the standard errors in :mod:`.uncertainty`.
"""

from .pipeline import identify_friction
from .result import FrictionFit, write_friction

__all__ = ["FrictionFit", "identify_friction", "write_friction"]
