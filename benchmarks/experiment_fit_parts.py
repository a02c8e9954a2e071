"""Issue 15, figure 1: where a six-axis fit's time goes, and what its parts cost.

Two measurements on the inputs of ``bench_fit.py`` (the demo and first reproduction of
every sample dataset 1, N = 150 steps), BLAS on one thread:

1. a cProfile of ``WrenchModel.fit(..., jobs=1)`` of the ten runs: the share of the time
   in the evaluations of eq. 4 (``Objective.__call__``), in the grid screen's
   eigendecompositions (``numpy.linalg.eigh``) and in the rest, and the evaluation count;
2. the LAPACK pieces an evaluation or a spectrum is made of, at N = 150 (median of 200
   calls): ``exp`` of the scaled squared distances, ``dpotrf``, ``dpotrf`` + ``dpotri``,
   ``eigh``, ``eigvalsh``, and the tridiagonal route a profiled search would need
   (``dsytrd``, then ``dstemr`` and the reflectors for ``U^T w``).

::

    python benchmarks/experiment_fit_parts.py

Not a runtime part of mapcli.
"""

from __future__ import annotations

import cProfile
import pstats
import time
from collections.abc import Callable

import numpy as np
from _common import fit_inputs, median, print_machine
from threadpoolctl import threadpool_limits

from mapcli.model.gp import WrenchModel
from mapcli.model.kernel import InputScaling, embed_inputs, squared_distances

SAMPLES = 150


def _fit_all(runs: list) -> None:
    for _, run in runs:
        scaling = InputScaling.from_demo(run.t, run.position)
        WrenchModel.fit(run.t, run.position, run.orientation, run.wrench, scaling, jobs=1)


def _profile(runs: list) -> None:
    _fit_all(runs)  # imports and first-call costs out of the way
    profile = cProfile.Profile()
    started = time.perf_counter()
    profile.enable()
    _fit_all(runs)
    profile.disable()
    wall = time.perf_counter() - started
    stats = pstats.Stats(profile).stats  # type: ignore[attr-defined]
    objective = eigh = 0.0
    calls = 0
    for (path, _, name), (_, ncalls, _, cumulative, _) in stats.items():
        if name == "__call__" and path.endswith("optimise.py"):
            objective, calls = cumulative, ncalls
        if name == "eigh" and "linalg" in path:
            eigh = cumulative
    total = sum(row[2] for row in stats.values())  # total own time
    print(f"fit of {len(runs)} runs (six axes, N = {SAMPLES}, jobs=1): {wall * 1e3:.0f} ms "
          f"profiled ({total * 1e3:.0f} ms of own time)")
    print(f"  eq. 4 evaluations: {calls}, {objective * 1e3:.0f} ms = "
          f"{objective / total:.0%}, {objective / calls * 1e3:.2f} ms each")
    print(f"  screen eigendecompositions: {eigh * 1e3:.0f} ms = {eigh / total:.0%}")
    print(f"  the rest: {(total - objective - eigh) / total:.0%}")


def _timed(call: Callable[[], object], rounds: int = 200) -> float:
    call()
    times = []
    for _ in range(rounds):
        started = time.perf_counter()
        call()
        times.append(time.perf_counter() - started)
    return median(times) * 1e3


def _pieces(runs: list) -> None:
    from scipy.linalg import lapack

    _, run = runs[0]
    scaling = InputScaling.from_demo(run.t, run.position)
    inputs = embed_inputs(run.t, run.position, run.orientation, scaling)
    d2 = squared_distances(inputs, inputs)
    n = len(d2)
    theta1 = 1.0 / float(np.median(d2))
    corr = np.asfortranarray(np.exp(-0.5 * theta1 * d2))
    k = np.asfortranarray(corr + 0.01 * np.eye(n))
    w = np.ascontiguousarray(run.wrench, dtype=float)

    def chol_inverse() -> None:
        factor, _ = lapack.dpotrf(k, lower=1, clean=1, overwrite_a=0)
        lapack.dpotri(factor, lower=1, overwrite_c=1)

    def tridiagonal_spectrum() -> np.ndarray:
        c, d, e, tau, _ = lapack.dsytrd(corr, lower=1)
        sub = w.copy()
        sub[1:], _, _ = lapack.dormqr("L", "T", c[1:, :-1], tau, sub[1:], 64 * w.shape[1])
        _, _, z, _ = lapack.dstemr(d, np.append(e, 0.0), 0, 0.0, 0.0, 0, 0, compute_v=1)
        return z.T @ sub

    pieces = {
        "exp of -theta1/2 d2": lambda: np.exp(-0.5 * theta1 * d2),
        "dpotrf": lambda: lapack.dpotrf(k, lower=1, clean=1, overwrite_a=0),
        "dpotrf + dpotri": chol_inverse,
        "eigh (numpy, the screen's)": lambda: np.linalg.eigh(corr),
        "eigvalsh": lambda: np.linalg.eigvalsh(corr),
        "dsytrd": lambda: lapack.dsytrd(corr, lower=1),
        "dsytrd + dstemr + reflectors (U^T w)": tridiagonal_spectrum,
    }
    print(f"pieces at N = {n} (median of 200 calls):")
    for name, call in pieces.items():
        print(f"  {name:40s} {_timed(call):6.3f} ms")


def main() -> int:
    print_machine("where a fit's time goes")
    runs = fit_inputs(SAMPLES)
    with threadpool_limits(1):
        _profile(runs)
        _pieces(runs)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
