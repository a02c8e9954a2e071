"""Experiment behind docs/performance.md, figure 1, "fix 1": loose polish of the extra starts.

Fits the six axes of the demo and first two reproductions of every sample
dataset at N = 150 with mapcli's polish and with a variant (first start polished
fully; later starts to ftol=1e-4, maxiter=30; a later start that beats the first
is polished again fully). Prints how many axes come out identical, the range of
the eq. 4 difference, and the median fit time of each (best of 3 per run).

    python benchmarks/experiment_loose_polish.py
"""

from __future__ import annotations

import math
import time

import numpy as np
from _common import fit_inputs
from scipy.optimize import minimize

from mapcli.model import optimise as opt
from mapcli.model.gp import WrenchModel
from mapcli.model.kernel import KERNEL, InputScaling

ORIGINAL = opt.polish


def loose(d2, theta1_bounds, spectra, column, w, axis, restarts):  # noqa: ANN001, ANN201
    bounds = KERNEL.bounds(w, theta1_bounds)
    table, params = opt._screen(spectra, column, bounds, opt._ratio_grid(bounds))
    objective = opt.Objective(d2, w)
    seen = {}

    def negative(p):  # noqa: ANN001, ANN202
        value, grad = objective(p)
        seen[p.tobytes()] = (value, objective.last_jitter)
        return -value, -grad

    box = [(float(lo), float(hi)) for lo, hi in bounds]
    full = {"maxiter": opt._MAX_ITER}
    best = None
    for i, start in enumerate(opt._starts(table, params, float(bounds[2, 0]), 1 + restarts)):
        options = full if i == 0 else {"maxiter": 30, "ftol": 1e-4}
        result = minimize(negative, start, jac=True, method="L-BFGS-B", bounds=box,
                          options=options)
        if i > 0 and best is not None and np.isfinite(result.fun) and result.fun < best[0]:
            result = minimize(negative, result.x, jac=True, method="L-BFGS-B", bounds=box,
                              options=full)
        if np.isfinite(result.fun) and (best is None or result.fun < best[0]):
            best = (float(result.fun), np.asarray(result.x, dtype=float))
    assert best is not None
    cached = seen.get(best[1].tobytes())
    if cached is None:
        value, _ = objective(best[1])
        cached = (value, objective.last_jitter)
    theta0, theta1, sigma2 = (math.exp(float(v)) for v in best[1])
    return opt.Optimum(theta0, theta1, sigma2, cached[0], cached[1])


def main() -> None:
    runs = fit_inputs(150, per_dataset=3, pattern="*/dataset*")
    models: dict[str, list] = {"mapcli": [], "loose": []}
    times: dict[str, list[float]] = {"mapcli": [], "loose": []}
    for _, run in runs:
        scaling = InputScaling.from_demo(run.t, run.position)
        for kind, func in (("mapcli", ORIGINAL), ("loose", loose)):
            opt.polish = func
            best = math.inf
            for _ in range(3):
                started = time.perf_counter()
                model = WrenchModel.fit(run.t, run.position, run.orientation, run.wrench,
                                        scaling)
                best = min(best, time.perf_counter() - started)
            times[kind].append(best)
            models[kind].append(model)
    pairs = [(a, b) for ma, mb in zip(models["mapcli"], models["loose"], strict=True)
             for a, b in zip(ma.axes, mb.axes, strict=True)]
    diffs = [b.log_likelihood - a.log_likelihood for a, b in pairs]
    print(f"runs {len(runs)}; axes identical {sum(a == b for a, b in pairs)} of {len(pairs)}")
    print(f"eq. 4 loose - mapcli: min {min(diffs):.3g}, max {max(diffs):.3g} nats")
    print(f"median ms per run: mapcli {1000 * np.median(times['mapcli']):.1f}, "
          f"loose {1000 * np.median(times['loose']):.1f}")


if __name__ == "__main__":
    main()
