"""Small numeric helpers of the per-part path, written so that they import nothing.

``np.median`` imports ``numpy.ma`` on its first call (its NaN check asks whether the
input is a masked array), about 15 ms of a fresh ``mapcli assess`` process here;
:func:`median` gives the same values without it.
"""

from __future__ import annotations

import numpy as np


def median(values: np.ndarray | list[float]) -> float:
    """The median of ``values`` (any shape, flattened; at least one, all finite), equal
    to ``float(np.median(values))``: the middle value, or the mean of the two middle
    values for an even count."""
    x = np.sort(np.asarray(values, dtype=float).ravel())
    if len(x) == 0:
        raise ValueError("the median of no values")
    mid = len(x) // 2
    return float(x[mid]) if len(x) % 2 else float((x[mid - 1] + x[mid]) / 2.0)
