"""Research for issue 13: the residual's peak over a window instead of its whole-run mean.

The ``transient`` default's first n_axes features are the ``residual`` kind's
``f_k = 1/2 ln(mean_n r_nk^2 / P_k)``: the run's wrench less the demo GP's mean at the
run's own inputs, averaged over the whole run. A failure that shows in one stretch (a
jam, a missing seating spike) is diluted by the rest of the run. The variant replaces
that group by the peak over windows of ``W`` consecutive steps of the residual
standardised by the demo GP's predictive variance of a measurement there::

    g_k = 1/2 ln( max over windows of (1/W) sum_{n in window} r_nk^2 / v_nk )

(``r``, ``v``: what ``evaluate`` caches for the ``band`` kind). Rises, drops, the click
guard and the variance prior are unchanged; still Naive Bayes on per-axis GP
features. ``W`` = 10 and 20 steps are the candidates, ``W`` = N (the whole run,
standardised) a control. The ``mapcli`` row::

    python benchmarks/research_windowed_residual.py /work/tune_seed1 \
        --cache /tmp/eval-cache/tuning-seed-1 [--failures 4]

Prints per variant and protocol (states, loo, demos) the pooled accuracy [Wilson 95 %],
escapes, false rejects and Brier. Not a runtime part of mapcli.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from typing import Any

import numpy as np
from _common import print_station, research_corpus

from mapcli.features import TRANSIENT_FLOOR

WINDOWS = (None, 10, 20, 0)  # None: shipped; 0: the whole run (control)


def windowed(residuals: np.ndarray, variances: np.ndarray, width: int) -> np.ndarray:
    """``g_k`` of the module notes for each run: (n_runs, N, n_axes) -> (n_runs, n_axes)."""
    z = residuals ** 2 / np.maximum(variances, 1e-300)
    n_steps = z.shape[1]
    width = n_steps if width <= 0 else min(width, n_steps)
    sums = np.cumsum(np.concatenate([np.zeros_like(z[:, :1]), z], axis=1), axis=1)
    means = (sums[:, width:] - sums[:, :-width]) / width           # (n_runs, windows, axes)
    return 0.5 * np.log(np.maximum(means.max(axis=1), TRANSIENT_FLOOR))


def with_windowed(data: Any, width: int | None) -> Any:
    if width is None:
        return data
    transient = np.array(data.features["transient"], dtype=float)
    n_axes = data.residuals.shape[2]
    transient[:, :n_axes] = windowed(data.residuals, data.residual_var, width)
    return replace(data, features={**data.features, "transient": transient})


def main(argv: list[str]) -> int:
    _, data = research_corpus(argv, __doc__.split("\n")[0])
    for width in WINDOWS:
        label = ("shipped" if width is None else "whole run" if width == 0
                 else f"W = {width}")
        variant = [with_windowed(d, width) for d in data]
        print_station(variant, f"{label:10s}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
