"""Research for issue 13: candidate features that see where the force goes.

Stage 1 (``ingest``) reads every run of a ``mapcli simulate`` tree ONCE
(aligned to its dataset's demo), fits the demo's and the run's wrench GPs and
pickles what the features need into a cache directory. Stage 2 (``score``)
computes candidate features from the cache and scores them with the same
splits for every method: stratified 5-fold within a dataset (``states``),
leave-one-out (``loo``) and train-on-one-dataset / assess-the-others
(``demos``), with :func:`mapcli.metrics.verdict_stats`, against the envelope
and DTW-1NN baselines.

Tune on a seed you do not report::

    mapcli simulate /work/tune_seed1 --seed 1
    python benchmarks/research_features.py ingest /work/tune_seed1 /tmp/feat13-cache
    python benchmarks/research_features.py score /tmp/feat13-cache

Not a runtime part of mapcli; numbers go to the issue's notes.
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mapcli.labels import SUCCESS, read_labels
from mapcli.model.gp import AxisGP, WrenchModel
from mapcli.model.kernel import InputScaling, embed_inputs
from mapcli.model.numerics import single_threaded_blas


@dataclass(frozen=True)
class RunRecord:
    """One aligned run: arrays (N,), (N, 3), (N, 4), (N, 6) and its fitted GPs."""

    log: str
    label: str
    t: np.ndarray
    position: np.ndarray
    orientation: np.ndarray
    wrench: np.ndarray
    axes: tuple[AxisGP, ...]
    own_duration: float
    dtw_cost: float


@dataclass(frozen=True)
class DatasetRecord:
    task: str
    name: str
    scaling: InputScaling
    demo: RunRecord
    runs: tuple[RunRecord, ...]


def _record(run, label: str, scaling: InputScaling, log: str) -> RunRecord:  # type: ignore[no-untyped-def]
    model = WrenchModel.fit(run.t, run.position, run.orientation, run.wrench, scaling, jobs=1)
    alignment = run.meta.alignment
    return RunRecord(log, label, run.t, run.position, run.orientation, run.wrench, model.axes,
                     float(alignment.own_duration_s) if alignment else float(run.t[-1] - run.t[0]),
                     float(alignment.dtw_mean_cost_m) if alignment else 0.0)


def ingest_tree(root: Path, cache: Path) -> None:
    from mapcli.ingest import ingest

    cache.mkdir(parents=True, exist_ok=True)
    for directory in sorted(p.parent for p in root.glob("*/*/labels.csv")):
        out = cache / f"{directory.parent.name}__{directory.name}.pkl"
        if out.exists():
            continue
        start = time.perf_counter()
        demo_run = ingest(directory / "demo.mcap")
        scaling = InputScaling.from_demo(demo_run.t, demo_run.position)
        demo = _record(demo_run, "demo", scaling, "demo.mcap")
        runs = tuple(_record(ingest(row.path, align_to=demo_run), row.label, scaling,
                             row.path.name)
                     for row in read_labels(directory / "labels.csv"))
        record = DatasetRecord(directory.parent.name, directory.name, scaling, demo, runs)
        out.write_bytes(pickle.dumps(record))
        print(f"{out.name}: {len(runs)} runs, {time.perf_counter() - start:.1f} s", flush=True)


def load_cache(cache: Path) -> list[DatasetRecord]:
    return [pickle.loads(p.read_bytes()) for p in sorted(cache.glob("*.pkl"))]


def model_of(record: RunRecord, scaling: InputScaling) -> WrenchModel:
    inputs = embed_inputs(record.t, record.position, record.orientation, scaling)
    return WrenchModel(scaling=scaling, inputs=inputs, wrench=record.wrench, axes=record.axes)




# --- candidate features ------------------------------------------------------------


@dataclass(frozen=True)
class Context:
    """A dataset with the demo model and each run's model, ready for features."""

    record: DatasetRecord
    demo: WrenchModel
    runs: tuple[WrenchModel, ...]
    labels: tuple[str, ...]
    y: np.ndarray  # (n,) 1 success


