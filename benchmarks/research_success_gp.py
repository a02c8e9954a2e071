"""Research for issue 13: the residual against a GP of the training successes.

The ``transient`` default's first n_axes features are the ``residual`` kind's: the run's
wrench less the DEMO GP's mean at the run's own goal-relative inputs. One human demo is
a poor picture of where a robot's good runs push (across demos the robot's push is set
by its impedance, not by the demonstrator). The variant fits, in each training split and
per live axis, a GP to the training SUCCESSES' aligned steps (subsampled to at most
``M`` points; hyperparameters by mapcli's own eq. 4 fit, :func:`mapcli.model.gp.fit_axis`)
and takes ``g_k = 1/2 ln(mean_n (w_nk - mu_k(d_n))^2 + 1e-9)`` against its posterior
mean. Inputs: ``[t / (the run's own demo's time span), x / (the training dataset's demo
x_scale), u(q)]``. A training success is scored with its own points left out (same
hyperparameters); failures and held-out runs against all the training successes.

Variants (the ``mapcli`` row; rises, drops, guards, prior and the auto choice unchanged):
``replace`` puts ``g_k`` in place of the residual in ``transient``; ``add`` puts it
beside. Pre-registered rule: ``/work/wt/_notes/rule_success_gp.md`` (not committed;
restated in docs/method.md)::

    python benchmarks/research_success_gp.py /work/tune_seed1 \
        --cache /tmp/eval-cache/tuning-seed-1 [--failures 4]

Prints per variant and protocol (states, loo, demos) the pooled accuracy [Wilson 95 %],
escapes, false rejects and Brier; ``SG_MODES=shipped,add`` (environment) runs only those
variants. The runs are re-read from their logs for their inputs (checked against the
cached wrench) and each split fits its own GP, so a corpus takes several minutes. Not a
runtime part of mapcli.
"""

from __future__ import annotations

import math
import os
import sys
from typing import Any

import numpy as np
from _common import print_station, research_corpus

import mapcli.evaluation as evaluation
import mapcli.validation as validation
from mapcli.alignment import align_run
from mapcli.evaluation import STATION
from mapcli.ingest import ingest
from mapcli.labels import SUCCESS
from mapcli.model.axes import axis_columns
from mapcli.model.gp import fit_axis
from mapcli.model.kernel import InputScaling, embed_inputs
from mapcli.model.numerics import single_threaded_blas
from mapcli.validation import station_predict

M_POINTS = 240
MODES = tuple(os.environ.get("SG_MODES", "shipped,replace,add").split(","))
FLOOR = 1e-9


def packed_runs(data: Any) -> np.ndarray:
    """Each run's inputs (t / own demo span, x in metres, u(q)) and live-axis wrench,
    then its demo's x_scale, one row per run: (n, N * (14 + n_axes) + 1)."""
    from mapcli.runs import load_run

    path = data.dataset.demo_path
    demo = load_run(path) if path.suffix == ".npz" else ingest(path)
    own = InputScaling.from_demo(demo.t, demo.position)
    metres = InputScaling(t_scale=own.t_scale, x_scale=1.0)
    columns = list(axis_columns(data.axes))
    rows = []
    for log, wrench in zip(data.dataset.logs, data.wrenches, strict=True):
        run = align_run(ingest(log), demo)
        assert np.array_equal(run.wrench, wrench), log  # the cached features' run
        inputs = embed_inputs(run.t, run.position, run.orientation, metres)
        rows.append(np.concatenate([np.hstack([inputs, run.wrench[:, columns]]).ravel(),
                                    [own.x_scale]]))
    return np.vstack(rows)


def _unpack(x: np.ndarray, n_axes: int, x_scale: float) -> tuple[np.ndarray, np.ndarray]:
    body = x[:, :-1].reshape(len(x), -1, 14 + n_axes)
    inputs = body[:, :, :14].copy()
    inputs[:, :, 1:4] /= x_scale
    return inputs, body[:, :, 14:]


def _subsample(n_runs: int, n_steps: int) -> list[np.ndarray]:
    """Steps each success gives: ceil(M / S), evenly spaced, staggered by run index."""
    per = min(n_steps, math.ceil(M_POINTS / max(n_runs, 1)))
    stride = n_steps / per
    return [np.unique(np.floor((np.arange(per) + (i % 7) / 7.0) * stride).astype(int)
                      .clip(0, n_steps - 1)) for i in range(n_runs)]


