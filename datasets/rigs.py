"""Synthetic rigs: a plant with a known truth, the sensors that observe it, and the lab's controller model.

A :class:`SyntheticRig` is what a lab has on its bench without knowing it exactly:

- ``truth`` — the plant's true parameters (geometry, valve, LuGre friction), the bundle that
  identification should recover and that is written beside each data set as ``truth.json``;
- ``sensors`` — a :class:`SensorModel`: a potentiometer on a 16-bit ADC over the stroke
  (quantisation L/65536), piezoresistive pressure sensors on a 16-bit ADC (0-10 bar absolute),
  a supply-pressure sensor, white noise on each and an optional slow offset on the pressure
  sensors;
- ``controller_bundle`` — what the lab's controller believes about the rig. A lab runs its
  controller with nominal parameters (the paper's bundle, docs/reference/bundle.md), not with the truth; it
  does know its own geometry and moving mass (they are in its rig file and in the logs'
  ``servopneu.rig`` metadata), so rigs whose geometry differs give the controller the true
  geometry with the nominal valve and friction.

:data:`RIGS` maps a rig name to its factory; :func:`get_rig` builds one by name.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd
from scipy.signal import lfilter

from servopneu.controller import SensorNoise
from servopneu.plant import Bundle, ISO6358Valve, LuGre, RigGeometry
from servopneu.plant.errors import InputError
from servopneu.plant.parameters import check_number
from servopneu.plant.valve import PAPER_NOMINAL_FLOW, PATHS, sonic_conductance_from_nominal_flow

#: creation stamp of the synthetic truth bundles: the logs' fixed epoch (logformat.DEFAULT_START_NS),
#: so that truth.json is byte-identical from run to run
TRUTH_CREATED = "2023-11-14T22:13:20+00:00"


def quantise(x: np.ndarray, lsb: float, full_scale: float) -> np.ndarray:
    """An ADC reading: round to the nearest code of step ``lsb`` and clip to [0, full_scale - lsb].

    x : the analogue value (signal + noise) [SI]; lsb : code step [SI] (0 = no quantisation,
    then only the clip to [0, full_scale] applies); full_scale : range of the converter [SI].
    Rounds as ``lsb * floor(x / lsb + 0.5)``, the same rule as the closed loop's sensors
    (controller/_kernel.py), so open- and closed-loop logs share one sensor model.
    """
    if lsb <= 0:
        return np.clip(x, 0.0, full_scale)
    return lsb * np.clip(np.floor(x / lsb + 0.5), 0.0, round(full_scale / lsb) - 1.0)


@dataclass(frozen=True)
class SensorModel:
    """What turns the rig's true signals into logged ones.

    position_std [m] : white noise of the position sensor; position_full_scale [m] : the position
    ADC spans [0, full scale] (the stroke) with ``position_bits`` bits, so its step is
    L / 2**16 for the default 16 bits; pressure_std [Pa] : white noise of each chamber sensor;
    pressure_full_scale [Pa absolute] and pressure_bits : the pressure ADC (0-10 bar absolute,
    16 bit: 15.3 Pa steps); supply_std [Pa] : white noise of the supply-pressure sensor (same ADC);
    pressure_offset_std [Pa], pressure_offset_tau [s] : slow offset of every pressure sensor,
    a first-order Gauss-Markov process (stationary std and correlation time; 0 = none), as a
    piezoresistive sensor's thermal zero drift.
    """

    position_std: float = 2.0e-5
    position_full_scale: float = 1.0
    position_bits: int = 16
    pressure_std: float = 300.0
    pressure_full_scale: float = 1.0e6
    pressure_bits: int = 16
    supply_std: float = 500.0
    pressure_offset_std: float = 0.0
    pressure_offset_tau: float = 60.0

    def __post_init__(self) -> None:
        for name, unit in (("position_std", "m"), ("pressure_std", "Pa"), ("supply_std", "Pa"),
                           ("pressure_offset_std", "Pa")):
            object.__setattr__(self, name, check_number(f"sensors.{name}", getattr(self, name), unit, lower=0.0))
        for name, unit in (("position_full_scale", "m"), ("pressure_full_scale", "Pa"), ("pressure_offset_tau", "s")):
            value = check_number(f"sensors.{name}", getattr(self, name), unit, lower=0.0, lower_open=True)
            object.__setattr__(self, name, value)
        for name in ("position_bits", "pressure_bits"):
            bits = getattr(self, name)
            if isinstance(bits, bool) or not isinstance(bits, int) or not 1 <= bits <= 32:
                raise InputError(f"sensors.{name}: expected an integer number of bits in 1..32, found {bits!r}")

    @classmethod
    def typical(cls, stroke: float = 1.0, **changes: Any) -> SensorModel:
        """A potentiometer on a 16-bit ADC over the stroke [m] (20 um noise), 0-10 bar absolute
        16-bit pressure sensors (300 Pa noise, 0.03 % of span) — the values of
        :meth:`servopneu.controller.SensorNoise.typical` — and a 500 Pa supply sensor.

        Parameters
        ----------
        stroke : position full scale [m]; changes : fields to override

        Returns
        -------
        SensorModel

        Raises
        ------
        InputError : a field out of range (named ``sensors.<field>``).
        """
        return cls(position_full_scale=float(stroke), **changes)

    @property
    def position_lsb(self) -> float:
        """Position ADC step [m] (L / 65536 for a 16-bit ADC over the stroke L)."""
        return self.position_full_scale / 2**self.position_bits

    @property
    def pressure_lsb(self) -> float:
        """Pressure ADC step [Pa]."""
        return self.pressure_full_scale / 2**self.pressure_bits

    def closed_loop_noise(self) -> SensorNoise:
        """The same sensors as the closed loop's :class:`SensorNoise` (what the controller reads).

        The slow offset goes in through ``closed_loop(..., sensor_offsets=...)`` (see
        :meth:`closed_loop_offsets`), so the controller reads the drifting sensors as on a real rig.

        Returns
        -------
        SensorNoise : position and pressure std and ADC steps
        """
        return SensorNoise(position_std=self.position_std, pressure_std=self.pressure_std,
                           position_lsb=self.position_lsb, pressure_lsb=self.pressure_lsb)

    def pressure_offsets(self, t: np.ndarray, rng: np.random.Generator, sensors: int = 3) -> np.ndarray:
        """Slow offsets [Pa] of ``sensors`` pressure sensors at times t [s].

        Exact discretisation of the Gauss-Markov process db = -b/tau dt + sigma sqrt(2/tau) dW:
        b[k+1] = a b[k] + sqrt(1 - a^2) sigma w[k], a = exp(-dt/tau), b[0] ~ N(0, sigma^2).
        Zeros (and no random draws) when ``pressure_offset_std`` is 0.

        Parameters
        ----------
        t : sample times [s], N of them (dt their median step); rng : the run's generator
        sensors : how many pressure sensors (default 3: p1, p2, ps)

        Returns
        -------
        numpy.ndarray : offsets [Pa], shape (sensors, N)
        """
        t = np.asarray(t, dtype=float)
        if self.pressure_offset_std == 0.0 or t.size == 0:
            return np.zeros((sensors, t.size))
        dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
        a = math.exp(-dt / self.pressure_offset_tau)
        w = rng.standard_normal((sensors, t.size))
        w[:, 1:] *= math.sqrt(1.0 - a * a)
        return self.pressure_offset_std * lfilter([1.0], [1.0, -a], w, axis=1)

    def apply(self, frame: pd.DataFrame, rng: np.random.Generator) -> pd.DataFrame:
        """Logged signals from true ones: noise, offset and quantisation on y, p1, p2, ps.

        Draws in a fixed order (y, then p1 and p2, then ps, then the offsets), so a seed
        gives the same log whatever columns follow.

        Parameters
        ----------
        frame : true signals, column ``t`` [s] and any of ``y`` [m], ``p1``, ``p2``, ``ps``
            [Pa absolute]; other columns (``u``, ``y_ref``, ...) pass unchanged (a command and a
            reference are numbers in the controller, not measurements)
        rng : the run's generator

        Returns
        -------
        pandas.DataFrame : a copy of ``frame`` with the measured y [m], p1, p2, ps [Pa absolute]
        """
        out = frame.copy()
        n = len(out)
        if "y" in out:
            noisy = out["y"].to_numpy(dtype=float) + rng.normal(0.0, 1.0, n) * self.position_std
            out["y"] = quantise(noisy, self.position_lsb, self.position_full_scale)
        chambers = [name for name in ("p1", "p2") if name in out]
        noise = rng.normal(0.0, 1.0, (2, n)) * self.pressure_std
        supply_noise = rng.normal(0.0, 1.0, n) * self.supply_std
        offsets = self.pressure_offsets(out["t"].to_numpy(dtype=float), rng)
        for i, name in enumerate(chambers):
            noisy = out[name].to_numpy(dtype=float) + noise[i] + offsets[i]
            out[name] = quantise(noisy, self.pressure_lsb, self.pressure_full_scale)
        if "ps" in out:
            noisy = out["ps"].to_numpy(dtype=float) + supply_noise + offsets[2]
            out["ps"] = quantise(noisy, self.pressure_lsb, self.pressure_full_scale)
        return out

    def closed_loop_offsets(self, t: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Slow sensor offsets of a closed-loop run.

        Parameters
        ----------
        t : sample times [s], N of them; rng : the run's generator

        Returns
        -------
        tuple of numpy.ndarray : (3, N) for y, p1, p2 — what ``closed_loop(sensor_offsets=...)`` takes —
            and (N,) for the logged ps [m, Pa]
        """
        offsets = self.pressure_offsets(np.asarray(t, dtype=float), rng)
        return np.vstack([np.zeros(offsets.shape[1]), offsets[0], offsets[1]]), offsets[2]

    def log_closed_loop(self, result: pd.DataFrame, supply_pressure: float, rng: np.random.Generator,
                        supply_offset: np.ndarray | None = None) -> pd.DataFrame:
        """The logged frame of a closed-loop run: what the controller read, as a recorder logs it.

        Parameters
        ----------
        result : :func:`servopneu.controller.closed_loop` output run with :meth:`closed_loop_noise`
            (and :meth:`closed_loop_offsets`); its ``y_meas``, ``p1_meas``, ``p2_meas`` are the readings
            the controller used, so they are logged as they are
        supply_pressure : true ps [Pa]; rng : the run's generator (supply noise)
        supply_offset : the ps sensor's slow offset [Pa], shape (N,); None for none

        Returns
        -------
        pandas.DataFrame : columns t, y, p1, p2, ps, u, y_ref
        """
        t = result["t"].to_numpy(dtype=float)
        n = t.size
        supply_noise = rng.normal(0.0, 1.0, n) * self.supply_std
        offset = np.zeros(n) if supply_offset is None else np.asarray(supply_offset, dtype=float)
        columns = {"t": t, "y": result["y_meas"].to_numpy(dtype=float)}
        for name in ("p1", "p2"):
            columns[name] = result[f"{name}_meas"].to_numpy(dtype=float)
        columns["ps"] = quantise(supply_pressure + supply_noise + offset, self.pressure_lsb,
                                 self.pressure_full_scale)
        columns["u"] = result["u"].to_numpy(dtype=float)
        columns["y_ref"] = result["y_ref"].to_numpy(dtype=float)
        return pd.DataFrame(columns)

    def to_dict(self) -> dict[str, Any]:
        """The settings, with the derived ADC steps (for the experiment record).

        Returns
        -------
        dict : every field by name and position_lsb [m], pressure_lsb [Pa]
        """
        return {
            "position_std": self.position_std, "position_full_scale": self.position_full_scale,
            "position_bits": self.position_bits, "position_lsb": self.position_lsb,
            "pressure_std": self.pressure_std, "pressure_full_scale": self.pressure_full_scale,
            "pressure_bits": self.pressure_bits, "pressure_lsb": self.pressure_lsb,
            "supply_std": self.supply_std, "pressure_offset_std": self.pressure_offset_std,
            "pressure_offset_tau": self.pressure_offset_tau,
        }


