"""Figure 1: six-axis GP fit of one run, mapcli against scikit-learn.

For each sample run (ingested at ``--samples`` steps, default 150) the six
wrench axes are fitted by

* mapcli: ``WrenchModel.fit(...)`` exactly as ``assess`` calls it (default
  ``jobs``, i.e. two threads here, default restarts unless ``--restarts``),
  embedding included; and, for a one-thread-each comparison, with ``jobs=1``;
* scikit-learn: ``GaussianProcessRegressor`` with
  ``ConstantKernel * RBF + WhiteKernel`` on the same embedded inputs, the same
  bounds (``RBF`` length scale ``l = theta1^-1/2``), ``alpha=0``,
  ``normalize_y=False``, ``n_restarts_optimizer`` = the same restarts,
  ``random_state=0``, started where the test suite starts it
  (``0.9 m2``, ``1 / median(d2)``, ``0.1 m2``). BLAS is pinned to one thread
  for it: on this 2-core VM its default two OpenBLAS threads were 4-9x slower.

Rounds are interleaved (mapcli, mapcli jobs=1, sklearn, mapcli, ...); the figure is
the median over runs of the per-run median time ratio. The optimum check
compares eq. 4 at both results axis by axis.

    python benchmarks/bench_fit.py                 # N = 150, default restarts
    python benchmarks/bench_fit.py --restarts 5
"""

from __future__ import annotations

import argparse
import math
import time
import warnings

import numpy as np
from _common import fit_inputs, median, met, print_machine, row
from threadpoolctl import threadpool_limits

from mapcli.model.axes import AXES
from mapcli.model.gp import WrenchModel
from mapcli.model.kernel import KERNEL, InputScaling, squared_distances
from mapcli.model.optimise import DEFAULT_RESTARTS, prepare

TARGET = 10.0


def sklearn_fit(inputs: np.ndarray, w: np.ndarray, bounds: np.ndarray, restarts: int) -> float:
    """Fit one axis with scikit-learn; returns its log marginal likelihood (eq. 4)."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    e = np.exp(bounds)
    m2 = float(np.mean(w * w))
    theta1 = 1.0 / float(np.median(squared_distances(inputs, inputs)))
    kernel = (ConstantKernel(0.9 * m2, tuple(e[0]))
              * RBF(1.0 / math.sqrt(theta1), (1.0 / math.sqrt(e[1, 1]), 1.0 / math.sqrt(e[1, 0])))
              + WhiteKernel(0.1 * m2, tuple(e[2])))
    gpr = GaussianProcessRegressor(kernel, alpha=0.0, normalize_y=False,
                                   n_restarts_optimizer=restarts, random_state=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # convergence warnings at the bounds
        gpr.fit(inputs, w)
    return float(gpr.log_marginal_likelihood_value_)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=150)
    parser.add_argument("--restarts", type=int, default=DEFAULT_RESTARTS)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--per-dataset", type=int, default=2,
                        help="runs per sample dataset: the demo and reproductions")
    args = parser.parse_args()
    print_machine(f"Figure 1: six-axis GP fit at N = {args.samples}, restarts = "
                  f"{args.restarts}, mapcli vs scikit-learn")
    runs = fit_inputs(args.samples, per_dataset=args.per_dataset)
    ratios, ratios_1, ours_t, ours1_t, theirs_t = [], [], [], [], []
    better = same = worse = 0
    shortfall = 0.0
    print(f"{'run':42s} {'mapcli ms':>9s} {'jobs=1 ms':>9s} {'sklearn ms':>10s} {'ratio':>6s} "
          f"{'ratio1':>6s} "
          f"{'LML mapcli':>11s} {'LML sklearn':>11s}  per axis: mapcli - sklearn")
    for name, run in runs:
        scaling = InputScaling.from_demo(run.t, run.position)

        def ours(run=run, scaling=scaling, jobs=None):  # noqa: ANN001, ANN202
            return WrenchModel.fit(run.t, run.position, run.orientation, run.wrench, scaling,
                                   restarts=args.restarts, jobs=jobs)

        model = ours()
        _, theta1_bounds, _ = prepare(model.inputs)
        bounds = [KERNEL.bounds(run.wrench[:, k], theta1_bounds) for k in range(len(AXES))]

        def theirs(model=model, run=run, bounds=bounds):  # noqa: ANN001, ANN202
            with threadpool_limits(1, user_api="blas"):
                return [sklearn_fit(model.inputs, run.wrench[:, k], bounds[k], args.restarts)
                        for k in range(len(AXES))]

        t_ours, t_ours1, t_theirs = [], [], []
        lml = None
        for _ in range(args.rounds):
            started = time.perf_counter()
            ours()
            t_ours.append(time.perf_counter() - started)
            started = time.perf_counter()
            ours(jobs=1)
            t_ours1.append(time.perf_counter() - started)
            started = time.perf_counter()
            lml = theirs()
            t_theirs.append(time.perf_counter() - started)
        assert lml is not None
        diffs = []
        for gp, sk in zip(model.axes, lml, strict=True):
            diff = gp.log_likelihood - sk
            diffs.append(diff)
            tol = 1e-6 * max(abs(sk), 1.0)
            if diff > tol:
                better += 1
            elif diff >= -tol:
                same += 1
            else:
                worse += 1
                shortfall = max(shortfall, -diff / max(abs(sk), 1.0))
        r = median([s / o for s, o in zip(t_theirs, t_ours, strict=True)])
        r1 = median([s / o for s, o in zip(t_theirs, t_ours1, strict=True)])
        ratios.append(r)
        ratios_1.append(r1)
        ours_t.append(median(t_ours))
        ours1_t.append(median(t_ours1))
        theirs_t.append(median(t_theirs))
        total_ours = sum(gp.log_likelihood for gp in model.axes)
        print(f"{name:42s} {median(t_ours) * 1e3:9.1f} {median(t_ours1) * 1e3:9.1f} "
              f"{median(t_theirs) * 1e3:10.1f} {r:6.1f} {r1:6.1f} "
              f"{total_ours:11.3f} {sum(lml):11.3f}  "
              + " ".join(f"{d:+.2g}" for d in diffs))
    total = better + same + worse
    ratio = median(ratios)
    print()
    print(f"axes: {total}; mapcli optimum better on {better}, equal (1e-6 rel) on {same}, "
          f"worse on {worse} (largest shortfall {shortfall:.2g} relative)")
    print(f"per-run ratio sklearn / mapcli: median {ratio:.1f}x, min {min(ratios):.1f}x, "
          f"max {max(ratios):.1f}x; against mapcli jobs=1: median {median(ratios_1):.1f}x")
    print()
    print(row("figure", "target", "measured", "met", "command"))
    print(row(f"1. six-axis fit, N = {args.samples}, restarts = {args.restarts}",
              f">= {TARGET:g}x faster than sklearn, same or better optimum",
              f"{ratio:.1f}x (median of {len(runs)} runs; range {min(ratios):.1f}-"
              f"{max(ratios):.1f}x; {median(ratios_1):.1f}x with jobs=1); mapcli "
              f"{median(ours_t) * 1e3:.0f} ms ({median(ours1_t) * 1e3:.0f} ms jobs=1), "
              f"sklearn {median(theirs_t) * 1e3:.0f} ms per run; optimum >= sklearn's on "
              f"{better + same}/{total} axes",
              met(ratio >= TARGET and worse == 0),
              f"`python benchmarks/bench_fit.py --samples {args.samples} --restarts "
              f"{args.restarts}`"))


if __name__ == "__main__":
    main()
