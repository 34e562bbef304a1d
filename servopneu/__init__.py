"""servopneu: a calibration workbench for servopneumatic positioning rigs.

The subpackages live at the repository's top level and install as
``servopneu.plant``, ``servopneu.controller``, ``servopneu.datasets`` and
``servopneu.identify`` (see docs/reference/api/index.md).
"""

__version__ = "0.1.0"
