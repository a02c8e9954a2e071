"""The per-part path's numeric helpers against numpy's own."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.mark.parametrize("n", [1, 2, 3, 10, 11, 250])
def test_the_median_without_numpy_ma_is_numpys(n: int) -> None:
    from mapcli.numbers import median

    rng = np.random.default_rng(n)
    floats = rng.normal(size=n) * 1e3
    ints = rng.integers(3_900_000, 4_100_000, size=n, dtype=np.int64)   # ns periods
    assert median(floats) == float(np.median(floats))
    assert median(ints) == float(np.median(ints))
    assert median(list(floats)) == float(np.median(floats))
    with pytest.raises(ValueError, match="no values"):
        median(np.zeros(0))