def contexts(records: Sequence[DatasetRecord]) -> list[Context]:
    out = []
    for r in records:
        labels = tuple(run.label for run in r.runs)
        out.append(Context(r, model_of(r.demo, r.scaling),
                           tuple(model_of(run, r.scaling) for run in r.runs), labels,
                           np.array([label == SUCCESS for label in labels], dtype=float)))
    return out


def residuals(demo: WrenchModel, run: WrenchModel) -> tuple[np.ndarray, np.ndarray]:
    """Demo predictive at the run's inputs: residual (N, 6) and predictive variance (N, 6)
    (latent + demo noise)."""
    res = np.empty_like(run.wrench)
    var = np.empty_like(run.wrench)
    for k in range(len(demo.axes)):
        mu, sd = demo.predict(run.inputs, k, return_std=True, noise=True)
        res[:, k] = run.wrench[:, k] - mu
        var[:, k] = sd ** 2
    return res, var


def longest(mask: np.ndarray) -> int:
    best = cur = 0
    for m in mask:
        cur = cur + 1 if m else 0
        best = max(best, cur)
    return best


def z_stats(z: np.ndarray) -> dict[str, np.ndarray]:
    """Per-axis statistics of standardised residuals z (N, 6) -> name -> (6,)."""
    a = np.abs(z)
    return {
        "mean_z": z.mean(axis=0),
        "mean_abs": a.mean(axis=0),
        "mean_z2": (z ** 2).mean(axis=0),
        "frac2": (a > 2).mean(axis=0),
        "frac3": (a > 3).mean(axis=0),
        "max_abs": a.max(axis=0),
        "longest2": np.array([longest(a[:, k] > 2) for k in range(z.shape[1])], float),
    }


@dataclass(frozen=True)
class RunFeatures:
    """Label-free candidate features of every run of one dataset: name -> (n, 6)."""

    values: dict[str, np.ndarray]
    residual: np.ndarray   # (n, N, 6) run wrench minus demo predictive mean at run inputs
    variance: np.ndarray   # (n, N, 6) demo predictive variance (with noise) at run inputs
    cost_ms: dict[str, float]


def run_features(ctx: Context) -> RunFeatures:
    from mapcli.features import similarity_features
    from mapcli.model.numerics import single_threaded_blas

    values: dict[str, list[np.ndarray]] = {}
    cost: dict[str, float] = {}
    res_all, var_all = [], []
    demo = ctx.demo
    demo_rms = np.sqrt((demo.wrench ** 2).mean(axis=0)) + 1e-9
    demo_prior = np.sqrt(np.array([gp.theta0 + gp.sigma2 for gp in demo.axes]))
    demo_noise = np.sqrt(np.array([gp.sigma2 for gp in demo.axes]))

    def add(name: str, v: np.ndarray) -> None:
        values.setdefault(name, []).append(np.asarray(v, dtype=float))

    with single_threaded_blas():
        for run in ctx.runs:
            t0 = time.perf_counter()
            res, var = residuals(demo, run)
            t1 = time.perf_counter()
            cost["residual"] = cost.get("residual", 0.0) + (t1 - t0)
            z = res / np.sqrt(var)
            for name, v in z_stats(z).items():
                add(f"A_{name}", v)
            add("A_nll", 0.5 * (z ** 2 + np.log(2 * np.pi * var)).mean(axis=0))
            # joint log-likelihood of the run under the demo predictive (full covariance)
            t2 = time.perf_counter()
            joint = []
            for k in range(len(demo.axes)):
                mu, cov = demo.predict(run.inputs, k, return_cov=True, noise=True)
                jitter = 1e-12 * np.trace(cov) / len(cov)
                lower = np.linalg.cholesky(cov + jitter * np.eye(len(cov)))
                d = np.linalg.solve(lower, run.wrench[:, k] - mu)
                joint.append(0.5 * d @ d / len(d) + np.log(np.diag(lower)).mean())
            add("A_joint_nll", np.array(joint))
            cost["joint"] = cost.get("joint", 0.0) + (time.perf_counter() - t2)
            for name, v in z_stats(res / demo_rms).items():
                add(f"Crms_{name}", v)
            for name, v in z_stats(res / demo_prior).items():
                add(f"Cprior_{name}", v)
            add("Cnoise_rms", np.sqrt(((res / demo_noise) ** 2).mean(axis=0)))
            t3 = time.perf_counter()
            add("bhattacharyya", similarity_features(demo, run, "bhattacharyya"))
            cost["bhattacharyya"] = cost.get("bhattacharyya", 0.0) + (time.perf_counter() - t3)
            add("predictive", similarity_features(demo, run, "predictive"))
            add("paper", similarity_features(demo, run, "paper"))
            add("residual", similarity_features(demo, run, "residual"))
            add("trivial", np.concatenate([[0.0], np.abs(run.wrench).max(axis=0)]))
            res_all.append(res)
            var_all.append(var)
    durations = np.array([r.own_duration for r in ctx.record.runs])
    out = {k: np.vstack(v) for k, v in values.items()}
    out["trivial"][:, 0] = durations
    n = len(ctx.runs)
    return RunFeatures(out, np.stack(res_all), np.stack(var_all),
                       {k: 1000 * v / n for k, v in cost.items()})


