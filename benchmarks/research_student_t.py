"""Research for issue 13, tried and not shipped: the Student-t posterior predictive in
place of eq. 7's plug-in normal.

Eq. 7 with the estimated mean and variance plugged in treats them as known. The
posterior predictive of the same normal model (flat prior on the mean, the station's
variance prior of ``nu`` pseudo-runs, :mod:`mapcli.classifier`) is Student-t::

    dof_l  = n_l + nu - 1
    s_kl^2 = var_kl (n_l + nu) / dof_l (1 + 1 / n_l)
    p(m_k | c_l, training runs) = t_dof_l(m_k | mu_kl, s_kl^2)

Its tails depend on the class's run count ``n_l``. On the balanced tuning seeds (10 + 10
runs a dataset) it looked better than the normal; on the real HIRO logs (6 failures
against 19-24 successes a dataset) it halved ``demos`` accuracy, because a run unlike
both classes goes to the class with the heavier tails, the one with fewer runs
(docs/method.md, "Tried and not shipped"). ``--failures K`` keeps every success and the
first K failures of each dataset, to show that on tuning data.

    python benchmarks/research_student_t.py /work/tune_seed1 --cache CACHE [--failures 4]

Prints, per variant and protocol, the ``mapcli`` row (guards included) and the
``trivial`` baseline with the same Naive Bayes, pooled. Not a runtime part of mapcli.
"""

from __future__ import annotations

import contextlib
import functools
import math
import sys
from collections.abc import Iterator
from typing import Any

import numpy as np
from _common import print_station_and_trivial, research_corpus

from mapcli import classifier, evaluation, validation

_FIT = classifier.fit_naive_bayes
_TERMS = classifier.NaiveBayes._log_normal_terms


def _fit_keeping_counts(X: np.ndarray, labels: Any, **kw: Any) -> classifier.NaiveBayes:
    model = _FIT(X, labels, **kw)
    counts = np.array([list(labels).count(c) for c in classifier.CLASSES], dtype=float)
    object.__setattr__(model, "_counts", counts)
    return model


COMMON_DOF = False
"""Both classes' tails at the smaller class's degrees of freedom (the ``common dof``
variant: a run unlike both classes is then not decided by which has more runs)."""


def _student_terms(self: classifier.NaiveBayes, X: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The Student-t predictive's log density terms, as ``_log_normal_terms`` splits them."""
    X = self._check(X)
    n = self._counts[:, None]                                   # type: ignore[attr-defined]
    dof = np.maximum(n + self.prior_runs - 1.0, 1.0)
    if COMMON_DOF:
        dof = np.full_like(dof, dof.min())
    scale2 = self.var * (n + self.prior_runs) / dof * (1.0 + 1.0 / n)
    log_norm = (np.array([math.lgamma((d + 1.0) / 2.0) - math.lgamma(d / 2.0)
                          for d in dof[:, 0]])[:, None] - 0.5 * np.log(dof * math.pi * scale2))
    z2 = (X[:, None, :] - self.theta[None]) ** 2 / scale2[None]
    return log_norm, -0.5 * (dof[None] + 1.0) * np.log1p(z2 / dof[None])


@contextlib.contextmanager
def student_t(on: bool, common_dof: bool = False) -> Iterator[None]:
    """The station's Naive Bayes (and ``trivial``'s, at the station's prior) with the
    Student-t predictive (``common_dof``: :data:`COMMON_DOF`), or the shipped normal."""
    global COMMON_DOF
    shipped = evaluation.nb_predict
    try:
        COMMON_DOF = common_dof
        if on:
            classifier.fit_naive_bayes = _fit_keeping_counts
            classifier.NaiveBayes._log_normal_terms = _student_terms   # type: ignore[method-assign]
        evaluation.nb_predict = functools.partial(
            validation.nb_predict, prior_runs=classifier.VARIANCE_PRIOR_RUNS)
        yield
    finally:
        COMMON_DOF = False
        classifier.fit_naive_bayes = _FIT
        classifier.NaiveBayes._log_normal_terms = _TERMS               # type: ignore[method-assign]
        evaluation.nb_predict = shipped


def main(argv: list[str]) -> int:
    root, data = research_corpus(argv, __doc__.split("\n")[0])
    runs = sum(len(d.labels) for d in data)
    failures = sum(d.labels.count("failure") for d in data)
    print(f"{root}: {runs} runs ({failures} failures); nu = "
          f"{classifier.VARIANCE_PRIOR_RUNS:g}", flush=True)
    for name, on, common in (("normal (shipped)", False, False), ("Student-t", True, False),
                             ("t, common dof", True, True)):
        with student_t(on, common):
            print_station_and_trivial(data, name)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