def _truth(bundle: Bundle, source: str) -> Bundle:
    """A truth bundle with a fixed provenance (deterministic truth.json)."""
    return bundle.replace(provenance={"created": TRUTH_CREATED, "software": bundle.provenance.get("software"),
                                      "source": source, "logs": []})


@dataclass(frozen=True)
class SyntheticRig:
    """A simulated rig with a known truth.

    name : rig name (``RIGS`` key); truth : the plant's true parameters; sensors : how the
    logged signals are measured; controller_bundle : the lab controller's model of the rig
    (default: the paper's nominal bundle); description : one line on what differs from the paper.
    """

    name: str
    truth: Bundle
    sensors: SensorModel
    controller_bundle: Bundle = field(default_factory=Bundle.paper)
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InputError(f"rig name: expected a non-empty string, found {self.name!r}")
        for name in ("truth", "controller_bundle"):
            if not isinstance(getattr(self, name), Bundle):
                raise InputError(f"rig {self.name}: {name}: expected a servopneu.plant.Bundle, "
                                 f"found {type(getattr(self, name)).__name__}")
        if not isinstance(self.sensors, SensorModel):
            raise InputError(f"rig {self.name}: sensors: expected a SensorModel, found {type(self.sensors).__name__}")
        if not math.isclose(self.truth.rig.supply_pressure, self.truth.valve.supply_pressure, rel_tol=1e-12):
            raise InputError(f"rig {self.name}: the rig's supply pressure ({self.truth.rig.supply_pressure:g} Pa) "
                             f"differs from the valve's ({self.truth.valve.supply_pressure:g} Pa)")

    @property
    def geometry(self) -> RigGeometry:
        """The true rig geometry (what the logs carry as ``servopneu.rig``)."""
        return self.truth.rig

    def apply(self, frame: pd.DataFrame, rng: np.random.Generator) -> pd.DataFrame:
        """Logged signals from true ones (:meth:`SensorModel.apply`); adds the true supply
        pressure ``ps`` [Pa] (constant: an ideal regulator) if the frame lacks it.

        Parameters
        ----------
        frame : true signals, column ``t`` [s] and any of y [m], p1, p2, ps [Pa absolute]
        rng : the run's generator

        Returns
        -------
        pandas.DataFrame : the logged signals, with ``ps``
        """
        if "ps" not in frame:
            frame = frame.assign(ps=self.truth.rig.supply_pressure)
        return self.sensors.apply(frame, rng)

    def to_dict(self) -> dict[str, Any]:
        """The rig for the experiment record.

        Returns
        -------
        dict : name, description, sensors (:meth:`SensorModel.to_dict`) and truth (without provenance)
        """
        truth = self.truth.to_dict()
        truth.pop("provenance", None)
        return {"name": self.name, "description": self.description, "sensors": self.sensors.to_dict(),
                "truth": truth}


