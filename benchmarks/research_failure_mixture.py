"""Research for issue 13: a failure class that may look good on any one feature.

Most escapes left within a dataset on the tuning seeds are the round snap-fit's
``edge_latch``: a weak Fz drop, every other feature like a good run's. Eq. 7 gives the
failure class one Gaussian per feature, fitted to failures of several modes, so it is
wide, and a run near the successes on seventeen features collects their evidence for
"success" on each. The variant keeps the successes' Gaussians and makes each feature of
a failed run, with probability ``pi``, distributed like a success's:

    p(m_k | failure) = pi N(m_k | mu_ks, var_ks) + (1 - pi) N(m_k | mu_kf, var_kf)

(``s`` success, ``f`` failure: eq. 7's fitted Gaussians, the station's variance prior)

still Naive Bayes (features independent given the class), fitted on the labelled runs
alone; ``pi = 0`` is eq. 7. The ``mapcli`` row (guards included), ``states`` and
``loo``::

    python benchmarks/research_failure_mixture.py /work/tune_seed2 \
        --cache /tmp/eval-cache/tuning-seed-2 [--failures 4]

Prints per ``pi`` the pooled accuracy [Wilson 95 %], escapes, false rejects, Brier.
The features come from ``evaluate``'s cache. Not a runtime part of mapcli.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
from _common import pooled_line, research_corpus

from mapcli import classifier
from mapcli.classifier import NaiveBayes
from mapcli.evaluation import STATION, evaluate, summarize

PIS = (0.0, 0.3, 0.5, 0.8)


@dataclass(frozen=True, eq=False)
class FailureMixture(NaiveBayes):
    """:class:`NaiveBayes` whose failure class is the mixture of the module notes."""

    pi: float = 0.5

    def joint_log_likelihood(self, X: np.ndarray) -> np.ndarray:
        return np.log(self.class_prior) + self.axis_log_likelihood(X).sum(axis=2)

    def axis_log_likelihood(self, X: np.ndarray) -> np.ndarray:
        log_norm, quad = self._log_normal_terms(X)
        ll = log_norm[None] + quad                                 # (n, 2, n_features)
        f, s = self.classes.index("failure"), self.classes.index("success")
        out = ll.copy()
        out[:, f] = np.logaddexp(math.log(self.pi) + ll[:, s],
                                 math.log1p(-self.pi) + ll[:, f])
        return out


def main(argv: list[str]) -> int:
    _, data = research_corpus(argv, __doc__.split("\n")[0])
    shipped = classifier.fit_naive_bayes
    for pi in PIS:
        def fit(x: np.ndarray, labels: Any, _pi: float = pi, **kwargs: Any) -> NaiveBayes:
            nb = shipped(x, labels, **kwargs)
            if _pi == 0.0:
                return nb
            return FailureMixture(nb.classes, nb.class_prior, nb.theta, nb.var,
                                  nb.var_smoothing, nb.prior_runs, pi=_pi)
        try:
            classifier.fit_naive_bayes = fit
            for s in summarize(evaluate(data, methods=(STATION,), protocols=("states", "loo"))):
                print(pooled_line(f"pi {pi:.1f}", s), flush=True)
        finally:
            classifier.fit_naive_bayes = shipped
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