# --- classifiers over candidate features -------------------------------------------------

Split = tuple[Context, RunFeatures, np.ndarray]   # a dataset, its features, row indices
Method = Callable[[Split, Split], np.ndarray]       # (train, test) -> p(success) of test rows


def stratified_folds(y: np.ndarray, k: int = 5) -> list[np.ndarray]:
    """Test indices of k folds, each class dealt round-robin (deterministic)."""
    fold_of = np.empty(len(y), dtype=int)
    for cls in (0.0, 1.0):
        idx = np.flatnonzero(y == cls)
        fold_of[idx] = np.arange(len(idx)) % k
    return [np.flatnonzero(fold_of == f) for f in range(k) if np.any(fold_of == f)]


def nb_log_odds(train_x: np.ndarray, train_y: np.ndarray, test_x: np.ndarray) -> np.ndarray:
    """ln p(success|x) - ln p(failure|x) from Gaussian NB; +-inf-safe (clipped at 50)."""
    from mapcli.classifier import fit_naive_bayes

    if len(set(train_y.tolist())) < 2:
        return np.full(len(test_x), 50.0 if train_y[0] == 1 else -50.0)
    labels = ["success" if v else "failure" for v in train_y]
    nb = fit_naive_bayes(train_x, labels)
    jll = nb.joint_log_likelihood(test_x)
    s = nb.classes.index("success")
    return np.clip(jll[:, s] - jll[:, 1 - s], -50.0, 50.0)


def platt(scores: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """a, b of p = sigmoid(a s + b) by a lightly regularised logistic fit."""
    from scipy.optimize import minimize

    def loss(ab: np.ndarray) -> float:
        u = ab[0] * scores + ab[1]
        return float(np.sum(np.logaddexp(0.0, u) - y * u) + 0.01 * ab[0] ** 2)

    a, b = minimize(loss, np.array([0.1, 0.0]), method="L-BFGS-B").x
    return float(a), float(b)


def sigmoid(u: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(u, -50, 50)))


FeatureFn = Callable[[Split, Split], tuple[np.ndarray, np.ndarray]]


def nb_method(features: FeatureFn, *, calibrate: bool = False) -> Method:
    def predict(train: Split, test: Split) -> np.ndarray:
        ctx, _, idx = train
        y = ctx.y[idx]
        x_train, x_test = features(train, test)
        odds = nb_log_odds(x_train, y, x_test)
        if not calibrate or min(y.sum(), (1 - y).sum()) < 2:
            return sigmoid(odds)
        inner = np.empty(len(idx))
        for fold in stratified_folds(y, 5):
            rest = np.setdiff1d(np.arange(len(idx)), fold)
            a_tr, a_te = features((ctx, train[1], idx[rest]), (ctx, train[1], idx[fold]))
            inner[fold] = nb_log_odds(a_tr, y[rest], a_te)
        a, b = platt(inner, y)
        return sigmoid(a * odds + b)
    return predict


