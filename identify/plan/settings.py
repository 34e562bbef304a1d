"""What a plan is sized with besides the rig file: the valve's command range, dead-zone guess and rated
flow, the stroke margin, the speed limit, and the experiment settings (defaults: the synthetic data
sets' experiments, datasets/experiments.py).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any

from servopneu.plant.errors import InputError
from servopneu.plant.parameters import check_keys, check_number

#: the experiments a plan can hold, in the order a lab runs them
EXPERIMENTS: tuple[str, ...] = ("valve", "motion", "presliding", "tracking")
#: which identify command reads each experiment's recordings
READER: Mapping[str, str] = MappingProxyType({"valve": "identify valve", "motion": "identify friction",
                                              "presliding": "identify friction", "tracking": "identify validate"})
#: ISO 8778 reference density [kg/m^3] (docs/explanation/models.md#valve-mass-flow, ISO 6358): standard litres -> mass
RHO_0 = 1.185
#: supply pressure at which a valve's nominal flow is rated [Pa absolute] (6 bar gauge; ISO 6358 / datasheets)
P_RATED = 7.0e5


#: a short session (``identify plan --quick``): 7 ramp speeds from 5 mm/s with 2 s measuring windows, two
#: presliding sines at 0.25 Hz and one train of 0.3 mm steps, 8 s tracking runs; the valve runs as in the full
#: plan. About a third of the full plan's recording, for a first calibration or a check of the workflow.
QUICK: Mapping[str, Any] = MappingProxyType({
    "motion_speeds": 7, "min_speed": 0.005, "cruise_time": 2.0, "presliding_amplitudes": (5e-4, 3e-3),
    "presliding_frequencies": (0.25,), "presliding_step_amplitudes": (3e-4,), "tracking_duration": 8.0})


class PlanError(InputError):
    """A rig file or setting that cannot give a plan: names the key and what to change."""


@dataclass(frozen=True)
class PlanSettings:
    """The plan's settings (SI units except where named).

    u_max : the valve's command range is [-u_max, u_max] [V] about its null; dead_zone_guess : the
    dead zone stated by the lab [V] (the paper's valve: 4 % of 5 V); nominal_flow : the valve's rated
    flow [standard L/min] (the paper's measured 420 L/min); settle_time_constants : holds are this many
    chamber time constants [-]; min_hold, max_hold : [s]; valve_amplitudes : number of step amplitudes;
    first_amplitude_offset : the smallest step is this far above the dead-zone guess [V];
    clamp_fractions : clamp positions as fractions of the stroke; stroke_margin : the distance every
    reference keeps from both ends [m] (None: 5 % of the stroke); max_speed : the speed no reference
    exceeds [m/s]; min_speed : the slowest ramp [m/s]; motion_speeds : number of ramp speeds; max_ramp_speed :
    the fastest ramp [m/s]; cruise_time : measuring time aimed at per move [s]; min_measure_time : the
    shortest measuring window accepted [s]; max_accel : [m/s^2]; min_accel_time : [s]; lag_distance :
    catch-up margin [m]; presliding_amplitudes : [m]; presliding_frequencies : [Hz]; presliding_cycles : [-];
    presliding_step_amplitudes : position steps of the presliding step-response runs [m] (empty: none);
    presliding_step_rise : each step's rise time [s]; presliding_step_hold : rest after each step [s];
    presliding_steps : steps per run [-];
    tracking_duration : [s]; min_force_ratio : A (ps - p_atm) must exceed this times the nominal Fs [-].
    """

    u_max: float = 5.0
    dead_zone_guess: float = 0.2
    nominal_flow: float = 420.0
    settle_time_constants: float = 1.5
    min_hold: float = 0.5
    max_hold: float = 30.0
    reset_amplitude: float | None = None
    valve_amplitudes: int = 5
    first_amplitude_offset: float = 0.4
    clamp_fractions: tuple[float, ...] = (0.25, 0.75)
    stroke_margin: float | None = None
    max_speed: float = 1.0
    min_speed: float = 0.002
    motion_speeds: int = 12
    max_ramp_speed: float = 0.5
    cruise_time: float = 10.0
    min_measure_time: float = 0.5
    max_accel: float = 2.0
    min_accel_time: float = 0.2
    lag_distance: float = 0.05
    presliding_amplitudes: tuple[float, ...] = (2e-4, 5e-4, 1e-3, 3e-3)
    presliding_frequencies: tuple[float, ...] = (0.1, 0.5)
    presliding_cycles: float = 2.0
    presliding_step_amplitudes: tuple[float, ...] = (1e-4, 3e-4)
    presliding_step_rise: float = 0.02
    presliding_step_hold: float = 0.6
    presliding_steps: int = 16
    tracking_duration: float = 16.0
    min_force_ratio: float = 3.0

    def __post_init__(self) -> None:
        pos = dict(lower=0.0, lower_open=True, error=PlanError)
        for name, unit in (("u_max", "V"), ("nominal_flow", "L/min"), ("settle_time_constants", "-"),
                           ("min_hold", "s"), ("max_hold", "s"), ("first_amplitude_offset", "V"),
                           ("max_speed", "m/s"), ("min_speed", "m/s"), ("max_ramp_speed", "m/s"),
                           ("cruise_time", "s"), ("min_measure_time", "s"), ("max_accel", "m/s^2"),
                           ("min_accel_time", "s"), ("presliding_cycles", "-"), ("tracking_duration", "s"),
                           ("presliding_step_rise", "s"), ("presliding_step_hold", "s"),
                           ("min_force_ratio", "-")):
            object.__setattr__(self, name, check_number(f"plan {name}", getattr(self, name), unit, **pos))
        object.__setattr__(self, "dead_zone_guess", check_number(
            "plan dead_zone_guess", self.dead_zone_guess, "V", lower=0.0, upper=self.u_max, upper_open=True,
            error=PlanError))
        object.__setattr__(self, "lag_distance", check_number("plan lag_distance", self.lag_distance, "m", lower=0.0,
                                                              error=PlanError))
        if self.reset_amplitude is not None:
            object.__setattr__(self, "reset_amplitude", check_number(
                "plan reset_amplitude", self.reset_amplitude, "V", lower=self.dead_zone_guess, upper=self.u_max,
                lower_open=True, error=PlanError))
        if self.stroke_margin is not None:
            object.__setattr__(self, "stroke_margin", check_number("plan stroke_margin", self.stroke_margin, "m",
                                                                   lower=0.0, error=PlanError))
        if self.max_hold < self.min_hold:
            raise PlanError(f"plan max_hold: expected >= min_hold = {self.min_hold:g} s, found {self.max_hold:g} s")
        for name, least in (("valve_amplitudes", 2), ("motion_speeds", 2), ("presliding_steps", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise PlanError(f"plan {name}: expected an integer >= {least}, found {value!r}")
        steps = self.presliding_step_amplitudes
        if isinstance(steps, (str, bytes)) or not hasattr(steps, "__iter__"):
            raise PlanError(f"plan presliding_step_amplitudes: expected a sequence [m] (empty: no step runs), "
                            f"found {steps!r}")
        object.__setattr__(self, "presliding_step_amplitudes", tuple(
            check_number("plan presliding_step_amplitudes", v, "m", lower=0.0, lower_open=True, error=PlanError)
            for v in steps))
        for name, unit, upper in (("clamp_fractions", "-", 1.0), ("presliding_amplitudes", "m", math.inf),
                                  ("presliding_frequencies", "Hz", math.inf)):
            values = getattr(self, name)
            if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__") or not len(values):
                raise PlanError(f"plan {name}: expected a non-empty sequence [{unit}], found {values!r}")
            object.__setattr__(self, name, tuple(
                check_number(f"plan {name}", v, unit, lower=0.0, lower_open=True, upper=upper,
                             upper_open=upper < math.inf, error=PlanError) for v in values))

    @classmethod
    def from_options(cls, options: Mapping[str, Any]) -> PlanSettings:
        """Settings from keyword options (None values take the default).

        Parameters
        ----------
        options : field name -> value

        Returns
        -------
        PlanSettings

        Raises
        ------
        PlanError : an unknown option (naming the closest) or a value out of range.
        """
        check_keys(options, [f.name for f in fields(cls)], "plan option", error=PlanError)
        return cls(**{k: v for k, v in options.items() if v is not None})

    def to_dict(self) -> dict[str, Any]:
        """The settings as a plain mapping (for plan.md and the MCAP metadata).

        Returns
        -------
        dict
        """
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}
