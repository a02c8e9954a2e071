"""Research for issue 13: features relative to the run's own demo, for ``demos``.

Across demos (``evaluate``'s ``demos`` protocol: trained on dataset A, assessed on B's
runs against B's demo) almost every error is a good run failed by Naive Bayes: the
``transient`` features of B's successes sit a few of A's standard deviations away. Two
parts of those features are absolute: the rises and drops ``ln R_k``, ``ln D_k`` (a
stronger snap in B's setup is stronger in all of B's runs) and the residual's scale,
the demo's wrench power. The variants replace them by the same quantities relative to
the run's own demo, computed from the run and its demo alone:

- ``rel clicks``: ``ln R_k - ln R_k^demo`` and ``ln D_k - ln D_k^demo``;
- ``rel noise``: the residual RMS relative to the demo GP's fitted noise sd,
  ``f_k + 1/2 ln(P_k / sigma2_k)`` (``P_k`` the demo's wrench power plus noise, the
  shipped normaliser);
- both;
- ``axis-centred residual``: the residual features less their mean over the run's axes,
  ``f_k - mean_j f_j`` (the log-scale analogue of the seed's eq. 6, which divides each
  axis's distance by their sum): a shift common to every axis of B's runs cancels.

The first three are a constant shift of a feature within one dataset, so ``states`` and
``loo`` verdicts cannot move (the script checks it) and only ``demos`` can; the last
changes every protocol::

    python benchmarks/research_demo_relative.py /work/tune_seed1 \
        --cache /tmp/eval-cache/tuning-seed-1 [--failures 4]

Prints per variant the ``mapcli`` row pooled per protocol, the McNemar p of its demos
verdicts against the shipped features, and whether states/loo verdicts are identical.
The features come from ``evaluate``'s cache. Not a runtime part of mapcli.
"""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np
from _common import pooled_line, research_corpus

from mapcli.evaluation import (
    STATION,
    FeaturizedDataset,
    _correct,
    evaluate,
    mcnemar_p,
    summarize,
)
from mapcli.features import TRANSIENT_FLOOR
from mapcli.ingest import IngestSettings, ingest
from mapcli.model.axes import live_axes
from mapcli.model.gp import WrenchModel
from mapcli.model.kernel import InputScaling
from mapcli.runs import load_run
from mapcli.validation import ASSESS_THRESHOLD

VARIANTS = ("shipped", "rel clicks", "rel noise", "rel clicks + noise", "axis-centred residual")


def demo_noise_shift(data: FeaturizedDataset) -> np.ndarray:
    """``1/2 ln(P_k / sigma2_k)`` of the dataset's demo, per live axis. (n_axes,)"""
    path = data.dataset.demo_path
    run = load_run(path) if path.suffix == ".npz" else ingest(path, IngestSettings())
    scaling = InputScaling.from_demo(run.t, run.position)
    model = WrenchModel.fit(run.t, run.position, run.orientation, run.wrench, scaling,
                            axes=live_axes(run.wrench))
    power = np.array([np.mean(model.wrench[:, k] ** 2) + a.sigma2
                      for k, a in enumerate(model.axes)])
    sigma2 = np.array([a.sigma2 for a in model.axes])
    return 0.5 * np.log(power / sigma2)


def variant(data: FeaturizedDataset, name: str, noise_shift: np.ndarray) -> FeaturizedDataset:
    """``data`` with its ``transient`` features made relative to its demo as ``name``."""
    if name == "shipped":
        return data
    x = np.array(data.features["transient"], dtype=float)
    n_axes = x.shape[1] // 3
    demo_transients = data.demo_transients
    if "clicks" in name:
        demo = np.log(np.maximum(data.demo_transients, TRANSIENT_FLOOR)).ravel()
        x[:, n_axes:] -= demo
        demo_transients = np.ones_like(data.demo_transients)  # the click guard: already relative
    if "noise" in name:
        x[:, :n_axes] += noise_shift
    if name == "axis-centred residual":
        x[:, :n_axes] -= x[:, :n_axes].mean(axis=1, keepdims=True)
    return replace(data, features={**data.features, "transient": x},
                   demo_transients=demo_transients)


def _verdicts(scores: list, protocol: str) -> np.ndarray:
    return np.concatenate([np.asarray(s.p_success) >= ASSESS_THRESHOLD
                           for s in scores if s.protocol == protocol])


def main(argv: list[str]) -> int:
    _, data = research_corpus(argv, __doc__.split("\n")[0])
    shifts = [demo_noise_shift(d) for d in data]
    base = None
    for name in VARIANTS:
        scores = evaluate([variant(d, name, s) for d, s in zip(data, shifts, strict=True)],
                          methods=(STATION,))
        for s in summarize(scores):
            print(pooled_line(f"{name:20s}", s), flush=True)
        if base is None:
            base = scores
            continue
        same = all(np.array_equal(_verdicts(base, p), _verdicts(scores, p))
                   for p in ("states", "loo"))
        a, b = (_correct([s for s in run if s.protocol == "demos"]) for run in (base, scores))
        print(f"{name:20s} states/loo verdicts identical: {same}; demos errors "
              f"{int((~a).sum())} -> {int((~b).sum())}, McNemar p = "
              f"{mcnemar_p(int((a & ~b).sum()), int((b & ~a).sum())):.3g}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