def plain(name: str, *, log: bool = True, axes: str = "all", cols: slice | None = None
          ) -> FeatureFn:
    """A label-free feature, per axis ('all'), summed ('sum') or max over axes ('max')."""
    def fn(train: Split, test: Split) -> tuple[np.ndarray, np.ndarray]:
        return _shape(train[1].values[name][train[2]]), _shape(test[1].values[name][test[2]])

    def _shape(x: np.ndarray) -> np.ndarray:
        if cols is not None:
            x = x[:, cols]
        if axes == "sum":
            x = x.sum(axis=1, keepdims=True)
        elif axes == "max":
            x = x.max(axis=1, keepdims=True)
        return np.log(np.maximum(x, 0.0) + 1e-6) if log else x
    return fn


def combine(*fns: FeatureFn) -> FeatureFn:
    def fn(train: Split, test: Split) -> tuple[np.ndarray, np.ndarray]:
        parts = [f(train, test) for f in fns]
        return np.hstack([p[0] for p in parts]), np.hstack([p[1] for p in parts])
    return fn


def band(stat: str = "mean_z2", *, log: bool = True, axes: str = "all") -> FeatureFn:
    """Step band of the training successes' residuals against the demo (candidate b,
    pose-indexed through the DTW steps): z = (r - mean_s r_s) / sqrt(var_s r_s + v_pred).
    Training rows of successes are scored against the band of the OTHER successes."""
    def fn(train: Split, test: Split) -> tuple[np.ndarray, np.ndarray]:
        ctx, rf, idx = train
        good = idx[ctx.y[idx] == 1]
        r_good = rf.residual[good]

        def score(res: np.ndarray, var: np.ndarray, pool: np.ndarray) -> np.ndarray:
            m = pool.mean(axis=0)
            v = pool.var(axis=0, ddof=1) if len(pool) > 1 else np.zeros_like(m)
            z = (res - m) / np.sqrt(v + var)
            x = z_stats(z)[stat]
            if axes == "sum":
                x = x.sum(keepdims=True)
            elif axes == "max":
                x = x.max(keepdims=True)
            return np.log(np.maximum(x, 0) + 1e-6) if log else x

        x_train = np.vstack([score(rf.residual[i], rf.variance[i],
                                   r_good[good != i]) for i in idx])
        t_ctx, t_rf, t_idx = test
        x_test = np.vstack([score(t_rf.residual[i], t_rf.variance[i], r_good) for i in t_idx])
        return x_train, x_test
    return fn


def baseline(kind: str) -> Method:
    from mapcli.baselines import DtwNearestNeighbour, EnvelopeCheck

    def predict(train: Split, test: Split) -> np.ndarray:
        ctx, _, idx = train
        w_train = np.stack([ctx.runs[i].wrench for i in idx])
        w_test = np.stack([test[0].runs[i].wrench for i in test[2]])
        labels = [ctx.labels[i] for i in idx]
        if kind == "envelope":
            if sum(label == SUCCESS for label in labels) < 2:
                return np.zeros(len(w_test))
            return EnvelopeCheck.fit(w_train, labels).predict(w_test).astype(float)
        return DtwNearestNeighbour.fit(w_train, labels).predict(w_test).astype(float)
    return predict


# --- protocols ----------------------------------------------------------------------


@dataclass(frozen=True)
class Outcome:
    protocol: str
    task: str
    dataset: str
    labels: tuple[str, ...]
    p: np.ndarray


