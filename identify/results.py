"""What every pipeline's result offers: :class:`PipelineResult`.

``identify_valve`` -> :class:`~.valve.pipeline.ValveFit`, ``identify_friction`` ->
:class:`~.friction.result.FrictionFit`, ``validate_bundle`` -> :class:`~.validate.core.Validation`,
``run_batch`` -> :class:`~.batch.run.BatchResult`, ``run_demo`` -> :class:`~.demo.DemoResult`: each
prints as its command does (``summary()``), gives its table (``to_pandas()``) and its JSON document
(``to_dict()``: JSON values only, :func:`~servopneu.plant.json_values.json_ready`), and writes
itself (``write(path)``: a bundle section, or an output folder).
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    import pandas as pd


@runtime_checkable
class PipelineResult(Protocol):
    """The protocol of a pipeline's result."""

    def summary(self) -> str:
        """The text the pipeline's command prints.

        Returns
        -------
        str
            Its lines joined by newlines.
        """
        ...

    def to_pandas(self) -> pd.DataFrame:
        """The result's main table.

        Returns
        -------
        pandas.DataFrame
            One row per parameter, log or rig, labelled, SI units named in the columns.
        """
        ...

    def to_dict(self) -> dict[str, Any]:
        """The result as JSON values.

        Returns
        -------
        dict
            What ``json.dumps(..., allow_nan=False)`` takes (non-finite numbers as null).
        """
        ...

    def write(self, path: str | os.PathLike[str]) -> Any:
        """Write the result where the pipeline's command writes it.

        Parameters
        ----------
        path : str or os.PathLike
            The bundle file (valve, friction) or the output folder (validation, batch, demo).

        Returns
        -------
        object
            The path written, or the files written by name.
        """
        ...
