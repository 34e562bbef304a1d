"""The cascade controller with LuGre friction compensation (paper eqs 21-38) and the closed loop.

The public names are loaded on first use (module ``__getattr__``, PEP 562): importing one light
part (errors, geometry, parameters) does not compile the simulator's numba kernels.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING

from servopneu._lazy import lazy_namespace

if TYPE_CHECKING:  # static checkers and IDEs see the eager imports
    from .cascade import PAPER_GAINS, CascadeController, StabilityReport, smoothing_m  # noqa: F401
    from .loop import SensorNoise, closed_loop, controller_commands, stream_seed, tracking_error  # noqa: F401
    from .references import (  # noqa: F401
        CallableReference,
        PaperPolynomial,
        PaperSine,
        RampReference,
        Reference,
        SlowSine,
        StepTrain,
        make_reference,
        smooth_step,
    )
    from .settings import ControllerSettings  # noqa: F401

# public name -> module (relative to this package) that defines it
_LAZY = MappingProxyType({
    "PAPER_GAINS": ".cascade",
    "CascadeController": ".cascade",
    "StabilityReport": ".cascade",
    "smoothing_m": ".cascade",
    "SensorNoise": ".loop",
    "closed_loop": ".loop",
    "controller_commands": ".loop",
    "stream_seed": ".loop",
    "tracking_error": ".loop",
    "CallableReference": ".references",
    "PaperPolynomial": ".references",
    "PaperSine": ".references",
    "RampReference": ".references",
    "Reference": ".references",
    "SlowSine": ".references",
    "StepTrain": ".references",
    "make_reference": ".references",
    "smooth_step": ".references",
    "ControllerSettings": ".settings",
})

__all__ = sorted(_LAZY)
__getattr__, __dir__ = lazy_namespace(__name__, _LAZY)