def run_protocols(method: Method, data: Sequence[tuple[Context, RunFeatures]],
                  protocols: Sequence[str] = ("states", "loo", "demos")) -> list[Outcome]:
    out = []
    for ctx, rf in data:
        n = len(ctx.runs)
        for protocol in protocols:
            if protocol == "demos":
                continue
            folds = stratified_folds(ctx.y, 5) if protocol == "states" else \
                [np.array([i]) for i in range(n)]
            p = np.empty(n)
            for test in folds:
                train = np.setdiff1d(np.arange(n), test)
                p[test] = method((ctx, rf, train), (ctx, rf, test))
            out.append(Outcome(protocol, ctx.record.task, ctx.record.name, ctx.labels, p))
        if "demos" in protocols:
            others = [(c, f) for c, f in data
                      if c.record.task == ctx.record.task and c is not ctx]
            if not others:
                continue
            ps, labels = [], []
            for c, f in others:
                ps.append(method((ctx, rf, np.arange(n)), (c, f, np.arange(len(c.runs)))))
                labels.extend(c.labels)
            out.append(Outcome("demos", ctx.record.task, ctx.record.name, tuple(labels),
                               np.concatenate(ps)))
    return out


def summarise(outcomes: Sequence[Outcome], probabilistic: bool) -> dict[str, tuple]:
    from mapcli.metrics import verdict_stats

    rows = {}
    for protocol in ("states", "loo", "demos"):
        group = [o for o in outcomes if o.protocol == protocol]
        if not group:
            continue
        mean = float(np.mean([verdict_stats(o.labels, o.p).accuracy for o in group]))
        pooled = verdict_stats([lab for o in group for lab in o.labels],
                               np.concatenate([o.p for o in group]), probabilistic=probabilistic)
        rows[protocol] = (mean, pooled)
    return rows


def format_rows(name: str, rows: dict[str, tuple]) -> str:
    cells = []
    for protocol in ("states", "loo", "demos"):
        if protocol not in rows:
            cells.append(" " * 38)
            continue
        mean, s = rows[protocol]
        cells.append(f"{100 * mean:5.1f} {100 * s.accuracy:5.1f} [{100 * s.accuracy_low:4.1f},"
                     f"{100 * s.accuracy_high:5.1f}] e{100 * s.escape_rate:4.1f} "
                     f"B{s.brier:5.3f}")
    overall = np.mean([rows[p][0] for p in rows])
    return f"{name:34s} {100 * overall:5.1f} | " + " | ".join(cells)


def candidates() -> dict[str, Method]:
    m: dict[str, Method] = {
        "envelope": baseline("envelope"),
        "dtw_1nn": baseline("dtw_1nn"),
        "paper": nb_method(plain("paper", log=False)),
        "bhattacharyya": nb_method(plain("bhattacharyya", log=False)),
        "bhattacharyya log": nb_method(plain("bhattacharyya")),
        "predictive": nb_method(plain("predictive", log=False)),
        "trivial": nb_method(plain("trivial", log=False)),
    }
    for stat in ("mean_abs", "mean_z2", "frac2", "frac3", "max_abs", "longest2"):
        m[f"A {stat} log"] = nb_method(plain(f"A_{stat}"))
    m["A mean_z2 raw"] = nb_method(plain("A_mean_z2", log=False))
    m["A mean_z (signed)"] = nb_method(plain("A_mean_z", log=False))
    m["A nll"] = nb_method(plain("A_nll", log=False))
    m["A joint_nll"] = nb_method(plain("A_joint_nll", log=False))
    m["A mean_z2 log sum"] = nb_method(plain("A_mean_z2", axes="sum"))
    m["A mean_z2 log max"] = nb_method(plain("A_mean_z2", axes="max"))
    for stat in ("mean_z2", "max_abs"):
        m[f"Crms {stat} log"] = nb_method(plain(f"Crms_{stat}"))
        m[f"Cprior {stat} log"] = nb_method(plain(f"Cprior_{stat}"))
    m["residual (mapcli kind)"] = nb_method(plain("residual", log=False))
    m["Cnoise rms log"] = nb_method(plain("Cnoise_rms"))
    m["A mean_z2+bhatt log"] = nb_method(combine(plain("A_mean_z2"), plain("bhattacharyya")))
    m["A mean_z2+max_abs log"] = nb_method(combine(plain("A_mean_z2"), plain("A_max_abs")))
    for stat in ("mean_z2", "max_abs", "frac3"):
        m[f"B band {stat} log"] = nb_method(band(stat))
    m["B band mean_z2 log sum"] = nb_method(band("mean_z2", axes="sum"))
    m["B band mean_z2 log platt"] = nb_method(band("mean_z2"), calibrate=True)
    m["Crms mean_z2 log platt"] = nb_method(plain("Crms_mean_z2"), calibrate=True)
    m["B band mean_z2+A max_abs log"] = nb_method(combine(band("mean_z2"), plain("A_max_abs")))
    m["Bgp pool mean_z2 log"] = nb_method(pool_band(("mean_z2",)))
    m["Bgp pool+demo mean_z2 log"] = nb_method(pool_band(("mean_z2",), with_demo=True))
    m["Bgp pool mean_z2+max_abs log"] = nb_method(pool_band(("mean_z2", "max_abs")))
    return m


