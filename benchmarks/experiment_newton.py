"""Experiment behind docs/performance.md section 8: can the polish take fewer steps?

L-BFGS-B (``mapcli.model.optimise.polish``) needs about 15 evaluations of eq. 4 and
its gradient per start. Two ways to fewer, each against the shipped polish on the same
starts (the demo and first reproduction of each sample dataset 1, six axes, N = 150,
BLAS on one thread):

1. ``refined``: a better start. On the screen's own spectra the best noise ratio of the
   start's theta1 row and its two neighbours is found exactly (O(N) per value, theta0
   in closed form), and theta1 put at the parabola's vertex through the three rows.
2. ``newton``: Newton's method with the exact Hessian of eq. 4 in log-parameter space
   (one GEMM more than a gradient evaluation: ``K^-1 dK/d ln theta1``), a
   Levenberg-Marquardt shift where it is not negative definite, steps clipped to the
   bounds (a bound whose gradient points out is held) and accepted on sufficient ascent;
   it stops on L-BFGS-B's own tolerances (relative change 2.2e-9, projected gradient 1e-5).

    python benchmarks/experiment_newton.py

Prints evaluations, times and, per axis, whether the best optimum over the starts is
higher or lower than the shipped polish's (1e-6 relative). Not a runtime part of mapcli.
"""

from __future__ import annotations

import math
import time

import numpy as np
from _common import covariance_into, fit_inputs, print_machine, screened_axes
from scipy.linalg import lapack
from scipy.optimize import minimize, minimize_scalar
from threadpoolctl import threadpool_limits

from mapcli.model import optimise as opt
from mapcli.model.kernel import InputScaling, embed_inputs

_LOG_2PI = math.log(2.0 * math.pi)


