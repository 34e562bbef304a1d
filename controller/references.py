"""Reference trajectories y_d(t) with their first three derivatives.

``paper-polynomial``: eqs 55-56 of the paper. Eq. 55 as printed is 0.3 times the
7th-order smooth step s(tau) = -20 tau^7 + 70 tau^6 - 84 tau^5 + 35 tau^4 and so
would only rise by 0.3 m; the text says the piston goes from 0.05 m to 0.95 m, so
the step is scaled by 0.9 m here (docs/explanation/pitfalls.md#in-the-paper).
Each 2 s transition uses tau = (t - t0)/2 s, then a 2 s hold; the cycle repeats every 8 s.

``paper-sine``: y_d = y_mid + 0.45 sin(2 t) m about mid-stroke (paper, "Experimental Results").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from servopneu.plant.errors import InputError
from servopneu.plant.parameters import check_number


def smooth_step(tau: Any) -> np.ndarray:
    """The 7th-order smooth step s(tau) = -20 tau^7 + 70 tau^6 - 84 tau^5 + 35 tau^4 (paper eq. 55).

    Parameters
    ----------
    tau : float or array_like
        Normalised time [-]; outside [0, 1] the step is flat (s = 0 or 1, derivatives 0).

    Returns
    -------
    numpy.ndarray
        Shape (4, N): s and its first three derivatives d^k s/dtau^k.
    """
    x = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    inside = (np.asarray(tau) > 0.0) & (np.asarray(tau) < 1.0)
    x2 = x * x
    x3 = x2 * x
    s = x2 * x2 * (35 + x * (-84 + x * (70 - 20 * x)))
    d1 = x3 * (140 + x * (-420 + x * (420 - 140 * x)))
    d2 = x2 * (420 + x * (-1680 + x * (2100 - 840 * x)))
    d3 = x * (840 + x * (-5040 + x * (8400 - 4200 * x)))
    return np.array([s, d1 * inside, d2 * inside, d3 * inside])


class Reference:
    """A reference trajectory: ``evaluate(t)`` returns y_d, dy_d, ddy_d, dddy_d (shape (4, N)) [m, m/s, m/s^2, m/s^3]."""

    name = "reference"

    def evaluate(self, t: Any) -> np.ndarray:  # pragma: no cover - interface
        """y_d and its first three derivatives at times t [s].

        Parameters
        ----------
        t : times [s], scalar or array of N

        Returns
        -------
        numpy.ndarray : shape (4, N), rows y_d [m], dy_d [m/s], ddy_d [m/s^2], dddy_d [m/s^3]
        """
        raise TypeError(f"{type(self).__name__} does not implement evaluate(t)")


@dataclass(frozen=True)
class PaperPolynomial(Reference):
    """Eqs 55-56: low -> high in ``rise`` s, hold ``hold`` s, high -> low, hold; repeats.

    Parameters
    ----------
    low, high : float
        The two positions [m].
    rise : float
        Duration of each transition [s], > 0.
    hold : float
        Duration of each hold [s], >= 0.

    Raises
    ------
    InputError
        A value that is not finite or out of range, named.
    """

    low: float = 0.05
    high: float = 0.95
    rise: float = 2.0
    hold: float = 2.0

    name = "paper-polynomial"

    def __post_init__(self) -> None:
        for key, lower, lower_open in (("low", -np.inf, False), ("high", -np.inf, False), ("rise", 0.0, True),
                                       ("hold", 0.0, False)):
            unit = "m" if key in ("low", "high") else "s"
            object.__setattr__(self, key, check_number(f"reference.{key}", getattr(self, key), unit, lower=lower,
                                                       lower_open=lower_open))

    @property
    def period(self) -> float:
        """One cycle [s]: two transitions and two holds."""
        return 2 * (self.rise + self.hold)

    def evaluate(self, t: Any) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        tc = np.mod(t, self.period)
        amp = self.high - self.low
        up = tc < self.rise + self.hold
        t0 = np.where(up, 0.0, self.rise + self.hold)
        s = smooth_step((tc - t0) / self.rise)
        scale = amp / self.rise ** np.arange(4)[:, None]
        sign = np.where(up, 1.0, -1.0)
        out = sign * s * scale
        out[0] += np.where(up, self.low, self.high)
        return out


@dataclass(frozen=True)
class PaperSine(Reference):
    """y_d = centre + amplitude sin(omega t) (paper: 0.45 m at 2 rad/s; centred at mid-stroke).

    Parameters
    ----------
    amplitude : float
        [m], >= 0.
    omega : float
        Angular frequency [rad/s], finite.
    centre : float
        [m], finite.

    Raises
    ------
    InputError
        A value that is not finite or out of range, named.
    """

    amplitude: float = 0.45
    omega: float = 2.0
    centre: float = 0.5

    name = "paper-sine"

    def __post_init__(self) -> None:
        for key, unit, lower in (("amplitude", "m", 0.0), ("omega", "rad/s", -np.inf), ("centre", "m", -np.inf)):
            object.__setattr__(self, key, check_number(f"reference.{key}", getattr(self, key), unit, lower=lower))

    def evaluate(self, t: Any) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        a, w = self.amplitude, self.omega
        ph = w * t
        return np.array([self.centre + a * np.sin(ph), a * w * np.cos(ph), -a * w**2 * np.sin(ph),
                         -a * w**3 * np.cos(ph)])


@dataclass(frozen=True)
class StepTrain(Reference):
    """Position steps about ``centre`` [m]: after ``lead`` [s] at rest, ``steps`` moves alternately up to
    centre + amplitude and back to centre, each along the paper's smooth step s(tau) (eq. 55, C3) over
    ``rise`` [s] and followed by a ``hold`` [s] (a presliding step-response test: the position steps stay
    below break-away, and each excites the bristle mode whose ring-down carries sigma1).

    Raises
    ------
    InputError
        A value that is not finite or out of range, named.
    """

    centre: float
    amplitude: float
    rise: float = 0.02
    hold: float = 0.6
    steps: int = 16
    lead: float = 1.0

    name = "step-train"

    def __post_init__(self) -> None:
        for key, unit, lower in (("centre", "m", -np.inf), ("amplitude", "m", 0.0), ("rise", "s", 1e-4),
                                 ("hold", "s", 0.0), ("lead", "s", 0.0)):
            object.__setattr__(self, key, check_number(f"reference.{key}", getattr(self, key), unit, lower=lower))
        if isinstance(self.steps, bool) or not isinstance(self.steps, (int, np.integer)) or self.steps < 1:
            raise InputError(f"reference.steps: expected a positive integer, found {self.steps!r}")

    @property
    def duration(self) -> float:
        """Time to the end of the last hold [s]."""
        return self.lead + self.steps * (self.rise + self.hold)

    def evaluate(self, t: Any) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((4, t.size))
        out[0] = self.centre
        scale = np.array([1.0, 1.0 / self.rise, 1.0 / self.rise**2, 1.0 / self.rise**3])[:, None]
        for k in range(self.steps):
            t0 = self.lead + k * (self.rise + self.hold)
            if t0 > t.max(initial=-np.inf):
                break
            sign = 1.0 if k % 2 == 0 else -1.0
            out += sign * self.amplitude * scale * smooth_step((t - t0) / self.rise)
        return out


@dataclass(frozen=True)
class CallableReference(Reference):
    """Wraps a user function f(t) -> (y_d, dy_d, ddy_d, dddy_d) for an array t [s].

    Parameters
    ----------
    function : callable
        t [s] (array) -> array_like of shape (4, t.size) [m, m/s, m/s^2, m/s^3].
    name : str
        Shown in messages and in the result's ``attrs``.
    """

    function: Callable[[np.ndarray], Any]
    name: str = "callable"

    def evaluate(self, t: Any) -> np.ndarray:
        """The wrapped function's y_d and first three derivatives at times t [s].

        Parameters
        ----------
        t : times [s], scalar or array of N

        Returns
        -------
        numpy.ndarray : shape (4, N), rows y_d [m], dy_d [m/s], ddy_d [m/s^2], dddy_d [m/s^3]

        Raises
        ------
        InputError : the callable raised, or returned another shape than (4, N).
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        try:
            out = np.asarray(self.function(t), dtype=float)
        except Exception as exc:
            raise InputError(f"reference: the callable raised {type(exc).__name__}: {exc}") from exc
        if out.shape != (4, t.size):
            raise InputError(f"reference: expected the callable to return (y_d, dy_d, ddy_d, dddy_d) "
                             f"for {t.size} times, i.e. shape (4, {t.size}), found shape {out.shape}")
        return out