def paper_rig() -> SyntheticRig:
    """The paper's rig as the truth (``Bundle.paper()``), typical sensors, no pressure offset.

    Returns
    -------
    SyntheticRig : named "paper"
    """
    truth = _truth(Bundle.paper(), "servopneu.datasets.rigs.paper_rig()")
    return SyntheticRig("paper", truth, SensorModel.typical(truth.rig.stroke),
                        description="the paper's rig: truth = Bundle.paper()")


def iso_valve_rig() -> SyntheticRig:
    """The paper's cylinder and friction with a different valve: ISO 6358 with critical ratio
    b = 0.4 (the paper's bundle is a Perondi-Guenther fit to b = 0.3), the paper's 420 L/min
    nominal flow (docs/explanation/models.md#valve-mass-flow, ISO 6358), and asymmetric sonic conductances: supply -> chamber 1
    and chamber 2 -> exhaust +10 %, chamber 1 -> exhaust and supply -> chamber 2 -10 %.

    Returns
    -------
    SyntheticRig : named "iso-valve"
    """
    paper = Bundle.paper()
    b, m = 0.4, 0.5
    C = sonic_conductance_from_nominal_flow(PAPER_NOMINAL_FLOW, b, m)
    factors = dict(zip(PATHS, (1.10, 0.90, 0.90, 1.10)))
    base = ISO6358Valve.paper(b=b, m=m)
    valve = ISO6358Valve(base.opening, base.supply_pressure, base.atmospheric_pressure, base.supply_temperature,
                         base.command_range, paths={p: {"C": C * factors[p], "b": b, "m": m} for p in PATHS})
    truth = _truth(paper.replace(valve=valve), "servopneu.datasets.rigs.iso_valve_rig()")
    return SyntheticRig("iso-valve", truth, SensorModel.typical(truth.rig.stroke),
                        description="ISO 6358 valve, b = 0.4, conductances +-10 % asymmetric")


