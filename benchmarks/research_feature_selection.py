"""Research for issue 13: Naive Bayes over the features that separate the classes only.

The ``transient`` default gives Naive Bayes 3 features per modelled axis (18 for six
axes), each weighed alike. A feature that does not tell failures from successes on
the training runs still adds its log-likelihood ratio to every verdict: noise that can
fail a good run (a good run 2-3 sd out on one of 18 features by chance) or pass a failed
one (seventeen good-looking features outvoting the one telling one). The variant sums
eq. 7 only over the features whose class separation on the training split,

    d_k = |mu_ks - mu_kf| / sqrt((var_ks + var_kf) / 2)

(the station's fitted means and prior-shrunk variances), is at least ``tau``; if none
reaches ``tau``, over the single best one. Still Naive Bayes, fitted on the labelled
runs alone; ``tau = 0`` is eq. 7. The ``mapcli`` row (guards included)::

    python benchmarks/research_feature_selection.py /work/tune_seed1 \
        --cache /tmp/eval-cache/tuning-seed-1 [--failures 4] [--margin M]

``--margin M`` sets the click guard's margin (:data:`mapcli.reasons.CLICK_GUARD_MARGIN`,
shipped 1.5) and then runs ``tau`` 0.5 and 1.0 only: selection with a tighter guard.

Prints per ``tau`` and protocol (states, loo, demos) the pooled accuracy [Wilson 95 %],
escapes, false rejects, Brier, and how many features were kept on average.
The features come from ``evaluate``'s cache. Not a runtime part of mapcli.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
from _common import pooled_line, research_corpus

from mapcli import classifier, reasons
from mapcli.classifier import NaiveBayes
from mapcli.evaluation import STATION, evaluate, summarize

TAUS = (0.0, 0.5, 1.0, 1.5, 2.0)


def separation(nb: NaiveBayes) -> np.ndarray:
    """``d_k`` of the module notes, ndarray of shape (n_features,)."""
    return np.abs(nb.theta[1] - nb.theta[0]) / np.sqrt(0.5 * (nb.var[0] + nb.var[1]))


@dataclass(frozen=True, eq=False)
class Selected(NaiveBayes):
    """:class:`NaiveBayes` whose joint likelihood sums only the ``keep`` features."""

    keep: np.ndarray | None = None

    def joint_log_likelihood(self, X: np.ndarray) -> np.ndarray:
        ll = self.axis_log_likelihood(X)                           # (n, 2, n_features)
        return np.log(self.class_prior) + ll[:, :, self.keep].sum(axis=2)


def main(argv: list[str]) -> int:
    margin = reasons.CLICK_GUARD_MARGIN
    if "--margin" in argv:
        at = argv.index("--margin")
        margin = float(argv[at + 1])
        argv = argv[:at] + argv[at + 2:]
    _, data = research_corpus(argv, __doc__.split("\n")[0])
    print(f"click guard margin {margin}", flush=True)
    shipped = classifier.fit_naive_bayes
    shipped_margin = reasons.CLICK_GUARD_MARGIN
    taus = TAUS if margin == shipped_margin else tuple(t for t in TAUS if t in (0.5, 1.0))
    for tau in taus:
        kept: list[int] = []

        def fit(x: np.ndarray, labels: Any, _tau: float = tau, _kept: list[int] = kept,
                **kwargs: Any) -> NaiveBayes:
            nb = shipped(x, labels, **kwargs)
            if _tau == 0.0:
                _kept.append(nb.n_features)
                return nb
            d = separation(nb)
            keep = d >= _tau
            if not keep.any():
                keep = d == d.max()
            _kept.append(int(keep.sum()))
            return Selected(nb.classes, nb.class_prior, nb.theta, nb.var, nb.var_smoothing,
                            nb.prior_runs, keep=keep)
        try:
            classifier.fit_naive_bayes = fit
            reasons.CLICK_GUARD_MARGIN = margin
            for s in summarize(evaluate(data, methods=(STATION,),
                                        protocols=("states", "loo", "demos"))):
                print(pooled_line(f"tau {tau:.1f}", s), flush=True)
            print(f"tau {tau:.1f} features kept, mean over fits: {np.mean(kept):.1f}",
                  flush=True)
        finally:
            classifier.fit_naive_bayes = shipped
            reasons.CLICK_GUARD_MARGIN = shipped_margin
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