def make_reference(reference: Any, stroke: float = 1.0) -> Reference:
    """A Reference from a name ("paper-polynomial", "paper-sine"), a Reference, or a callable.

    Parameters
    ----------
    reference : str, Reference or callable
        The sine is centred at mid-stroke of a rig with the given stroke; the polynomial keeps
        the paper's 0.05 m and 0.95 m (scaled to the stroke).
    stroke : float
        The rig's stroke [m].

    Returns
    -------
    Reference

    Raises
    ------
    InputError
        An unknown name or an unsupported type.
    """
    if isinstance(reference, Reference):
        return reference
    if reference == "paper-polynomial":
        return PaperPolynomial(low=0.05 * stroke, high=0.95 * stroke)
    if reference == "paper-sine":
        return PaperSine(amplitude=0.45 * stroke, centre=0.5 * stroke)
    if callable(reference):
        return CallableReference(reference)
    raise InputError(f"reference: expected 'paper-polynomial', 'paper-sine', a Reference or a callable, "
                     f"found {reference!r}")


def sample_reference(reference: Reference, t: np.ndarray, stroke: float) -> np.ndarray:
    """Evaluate on the sample times and check it is finite and inside [0, stroke] [m].

    Parameters
    ----------
    reference : Reference
    t : numpy.ndarray
        Sample times [s].
    stroke : float
        [m].

    Returns
    -------
    numpy.ndarray
        Shape (4, N): y_d [m], dy_d [m/s], ddy_d [m/s^2], dddy_d [m/s^3].

    Raises
    ------
    InputError
        A non-finite value or a position outside the stroke, naming the time.
    """
    out = reference.evaluate(t)
    if not np.all(np.isfinite(out)):
        bad = int(np.argmax(~np.all(np.isfinite(out), axis=0)))
        raise InputError(f"reference {reference.name}: expected finite values, found a non-finite one at t = {t[bad]:g} s")
    y = out[0]
    outside = (y < 0.0) | (y > stroke)
    if outside.any():
        i = int(np.argmax(outside))
        raise InputError(f"reference {reference.name}: expected positions inside the stroke [0, {stroke:g}] m, "
                         f"found y_d = {y[i]:g} m at t = {t[i]:g} s")
    return out