SLOW = ("Bgp", "dtw")
"""Candidates scored on states and demos only (a GP fit per fold makes LOO too slow)."""


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p_ingest = sub.add_parser("ingest")
    p_ingest.add_argument("root", type=Path)
    p_ingest.add_argument("cache", type=Path)
    p_score = sub.add_parser("score")
    p_score.add_argument("cache", type=Path)
    p_score.add_argument("--only", nargs="*", default=None, help="candidate names (substring)")
    p_score.add_argument("--loo", action="store_true", help="LOO for the slow candidates too")
    args = parser.parse_args(argv)
    if args.command == "ingest":
        ingest_tree(args.root, args.cache)
        return 0
    data = []
    cost: dict[str, list[float]] = {}
    for ctx in contexts(load_cache(args.cache)):
        rf = run_features(ctx)
        data.append((ctx, rf))
        for k, v in rf.cost_ms.items():
            cost.setdefault(k, []).append(v)
    print("cost per run (ms): " + ", ".join(f"{k} {np.mean(v):.1f}" for k, v in cost.items()))
    print(f"{'candidate':34s} {'mean':>5s} | {'states: mean pooled [CI] escape Brier':38s} | "
          f"{'loo':38s} | demos")
    for name, method in candidates().items():
        if args.only and not any(s in name for s in args.only):
            continue
        probabilistic = name not in ("envelope", "dtw_1nn")
        t0 = time.perf_counter()
        protocols = ("states", "demos") if any(s in name for s in SLOW) and not args.loo \
            else ("states", "loo", "demos")
        print(format_rows(name, summarise(run_protocols(method, data, protocols), probabilistic))
              + f"  ({time.perf_counter() - t0:.0f} s)", flush=True)
    return 0



# --- candidate b: a success-band GP on the pooled training successes ----------------------

POOL_MAX = 300
"""Points in the pooled success GP at most (subsampled evenly from every success)."""


def pooled_inputs(ctx: Context, i: int, x_scale: float) -> np.ndarray:
    """Run i's inputs with time scaled by its own demo's span and position by the pool's."""
    rec = ctx.record.runs[i]
    scaling = InputScaling(ctx.record.scaling.t_scale, x_scale)
    return embed_inputs(rec.t, rec.position, rec.orientation, scaling)


@dataclass(frozen=True)
class Pool:
    inputs: np.ndarray   # (P, 14)
    wrench: np.ndarray   # (P, 6)
    owner: np.ndarray    # (P,) run index each point came from
    axes: tuple[AxisGP, ...]