class SuccessGP:
    """Per axis, a GP on the pooled (subsampled) steps of some successes."""

    def __init__(self, inputs: np.ndarray, wrench: np.ndarray, names: tuple[str, ...]) -> None:
        steps = _subsample(len(inputs), inputs.shape[1])
        self.owner = np.concatenate([np.full(len(s), i) for i, s in enumerate(steps)])
        self.x = np.vstack([inputs[i][s] for i, s in enumerate(steps)])
        self.y = np.vstack([wrench[i][s] for i, s in enumerate(steps)])
        self.d2 = ((self.x[:, None, :] - self.x[None, :, :]) ** 2).sum(-1)
        self.gps = [fit_axis(self.x, self.y[:, k], names[k]) for k in range(self.y.shape[1])]

    def mean(self, at: np.ndarray, without: int | None = None) -> np.ndarray:
        """(N, n_axes) posterior mean at ``at`` (N, 14); ``without``: a success left out."""
        keep = np.ones(len(self.x), bool) if without is None else self.owner != without
        x, y, d2 = self.x[keep], self.y[keep], self.d2[np.ix_(keep, keep)]
        cross = ((at[:, None, :] - x[None, :, :]) ** 2).sum(-1)
        out = np.empty((len(at), y.shape[1]))
        for k, gp in enumerate(self.gps):
            noise = (gp.sigma2 + gp.jitter) * np.eye(len(x))
            kk = gp.theta0 * np.exp(-0.5 * gp.theta1 * d2) + noise
            alpha = np.linalg.solve(kk, y[:, k])
            out[:, k] = gp.theta0 * np.exp(-0.5 * gp.theta1 * cross) @ alpha
        return out


def sg_features(model: SuccessGP, inputs: np.ndarray, wrench: np.ndarray,
                without: list[int | None]) -> np.ndarray:
    rows = []
    for x, w, drop in zip(inputs, wrench, without, strict=True):
        r = w - model.mean(x, drop)
        rows.append(0.5 * np.log(np.mean(r ** 2, axis=0) + FLOOR))
    return np.vstack(rows)


def sg_predictor(width: int, names: tuple[str, ...], mode: str):  # noqa: ANN201
    n_axes = len(names)

    def predict(train_x: np.ndarray, train_y: Any, test_x: np.ndarray) -> np.ndarray:
        train_rows, test_rows = train_x[:, :width].copy(), test_x[:, :width].copy()
        if mode != "shipped" and any(y == SUCCESS for y in train_y):
            x_scale = float(train_x[0, -1])
            tr_in, tr_w = _unpack(train_x[:, width:], n_axes, x_scale)
            te_in, te_w = _unpack(test_x[:, width:], n_axes, x_scale)
            good = [i for i, y in enumerate(train_y) if y == SUCCESS]
            with single_threaded_blas():
                model = SuccessGP(tr_in[good], tr_w[good], names)
                rank = {i: j for j, i in enumerate(good)}
                g_train = sg_features(model, tr_in, tr_w, [rank.get(i) for i in range(len(tr_in))])
                g_test = sg_features(model, te_in, te_w, [None] * len(te_in))
            train_rows = _with_g(train_rows, g_train, n_axes, mode)
            test_rows = _with_g(test_rows, g_test, n_axes, mode)
        return station_predict(train_rows, train_y, test_rows)
    return predict


def _with_g(rows: np.ndarray, g: np.ndarray, n_axes: int, mode: str) -> np.ndarray:
    if mode == "replace":
        out = rows.copy()
        out[:, :n_axes] = g
        return out
    # add: the transient block becomes [residual, rises, drops, g] (_split_add reads it)
    return np.concatenate([rows[:, :3 * n_axes], g, rows[:, 3 * n_axes:]], axis=1)


def _split_add(x: np.ndarray, kinds: Any) -> Any:
    """:func:`mapcli.validation.split_station_rows` for the ``add`` layout."""
    from mapcli.validation import StationRows, split_kinds

    x = np.asarray(x)
    widths = {"transient": 4}
    n_axes = (x.shape[1] - 1) // (sum(widths.get(k, 1) for k in kinds) + 2)
    demo = x[:, -1 - 2 * n_axes:-1]
    body = x[:, :-1 - 2 * n_axes]
    transient, rest = body[:, :4 * n_axes], body[:, 4 * n_axes:]
    features = {"transient": transient, **split_kinds(rest, kinds[1:])}
    clicks = np.exp(transient[:, n_axes:3 * n_axes] - demo).reshape(len(x), 2, n_axes)
    return StationRows(features, clicks, x[:, -1])


def main(argv: list[str]) -> int:
    _, data = research_corpus(argv, __doc__.split("\n")[0])
    packed = {id(d): packed_runs(d) for d in data}
    original_inputs, original_predictor = evaluation._inputs, evaluation._predictor
    original_split = validation.split_station_rows
    for mode in MODES:
        names = tuple(data[0].axes)
        width = original_inputs(data[0], STATION).shape[1]

        def inputs(d: Any, method: str) -> np.ndarray:
            return np.concatenate([original_inputs(d, method), packed[id(d)]], axis=1)

        evaluation._inputs = inputs
        validation.split_station_rows = _split_add if mode == "add" else original_split
        evaluation._predictor = lambda method, w=width, n=names, m=mode: sg_predictor(w, n, m)
        try:
            print_station(data, f"{mode:8s}")
        finally:
            evaluation._inputs, evaluation._predictor = original_inputs, original_predictor
            validation.split_station_rows = original_split
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
