"""The one rule by which the workbench turns its results into JSON values.

Every JSON document the workbench writes (``metrics.json``, ``batch.json``, ``plan.json``,
``inspect --json``, a fit record, a log's experiment record, a data set's manifest) goes through
:func:`json_ready` and is then dumped with ``allow_nan=False``:

- a number that is not finite (NaN, +inf, -inf) becomes ``null``: JSON has no such numbers, and a
  reader that meets ``null`` knows the value was not computed (a fit % of a constant signal, the
  AIC of an exact fit), while a large stand-in such as ``1e308`` would read as a measurement;
- numpy scalars become the Python number or bool they hold (``numpy.float64`` -> ``float``,
  ``numpy.int64`` -> ``int``, ``numpy.bool_`` -> ``bool``); arrays, tuples and lists become lists;
- mappings become objects with string keys (``str(key)``); a path becomes its string;
- ``None``, ``str``, ``bool``, ``int`` and finite ``float`` stay as they are; anything else is a
  ``TypeError`` naming where it was found, rather than a document that fails to load later.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np


def json_ready(value: Any, where: str = "value") -> Any:
    """A copy of ``value`` made only of JSON values, by the rule of this module.

    Parameters
    ----------
    value : any nesting of mappings, sequences, numpy arrays and scalars, numbers, strings, paths
    where : the name of ``value`` in messages (``"metrics"``); nested items are named ``where.key``
        and ``where[i]``

    Returns
    -------
    Any
        dict, list, str, int, float (finite), bool or None.

    Raises
    ------
    TypeError
        An object that has no JSON form (names its key path and type).
    """
    if value is None or isinstance(value, (str, bool)):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        number = float(value)
        return number if math.isfinite(number) else None
    if isinstance(value, Mapping):
        return {str(k): json_ready(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return [json_ready(v, f"{where}[{i}]") for i, v in enumerate(value.tolist())]
    if isinstance(value, (list, tuple)):
        return [json_ready(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise TypeError(f"{where}: expected a JSON value (mapping, sequence, number, string, bool or None), "
                    f"found {type(value).__name__}")