def fit_pool(ctx: Context, good: np.ndarray, with_demo: bool) -> Pool:
    from mapcli.model.gp import fit_axis
    from mapcli.model.numerics import single_threaded_blas

    x_scale = ctx.record.scaling.x_scale
    n_src = len(good) + (1 if with_demo else 0)
    step = max(1, int(np.ceil(n_src * len(ctx.record.demo.t) / POOL_MAX)))
    xs, ws, owner = [], [], []
    for i in good:
        xs.append(pooled_inputs(ctx, i, x_scale)[::step])
        ws.append(ctx.record.runs[i].wrench[::step])
        owner.append(np.full(len(xs[-1]), i))
    if with_demo:
        xs.append(ctx.demo.inputs[::step])
        ws.append(ctx.demo.wrench[::step])
        owner.append(np.full(len(xs[-1]), -1))
    inputs, wrench = np.vstack(xs), np.vstack(ws)
    with single_threaded_blas():
        axes = tuple(fit_axis(inputs, wrench[:, k], a, restarts=0)
                     for k, a in enumerate(gp.axis for gp in ctx.demo.axes))
    return Pool(inputs, wrench, np.concatenate(owner), axes)


def pool_factors(pool: Pool, keep: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per axis, the Cholesky factor of the pool GP's K on points ``keep`` and L^-1 w."""
    from scipy.linalg import solve_triangular

    from mapcli.model.kernel import KERNEL

    x = pool.inputs[keep]
    out = []
    for k, gp in enumerate(pool.axes):
        cov = KERNEL(x, x, gp.theta0, gp.theta1)
        cov[np.diag_indices_from(cov)] += gp.sigma2 + gp.jitter + 1e-10 * gp.theta0
        lower = np.linalg.cholesky(cov)
        out.append((lower, solve_triangular(lower, pool.wrench[keep, k], lower=True)))
    return out


def pool_z(pool: Pool, keep: np.ndarray, factors: list, inputs: np.ndarray,
           wrench: np.ndarray) -> np.ndarray:
    """Standardised residual (N, 6) of a run under the pool GP restricted to points `keep`."""
    from scipy.linalg import solve_triangular

    from mapcli.model.kernel import KERNEL

    z = np.empty_like(wrench)
    x = pool.inputs[keep]
    for k, gp in enumerate(pool.axes):
        lower, beta = factors[k]
        v = solve_triangular(lower, KERNEL(x, inputs, gp.theta0, gp.theta1), lower=True)
        mu = v.T @ beta
        var = np.maximum(gp.theta0 - np.sum(v * v, axis=0), 0.0) + gp.sigma2
        z[:, k] = (wrench[:, k] - mu) / np.sqrt(var)
    return z


def pool_band(stats: Sequence[str] = ("mean_z2",), *, with_demo: bool = False) -> FeatureFn:
    """Candidate b: residuals against a GP fitted to the training successes pooled."""
    cache: dict[tuple, tuple] = {}

    def fn(train: Split, test: Split) -> tuple[np.ndarray, np.ndarray]:
        ctx, _, idx = train
        key = (id(ctx), tuple(idx.tolist()), id(test[0]), tuple(test[2].tolist()))
        if key in cache:
            return cache[key]
        good = idx[ctx.y[idx] == 1]
        pool = fit_pool(ctx, good, with_demo)
        x_scale = ctx.record.scaling.x_scale

        def feats(z: np.ndarray) -> np.ndarray:
            s = z_stats(z)
            return np.log(np.concatenate([s[name] for name in stats]) + 1e-6)

        everything = np.ones(len(pool.owner), bool)
        full = pool_factors(pool, everything)

        def row(c: Context, i: int, own: bool) -> np.ndarray:
            keep = pool.owner != i if own else everything
            factors = pool_factors(pool, keep) if own else full
            return feats(pool_z(pool, keep, factors, pooled_inputs(c, i, x_scale),
                                c.record.runs[i].wrench))

        with single_threaded_blas():
            x_train = np.vstack([row(ctx, i, i in good) for i in idx])
            t_ctx, _, t_idx = test
            x_test = np.vstack([row(t_ctx, i, False) for i in t_idx])
        cache[key] = (x_train, x_test)
        return x_train, x_test
    return fn


if __name__ == "__main__":
    sys.exit(main())