class WithHessian:
    """Eq. 4 (to maximise) with its gradient and exact Hessian in (ln theta0, ln theta1,
    ln sigma2); ``value`` alone for line-search trials. Counts both kinds of calls."""

    def __init__(self, d2: np.ndarray, w: np.ndarray) -> None:
        n = d2.shape[0]
        self.n, self.w = n, np.ascontiguousarray(w, dtype=float)
        self.half_d2 = np.asfortranarray(-0.5 * d2)
        self.half_d2_min = float(self.half_d2.min())
        self.d2 = np.asfortranarray(d2)
        self.d4 = self.d2 * self.d2
        self.kf = np.empty((n, n), order="F")
        self.k = np.empty((n, n), order="F")
        self.full_calls = self.value_calls = 0

    def _factor(self, p: np.ndarray) -> tuple[float, float, float, np.ndarray, np.ndarray,
                                                 float] | None:
        theta0, theta1, sigma2 = (math.exp(float(v)) for v in p)
        k, n = self.k, self.n
        covariance_into(self, theta0, theta1, sigma2)
        factor, info = lapack.dpotrf(k, lower=1, clean=1, overwrite_a=1)
        if info != 0:
            return None
        alpha, _ = lapack.dpotrs(factor, self.w, lower=1)
        value = (-0.5 * float(self.w @ alpha) - float(np.sum(np.log(np.diag(factor))))
                 - 0.5 * n * _LOG_2PI)
        return theta0, theta1, sigma2, factor, alpha, value

    def value(self, p: np.ndarray) -> float:
        self.value_calls += 1
        got = self._factor(p)
        return -math.inf if got is None else got[5]

    def full(self, p: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        self.full_calls += 1
        got = self._factor(p)
        if got is None:
            return -math.inf, np.zeros(3), -np.eye(3)
        _, theta1, sigma2, factor, a, value = got
        n, kf = self.n, self.kf
        k_inv, _ = lapack.dpotri(factor, lower=1)
        k_inv = k_inv + np.tril(k_inv, -1).T
        dk1 = -0.5 * theta1 * (kf * self.d2)        # dK/d ln theta1; dK/d ln theta0 = K_f
        a1 = k_inv @ dk1
        tr_inv, tr_a1 = float(np.trace(k_inv)), float(np.trace(a1))
        tr_a0, tr_a2 = n - sigma2 * tr_inv, sigma2 * tr_inv
        u = np.array([self.w - sigma2 * a, dk1 @ a, sigma2 * a])   # dK_j alpha
        grad = 0.5 * np.array([a @ u[0] - tr_a0, a @ u[1] - tr_a1, a @ u[2] - tr_a2])
        inv_inv = float(np.sum(k_inv * k_inv))
        a1_a1, a1_inv = float(np.sum(a1 * a1.T)), float(np.sum(a1 * k_inv))
        traces = np.array([  # tr(K^-1 dK_i K^-1 dK_j)
            [n - 2 * sigma2 * tr_inv + sigma2**2 * inv_inv, tr_a1 - sigma2 * a1_inv,
             sigma2 * tr_inv - sigma2**2 * inv_inv],
            [0.0, a1_a1, sigma2 * a1_inv],
            [0.0, 0.0, sigma2**2 * inv_inv]])
        traces = np.triu(traces) + np.triu(traces, 1).T
        k_inv_u = u @ k_inv
        quad = 0.5 * (u @ k_inv_u.T + k_inv_u @ u.T)  # alpha^T dK_i K^-1 dK_j alpha
        curvature = 0.25 * theta1**2 * (kf * self.d4)  # d2K/d(ln theta1)^2 - dK/d ln theta1
        second = np.zeros((3, 3))   # alpha^T d2K_ij alpha and tr(K^-1 d2K_ij)
        second_tr = np.zeros((3, 3))
        second[0, 0], second_tr[0, 0] = a @ u[0], tr_a0
        second[0, 1] = second[1, 0] = a @ u[1]
        second_tr[0, 1] = second_tr[1, 0] = tr_a1
        second[1, 1] = a @ u[1] + a @ (curvature @ a)
        second_tr[1, 1] = tr_a1 + float(np.sum(k_inv * curvature))
        second[2, 2], second_tr[2, 2] = a @ u[2], tr_a2
        hessian = -quad + 0.5 * second + 0.5 * traces - 0.5 * second_tr
        return value, grad, hessian


def newton(objective: WithHessian, x: np.ndarray, low: np.ndarray, high: np.ndarray
           ) -> float:
    """Maximises from ``x``; returns the best value found."""
    f, g, h = objective.full(x)
    damping = 0.0
    for _ in range(100):
        free = ~(((x <= low) & (g < 0)) | ((x >= high) & (g > 0)))
        if np.max(np.abs(np.where(free, g, 0.0))) <= 1e-5:
            break
        idx = np.flatnonzero(free)
        neg = -h[np.ix_(idx, idx)]
        smallest = float(np.linalg.eigvalsh(neg).min())
        shift = max(0.0, 1e-8 - smallest)
        lam = shift + damping
        accepted = False
        for _ in range(30):
            step = np.zeros(3)
            step[idx] = np.linalg.solve(neg + lam * np.eye(len(idx)), g[idx])
            largest = float(np.max(np.abs(step)))
            if largest > 2.0:
                step *= 2.0 / largest
            trial = np.clip(x + step, low, high)
            ft = objective.value(trial)
            d = trial - x
            predicted = g @ d + 0.5 * d @ h @ d
            flat = abs(ft - f) <= 2.2e-9 * max(abs(f), abs(ft), 1.0)
            if (ft > f and ft - f >= 0.1 * predicted) or (ft >= f and flat):
                accepted = True
                break
            lam = max(4.0 * lam, 1e-3 * max(1.0, abs(smallest)))
        if not accepted:
            break
        damping = lam / 4.0 if lam > shift else 0.0
        x = trial
        f_new, g, h = objective.full(x)
        done = abs(f_new - f) <= 2.2e-9 * max(abs(f), abs(f_new), 1.0)
        f = f_new
        if done:
            break
    return f


def refined(spectra: list[opt.Spectrum], column: int, bounds: np.ndarray,
            start: np.ndarray, n: int) -> np.ndarray:
    """The start moved to the exact best ratio of its theta1 row and the parabola's vertex
    in theta1 through it and its neighbours (variant 1)."""
    log_theta1 = np.array([s.log_theta1 for s in spectra])
    row = int(np.argmin(np.abs(log_theta1 - start[1])))
    r_low = float(bounds[2, 0] - bounds[0, 1])
    r_high = float(bounds[2, 1] - bounds[0, 0])

    def profiled(g: int, log_r: float) -> tuple[float, float]:
        lam, z2 = spectra[g].eigenvalues, spectra[g].projections[:, column] ** 2
        v = lam + math.exp(log_r)
        q = float(np.sum(z2 / v))
        log_theta0 = min(max(math.log(q / n), bounds[0, 0]), bounds[0, 1])
        return (-0.5 * (n * log_theta0 + float(np.sum(np.log(v))) + q * math.exp(-log_theta0)
                        + n * _LOG_2PI), log_theta0)

    x0 = float(start[2] - start[0])
    rows = []
    for g in (row - 1, row, row + 1):
        if 0 <= g < len(spectra):
            best = minimize_scalar(lambda lr, g=g: -profiled(g, lr)[0],
                                   bounds=(max(r_low, x0 - 1.0), min(r_high, x0 + 1.0)),
                                   method="bounded", options={"xatol": 1e-3})
            rows.append((g, -float(best.fun), float(best.x)))
    g_best, _, log_r = max(rows, key=lambda r: r[1])
    theta1 = float(log_theta1[g_best])
    if len(rows) == 3 and g_best == row:
        (_, f0, r0), (_, f1, r1), (_, f2, r2) = rows
        curvature = f0 - 2.0 * f1 + f2
        if curvature < 0.0:
            shift = min(0.5, max(-0.5, 0.5 * (f0 - f2) / curvature))
            theta1 = float(log_theta1[row]) + shift * float(log_theta1[1] - log_theta1[0])
            log_r = r1 + shift * 0.5 * (r2 - r0)
    log_theta0 = profiled(g_best, log_r)[1]
    return np.clip([log_theta0, theta1, log_r + log_theta0], bounds[:, 0], bounds[:, 1])


def lbfgsb(objective: opt.Objective, start: np.ndarray, box: list[tuple[float, float]]
           ) -> tuple[float, int]:
    calls = [0]

    def negative(p: np.ndarray) -> tuple[float, np.ndarray]:
        calls[0] += 1
        value, grad = objective(p)
        return -value, -grad

    result = minimize(negative, start, jac=True, method="L-BFGS-B", bounds=box,
                      options={"maxiter": opt._MAX_ITER})
    return -float(result.fun), calls[0]


def main() -> None:
    print_machine("Polish experiments: refined starts and Newton's method with the exact Hessian")
    seconds = {"shipped": 0.0, "refined": 0.0, "newton": 0.0}
    evaluations = {"shipped": 0, "refined": 0, "newton full": 0, "newton value only": 0}
    higher = {"refined": 0, "newton": 0}
    lower = {"refined": 0, "newton": 0}
    axes = starts_total = 0
    for _, run in fit_inputs(150, per_dataset=2):
        inputs = embed_inputs(run.t, run.position, run.orientation,
                              InputScaling.from_demo(run.t, run.position))
        with threadpool_limits(1, user_api="blas"):
            for axis in screened_axes(inputs, run.wrench):
                k, w, d2, spectra = axis.column, axis.w, axis.d2, axis.spectra
                bounds, box, starts = axis.bounds, axis.box, axis.starts
                starts_total += len(starts)
                objective = opt.Objective(d2, w)
                best = {}
                began = time.perf_counter()
                best["shipped"] = -math.inf
                for start in starts:
                    value, calls = lbfgsb(objective, start, box)
                    best["shipped"] = max(best["shipped"], value)
                    evaluations["shipped"] += calls
                seconds["shipped"] += time.perf_counter() - began
                began = time.perf_counter()
                best["refined"] = -math.inf
                for start in starts:
                    moved = refined(spectra, k, bounds, start, d2.shape[0])
                    value, calls = lbfgsb(objective, moved, box)
                    best["refined"] = max(best["refined"], value)
                    evaluations["refined"] += calls
                seconds["refined"] += time.perf_counter() - began
                hessian = WithHessian(d2, w)
                began = time.perf_counter()
                best["newton"] = max(newton(hessian, np.array(s, dtype=float), bounds[:, 0],
                                            bounds[:, 1]) for s in starts)
                seconds["newton"] += time.perf_counter() - began
                evaluations["newton full"] += hessian.full_calls
                evaluations["newton value only"] += hessian.value_calls
                tolerance = 1e-6 * max(abs(best["shipped"]), 1.0)
                for variant in ("refined", "newton"):
                    higher[variant] += best[variant] - best["shipped"] > tolerance
                    lower[variant] += best[variant] - best["shipped"] < -tolerance
                axes += 1
    print(f"{axes} axes, {starts_total} polish starts")
    for label, spent in seconds.items():
        print(f"{label:10s} {spent * 1e3:8.0f} ms ({seconds['shipped'] / spent:.2f}x the "
              "shipped polish)")
    for label, count in evaluations.items():
        print(f"{label:18s} {count:6d} evaluations")
    for variant in ("refined", "newton"):
        print(f"{variant} against shipped, per axis: higher on {higher[variant]}, lower on "
              f"{lower[variant]} (of {axes}, 1e-6 relative)")


if __name__ == "__main__":
    main()