def sticky_rig() -> SyntheticRig:
    """A heavier, stickier rig: a 1.5 kg payload (M = 4.4 kg), Coulomb, static and viscous friction
    30 % above the paper's, Stribeck velocity 0.01 m/s (paper 0.02), and stiff bristles,
    sigma0 = 1e5 N/m (presliding range Fs/sigma0 = 0.5 mm, typical of seals; the paper's
    4500 N/m gives 8.6 mm). Still passive (sigma2 > sigma1 (Fs - Fc)/Fc, docs/explanation/models.md#lugre-friction-eqs-79).

    Stiff bristles make the friction's memory fast (time constant g/(sigma0 v), 0.1 s at
    5 mm/s against 1.7 s on the paper's rig) and the Stribeck drop steep, so under the
    uncompensated cascade loop the piston sticks and slips at 3-15 mm/s, as real pneumatic
    rigs do; the paper's rig does not. Its pressure sensors drift: a slow offset of 1 kPa std
    with a 60 s correlation time. The lab knows the mass (it weighed the carriage), so its
    controller has the true geometry with the nominal valve and friction.

    Returns
    -------
    SyntheticRig : named "sticky"
    """
    paper = Bundle.paper()
    f = paper.friction
    friction = LuGre(sigma0=1.0e5, sigma1=f.sigma1, sigma2=round(1.3 * f.sigma2, 9), Fc=round(1.3 * f.Fc, 9),
                     Fs=round(1.3 * f.Fs, 9), vs=0.01)
    rig = RigGeometry(**{**paper.rig.to_dict(), "moving_mass": 4.4})
    truth = _truth(paper.replace(rig=rig, friction=friction), "servopneu.datasets.rigs.sticky_rig()")
    sensors = SensorModel.typical(rig.stroke, pressure_offset_std=1000.0, pressure_offset_tau=60.0)
    return SyntheticRig("sticky", truth, sensors, controller_bundle=paper.replace(rig=rig),
                        description="M = 4.4 kg, friction +30 %, vs = 0.01 m/s, sigma0 = 1e5 N/m, "
                                    "drifting pressure sensors")


#: rig name -> factory (read-only; each call builds a fresh rig)
RIGS: Mapping[str, Callable[[], SyntheticRig]] = MappingProxyType(
    {"paper": paper_rig, "iso-valve": iso_valve_rig, "sticky": sticky_rig}
)


def get_rig(rig: str | SyntheticRig) -> SyntheticRig:
    """A rig by name (``RIGS``), or the rig itself.

    Parameters
    ----------
    rig : a ``RIGS`` name ("paper", "iso-valve", "sticky") or a :class:`SyntheticRig`

    Returns
    -------
    SyntheticRig : a fresh one for a name

    Raises
    ------
    InputError : an unknown name (the message lists the known ones).
    """
    if isinstance(rig, SyntheticRig):
        return rig
    if rig not in RIGS:
        raise InputError(f"unknown rig {rig!r}; known rigs: {', '.join(RIGS)}")
    return RIGS[rig]()
