"""The cascade controller with LuGre friction compensation (paper eqs 21-38) and the closed loop."""

from .cascade import PAPER_GAINS, CascadeController, StabilityReport, smoothing_m
from .closed_loop import SensorNoise, closed_loop, tracking_error
from .references import CallableReference, PaperPolynomial, PaperSine, Reference, make_reference, smooth_step
from .settings import ControllerSettings

__all__ = [
    "PAPER_GAINS", "CascadeController", "ControllerSettings", "StabilityReport", "smoothing_m", "SensorNoise",
    "closed_loop", "tracking_error", "CallableReference", "PaperPolynomial", "PaperSine", "Reference", "make_reference",
    "smooth_step",
]
