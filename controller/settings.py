"""The cascade controller's settings: its default gains (the one place they are written) and
the rig file's ``[controller]`` table (docs/reference/rig-file.md).

The defaults are the paper's Experimental Results (KD = 40 N s/m, lambda = 20 1/s,
Kp = 150 1/s, K = 2.22e-6) with docs/reference/rig-file.md's kv, velocity filter and this project's
extensions ``inverse_blend`` and ``complementary_tau`` (README). Both
:class:`~servopneu.controller.CascadeController` and :class:`ControllerSettings` take
their defaults from here, and both check values with :func:`check_setting`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from servopneu.plant.errors import ParameterError
from servopneu.plant.parameters import check_keys, check_number

#: sliding-surface gain KD [N s/m] (paper eq. 26)
DEFAULT_KD = 40.0
#: tracking-error bandwidth lambda [1/s] (paper eq. 27)
DEFAULT_LAMBDA = 20.0
#: pressure-loop gain Kp [1/s] (paper eq. 31)
DEFAULT_KP = 150.0
#: LuGre observer gain K (paper eq. 23)
DEFAULT_K = 2.22e-6
#: slope kv [s/m] of the smoothed |v|, m(v) = (2/pi) v atan(kv v) (paper eq. 23)
DEFAULT_KV = 1000.0
#: first-order low-pass on the backward difference of y [s] (docs/reference/rig-file.md; 0 = raw difference)
DEFAULT_VELOCITY_FILTER_TAU = 0.005
#: add the LuGre observer's friction estimate (paper eqs 21, 23)
DEFAULT_FRICTION_COMPENSATION = True
#: |u_hat| band [Pa/s] where the valve inverse blends linearly to 0 V (0 = exact inverse of eq. 38)
DEFAULT_INVERSE_BLEND = 5.0e5
#: crossover [s] of the complementary velocity estimator (0 = the paper's filtered difference)
DEFAULT_COMPLEMENTARY_TAU = 0.0

#: the paper's gains by field name (read-only)
PAPER_GAINS: Mapping[str, float] = MappingProxyType(
    {"KD": DEFAULT_KD, "lam": DEFAULT_LAMBDA, "Kp": DEFAULT_KP, "K": DEFAULT_K})

#: field name -> (rig file key, unit, zero allowed) of the numeric settings
_NUMBERS: Mapping[str, tuple[str, str, bool]] = MappingProxyType({
    "KD": ("KD", "N s/m", False),
    "lam": ("lambda", "1/s", False),
    "Kp": ("Kp", "1/s", False),
    "K": ("K", "m/(N s)", False),
    "kv": ("kv", "s/m", False),
    "velocity_filter_tau": ("velocity_filter_tau", "s", True),
    "inverse_blend": ("inverse_blend", "Pa/s", True),
    "complementary_tau": ("complementary_tau", "s", True),
})
#: rig file key -> field name, for the keys that differ
_FIELD_OF_KEY = MappingProxyType({"lambda": "lam"})


def key_of(field_name: str) -> str:
    """The rig file key of a settings field (``lam`` -> ``lambda``, the others unchanged).

    Parameters
    ----------
    field_name : str
        A :class:`ControllerSettings` field name.

    Returns
    -------
    str
        The ``[controller]`` key.
    """
    return _NUMBERS[field_name][0] if field_name in _NUMBERS else field_name


def check_setting(field_name: str, value: Any, shown: str | None = None,
                  error: type[Exception] = ParameterError) -> float | bool:
    """Check one controller setting; return it as float (bool for ``friction_compensation``).

    Parameters
    ----------
    field_name : str
        The setting (``KD``, ``lam``, ``Kp``, ``K``, ``kv``, ``velocity_filter_tau``,
        ``friction_compensation``, ``inverse_blend``, ``complementary_tau``).
    value : Any
        The value found.
    shown : str, optional
        The name the user wrote (``"lambda"`` in a rig file, ``"lam"`` as an argument);
        default the field name.
    error : type
        The exception class to raise (an :class:`~servopneu.plant.errors.InputError` subclass).

    Returns
    -------
    float or bool
        The checked value: gains positive and finite, ``velocity_filter_tau``,
        ``inverse_blend`` [Pa/s] and ``complementary_tau`` [s] non-negative and finite.

    Raises
    ------
    ParameterError (or ``error``)
        One line naming ``shown``, what was expected and what was found.
    """
    shown = field_name if shown is None else shown
    if field_name == "friction_compensation":
        if not isinstance(value, bool):
            raise error(f"{shown}: expected true or false, found {value!r}")
        return value
    _, unit, zero_ok = _NUMBERS[field_name]
    return check_number(shown, value, unit, lower=0.0, lower_open=not zero_ok, error=error)


@dataclass(frozen=True)
class ControllerSettings:
    """The cascade controller that ran on the rig (paper eqs 21-38), as validation replays it.

    The ``[controller]`` table of a rig file; every key is optional and takes the default of
    this module when absent. Field names match :class:`~servopneu.controller.CascadeController`
    (``lam`` is the rig file's ``lambda``).

    Parameters
    ----------
    KD : float
        Sliding-surface gain [N s/m] (eq. 26), > 0.
    lam : float
        Tracking-error bandwidth [1/s] (eq. 27; key ``lambda``), > 0.
    Kp : float
        Pressure-loop gain [1/s] (eq. 31), > 0.
    K : float
        LuGre observer gain (eq. 23), > 0.
    kv : float
        Slope [s/m] of m(v) = (2/pi) v atan(kv v), > 0.
    velocity_filter_tau : float
        Low-pass on the backward difference of y [s], >= 0 (0 = raw difference).
    friction_compensation : bool
        Add the observer's friction estimate (eqs 21, 23).
    inverse_blend : float
        Band [Pa/s] around u_hat = 0 where the valve inverse blends to 0 V, >= 0.
    complementary_tau : float
        Crossover [s] of the complementary velocity estimator, >= 0 (0 = filtered difference).
    model_bundle : str or None
        Path of the parameter bundle the recorded run's controller used, relative to the rig
        file (docs/reference/rig-file.md); None = the bundle under validation. Only the string is kept here,
        validation resolves it.

    Raises
    ------
    ParameterError
        A value out of range, naming the rig file key (``lambda``, not ``lam``).
    """

    KD: float = DEFAULT_KD
    lam: float = DEFAULT_LAMBDA
    Kp: float = DEFAULT_KP
    K: float = DEFAULT_K
    kv: float = DEFAULT_KV
    velocity_filter_tau: float = DEFAULT_VELOCITY_FILTER_TAU
    friction_compensation: bool = DEFAULT_FRICTION_COMPENSATION
    inverse_blend: float = DEFAULT_INVERSE_BLEND
    complementary_tau: float = DEFAULT_COMPLEMENTARY_TAU
    model_bundle: str | None = None

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if f.name == "model_bundle":
                continue
            object.__setattr__(self, f.name, check_setting(f.name, getattr(self, f.name), key_of(f.name)))
        if self.model_bundle is not None and (not isinstance(self.model_bundle, str) or not self.model_bundle):
            raise ParameterError(f"model_bundle: expected the path of a bundle file as a non-empty string, "
                                 f"found {self.model_bundle!r}")

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The ``[controller]`` keys, in table order.

        Returns
        -------
        tuple of str
            ``KD``, ``lambda``, ``Kp``, ``K``, ``kv``, ``velocity_filter_tau``,
            ``friction_compensation``, ``inverse_blend``, ``complementary_tau``, ``model_bundle``.
        """
        return tuple(key_of(f.name) for f in dataclasses.fields(cls))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "[controller]") -> ControllerSettings:
        """From a ``[controller]`` table (key ``lambda``); missing keys take the defaults.

        Parameters
        ----------
        data : Mapping
            The table as parsed.
        where : str
            Prefix of error messages (the table's name).

        Returns
        -------
        ControllerSettings

        Raises
        ------
        ParameterError
            ``data`` is not a mapping, has an unknown key (naming the closest valid one, e.g.
            ``'Kd'`` -> ``'KD'``), or a value out of range (naming the key as written).
        """
        if not isinstance(data, Mapping):
            raise ParameterError(f"{where}: expected a table of controller settings, found {type(data).__name__}")
        check_keys(data, cls.keys(), where, error=ParameterError)
        try:
            return cls(**{_FIELD_OF_KEY.get(key, key): value for key, value in data.items()})
        except ParameterError as exc:
            raise ParameterError(f"{where} {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        """As a ``[controller]`` table (key ``lambda``; ``model_bundle`` only when given).

        Returns
        -------
        dict
            Rig file key -> value; ``from_dict(to_dict())`` gives these settings back.
        """
        out = {key_of(f.name): getattr(self, f.name) for f in dataclasses.fields(self)}
        if self.model_bundle is None:
            del out["model_bundle"]
        return out

    def gains(self) -> dict[str, Any]:
        """The keyword arguments of :class:`~servopneu.controller.CascadeController` (all but
        ``model_bundle``, which names the controller's bundle rather than a setting of it).

        Returns
        -------
        dict
            Field name -> value.
        """
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "model_bundle"}


def settings_from(obj: Any, where: str = "[controller]") -> ControllerSettings:
    """Strict conversion of a mapping or an object with settings attributes to :class:`ControllerSettings`.

    Parameters
    ----------
    obj : Mapping, ControllerSettings or object
        A ``[controller]``-style mapping (key ``lambda``), a :class:`ControllerSettings`, or any
        object whose public attributes are settings (a dataclass, a namespace; ``lam`` or ``lambda``).
    where : str
        Prefix of error messages.

    Returns
    -------
    ControllerSettings

    Raises
    ------
    ParameterError
        An unknown key or attribute (naming the closest valid key), a value out of range, or an
        object without attributes.
    """
    if isinstance(obj, ControllerSettings):
        return obj
    if isinstance(obj, Mapping):
        return ControllerSettings.from_dict(obj, where)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        attrs = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    elif hasattr(obj, "__dict__") and not isinstance(obj, type):
        attrs = {name: value for name, value in vars(obj).items() if not name.startswith("_")}
    else:
        raise ParameterError(f"{where}: expected a mapping or ControllerSettings, found {type(obj).__name__}")
    # an object names the field ``lam`` (as CascadeController does) or the rig file's ``lambda``
    if "lam" in attrs and "lambda" in attrs:
        raise ParameterError(f"{where}: both 'lam' and 'lambda' given; expected one of them")
    return ControllerSettings.from_dict({key_of(name): value for name, value in attrs.items()}, where)

