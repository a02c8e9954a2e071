"""Experiments behind docs/performance.md section 8: two more ways to a faster polish.

The polish (L-BFGS-B on eq. 4, ``mapcli.model.optimise.polish``) is most of a fit, and
each evaluation is one Cholesky factorisation and one ``dpotri``. Two ideas, each
measured against the shipped polish on the same starts (the demo and first
reproduction of each sample dataset 1, six axes, N = 150, BLAS on one thread):

1. ``profiled``: polish in (ln theta1, ln r) with theta0 = w^T (C + r I)^-1 w / N in
   closed form (clipped to its bounds), then a 3-D L-BFGS-B finish from there. Two
   parameters instead of three, with the strongly coupled theta0 / sigma2 pair gone:
   does L-BFGS-B need fewer evaluations? Same cost per evaluation.
2. ``threads``: the polish's LAPACK calls made through ctypes straight into numpy's
   bundled OpenBLAS (ctypes releases the GIL; scipy's LAPACK wrappers do not), and the
   polish starts of the six axes run on 2 threads. Skipped where numpy's OpenBLAS
   is not the scipy-openblas64 build this looks for.

    python benchmarks/experiment_polish.py [--rounds 3]

Prints evaluations, times and the eq. 4 difference per axis to the shipped polish.
Not a runtime part of mapcli.
"""

from __future__ import annotations

import argparse
import ctypes
import glob
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from _common import covariance_into, fit_inputs, print_machine, screened_axes
from scipy.linalg import lapack
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from mapcli.model import optimise as opt
from mapcli.model.kernel import MIN_EXPONENT, InputScaling, embed_inputs

_LOG_2PI = math.log(2.0 * math.pi)


class Profiled:
    """Eq. 4 with theta0 profiled out, as a function of (ln theta1, ln r); negated."""

    def __init__(self, d2: np.ndarray, w: np.ndarray, theta0_bounds: np.ndarray) -> None:
        n = d2.shape[0]
        self.n, self.w, self.b0 = n, np.ascontiguousarray(w), theta0_bounds
        self.half_d2, self.d2 = np.asfortranarray(-0.5 * d2), np.asfortranarray(d2)
        self.c, self.a, self.cd = (np.empty((n, n), order="F") for _ in range(3))
        self.calls = 0

    def theta0(self, x: np.ndarray) -> float:
        return self._eval(x)[2]

    def __call__(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        value, grad, _ = self._eval(x)
        return -value, -grad

    def _eval(self, x: np.ndarray) -> tuple[float, np.ndarray, float]:
        self.calls += 1
        theta1, r, n = math.exp(x[0]), math.exp(x[1]), self.n
        diag = slice(None, None, n + 1)
        np.multiply(self.half_d2, theta1, out=self.c)
        np.maximum(self.c, MIN_EXPONENT, out=self.c)
        np.exp(self.c, out=self.c)
        np.copyto(self.a, self.c)
        self.a.ravel(order="F")[diag] += r
        factor, info = lapack.dpotrf(self.a, lower=1, clean=1, overwrite_a=1)
        if info != 0:
            return -1e300, np.zeros(2), 1.0
        beta, _ = lapack.dpotrs(factor, self.w, lower=1)
        logdet = 2.0 * float(np.sum(np.log(factor.ravel(order="F")[diag])))
        q = float(self.w @ beta)
        log_t0 = min(max(math.log(q / n), self.b0[0]), self.b0[1])
        t0 = math.exp(log_t0)
        value = -0.5 * (n * log_t0 + logdet + q / t0 + n * _LOG_2PI)
        inv, _ = lapack.dpotri(factor, lower=1, overwrite_c=1)
        tr_inv = float(np.sum(inv.ravel(order="F")[diag]))
        np.multiply(self.c, self.d2, out=self.cd)                 # dA/dtheta1 = -cd / 2
        tr_cd = 2.0 * float(inv.ravel(order="F") @ self.cd.ravel(order="F"))
        g1 = -0.5 * theta1 * (-0.5 * tr_cd + 0.5 * float(beta @ (self.cd @ beta)) / t0)
        g2 = -0.5 * r * (tr_inv - float(beta @ beta) / t0)
        return value, np.array([g1, g2]), t0


def _openblas() -> ctypes.CDLL | None:
    found = glob.glob(os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs",
                                   "libscipy_openblas64_*.so"))
    if not found:
        return None
    lib = ctypes.CDLL(found[0])
    i64, ptr, ch = ctypes.POINTER(ctypes.c_int64), ctypes.c_void_p, ctypes.c_char_p
    for name in ("scipy_dpotrf_64_", "scipy_dpotri_64_"):
        getattr(lib, name).argtypes = [ch, i64, ptr, i64, i64, ctypes.c_size_t]
    lib.scipy_dpotrs_64_.argtypes = [ch, i64, i64, ptr, i64, ptr, i64, i64, ctypes.c_size_t]
    return lib


