"""The one place that configures numba for the package.

``cache=True`` keeps compiled machine code across processes (in ``__pycache__``
next to the sources, or in ``NUMBA_CACHE_DIR``), so only the first run after an
install pays the compile time.
"""

from __future__ import annotations

import numba

jit = numba.njit(cache=True, nogil=True, error_model='numpy')