class GilFree:
    """The shipped objective (eq. 4 and its gradient) with its LAPACK calls via ctypes."""

    def __init__(self, lib: ctypes.CDLL, d2: np.ndarray, w: np.ndarray) -> None:
        n = d2.shape[0]
        self.lib, self.n, self.w = lib, n, np.ascontiguousarray(w, dtype=float)
        self.half_d2 = np.asfortranarray(-0.5 * d2)
        self.half_d2_min = float(self.half_d2.min())
        self.d2_low = np.asfortranarray(np.tril(d2))  # dpotri leaves the upper triangle
        self.kf, self.kd, self.k = (np.empty((n, n), order="F") for _ in range(3))
        self.alpha = np.empty(n)
        self.size, self.one, self.info = ctypes.c_int64(n), ctypes.c_int64(1), ctypes.c_int64()

    def __call__(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        theta0, theta1, sigma2 = (math.exp(float(v)) for v in x)
        n, kf, kd, k, lib, size = self.n, self.kf, self.kd, self.k, self.lib, self.size
        diag = slice(None, None, n + 1)
        covariance_into(self, theta0, theta1, sigma2)
        lib.scipy_dpotrf_64_(b"L", size, k.ctypes.data, size, self.info, 1)
        if self.info.value != 0:
            return 1e300, np.zeros(3)
        np.copyto(self.alpha, self.w)
        lib.scipy_dpotrs_64_(b"L", size, self.one, k.ctypes.data, size,
                             self.alpha.ctypes.data, size, self.info, 1)
        alpha = self.alpha
        logdet = 2.0 * float(np.sum(np.log(k.ravel(order="F")[diag])))
        quad = float(self.w @ alpha)
        value = -0.5 * quad - 0.5 * logdet - 0.5 * n * _LOG_2PI
        lib.scipy_dpotri_64_(b"L", size, k.ctypes.data, size, self.info, 1)
        tr_inv = float(np.sum(k.ravel(order="F")[diag]))
        alpha2 = float(alpha @ alpha)
        np.multiply(kf, self.d2_low, out=kd)                 # lower triangle of K_f o d2
        tr_kd = 2.0 * float(k.ravel(order="F") @ kd.ravel(order="F"))
        g0 = 0.5 * (quad - sigma2 * alpha2 - n + sigma2 * tr_inv)
        g1 = -0.25 * theta1 * (2.0 * float(alpha @ (kd @ alpha)) - tr_kd)
        g2 = 0.5 * sigma2 * (alpha2 - tr_inv)
        return -value, -np.array([g0, g1, g2])


def _shipped(d2: np.ndarray, w: np.ndarray) -> tuple[opt.Objective, list[int]]:
    objective, calls = opt.Objective(d2, w), [0]

    def negative(x: np.ndarray) -> tuple[float, np.ndarray]:
        calls[0] += 1
        value, grad = objective(x)
        return -value, -grad
    return negative, calls  # type: ignore[return-value]


def _lbfgsb(fun, start: np.ndarray, box: list[tuple[float, float]]) -> float:  # noqa: ANN001
    result = minimize(fun, start, jac=True, method="L-BFGS-B", bounds=box,
                      options={"maxiter": opt._MAX_ITER})
    return float(result.fun) if np.isfinite(result.fun) else math.inf


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    print_machine("Polish experiments: profiled (ln theta1, ln r) and GIL-free LAPACK threads")
    lib = _openblas()
    pool = ThreadPoolExecutor(2)
    times = {"shipped": 0.0, "profiled": 0.0, "gil-free 1 thread": 0.0,
             "gil-free 2 threads": 0.0}
    evals = {"shipped": 0, "profiled 2-D": 0, "profiled 3-D finish": 0}
    worse = better = axes = 0
    spread = 0.0
    starts = 0
    for _, run in fit_inputs(150, per_dataset=2):
        inputs = embed_inputs(run.t, run.position, run.orientation,
                              InputScaling.from_demo(run.t, run.position))
        with threadpool_limits(1, user_api="blas"):
            screened = screened_axes(inputs, run.wrench)
            d2 = screened[0].d2
            tasks = [(a.column, a.w, a.bounds, a.box, start)
                     for a in screened for start in a.starts]
            starts += len(tasks)
            for _ in range(args.rounds):
                best = {k: math.inf for k in range(6)}
                started = time.perf_counter()
                for k, w, _, box, start in tasks:
                    fun, calls = _shipped(d2, w)
                    best[k] = min(best[k], _lbfgsb(fun, start, box))
                    evals["shipped"] += calls[0]
                times["shipped"] += time.perf_counter() - started

                prof = {k: math.inf for k in range(6)}
                started = time.perf_counter()
                for k, w, bounds, box, start in tasks:
                    profiled = Profiled(d2, w, bounds[0])
                    r_box = (float(bounds[2, 0] - bounds[0, 1]), float(bounds[2, 1] - bounds[0, 0]))
                    x2 = minimize(profiled, np.array([start[1], start[2] - start[0]]), jac=True,
                                  method="L-BFGS-B", bounds=[box[1], r_box],
                                  options={"maxiter": opt._MAX_ITER}).x
                    log_t0 = math.log(profiled.theta0(x2))
                    x3 = np.clip([log_t0, x2[0], x2[1] + log_t0], bounds[:, 0], bounds[:, 1])
                    fun, calls = _shipped(d2, w)
                    prof[k] = min(prof[k], _lbfgsb(fun, x3, box))
                    evals["profiled 2-D"] += profiled.calls
                    evals["profiled 3-D finish"] += calls[0]
                times["profiled"] += time.perf_counter() - started
                for k in range(6):
                    diff = best[k] - prof[k]                   # > 0: profiled is higher
                    tol = 1e-6 * max(abs(best[k]), 1.0)
                    better += diff > tol
                    worse += diff < -tol
                    axes += 1

                if lib is not None:
                    def one(task, lib=lib, d2=d2):  # noqa: ANN001, ANN202
                        k, w, _, box, start = task
                        return k, _lbfgsb(GilFree(lib, d2, w), start, box)
                    for label, mapper in (("gil-free 1 thread", map), ("gil-free 2 threads",
                                                                        pool.map)):
                        started = time.perf_counter()
                        got = list(mapper(one, tasks))
                        times[label] += time.perf_counter() - started
                        for k in range(6):
                            value = min(v for j, v in got if j == k)
                            spread = max(spread, abs(value - best[k]) / max(abs(best[k]), 1.0))
    rounds = args.rounds
    print(f"{axes // rounds} axes, {starts} polish starts")
    for label, seconds in times.items():
        if seconds:
            print(f"{label:22s} {seconds / rounds * 1e3:8.0f} ms per round "
                  f"({times['shipped'] / seconds:.2f}x the shipped polish)")
    for label, count in evals.items():
        print(f"{label:22s} {count // rounds:8d} evaluations of eq. 4 per round")
    print(f"profiled against shipped, per axis: higher on {better}, lower on {worse} "
          f"(of {axes}, 1e-6 relative)")
    if lib is None:
        print("gil-free: skipped (numpy's scipy-openblas64 library not found)")
    else:
        print(f"gil-free against shipped: largest relative eq. 4 difference {spread:.1e}")


if __name__ == "__main__":
    main()
