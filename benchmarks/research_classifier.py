"""Research for issue 13: the Naive Bayes variances (seed eq. 7) with few training runs.

With the ``transient`` default a station's Naive Bayes has 3 features per axis (18 for
six axes) and, in a 5-fold split of a 20-run dataset, about 8 runs per class: each
class's variance of each feature is an estimate from 8 numbers, and a run that lands
where one class's estimate happens to be narrow is judged by that accident. The
variants shrink each class's variance towards the two classes' pooled (within-class)
variance of that feature, the conjugate (inverse-gamma) MAP estimate with ``nu``
pseudo-runs at the pooled value::

    var_kl <- (n_l var_kl + nu var_pool_k) / (n_l + nu)

``nu = 0`` is the seed's maximum-likelihood estimate; ``tied`` gives both classes the
pooled variance (a linear rule). ``normal``: eq. 7's normal with these estimates plugged
in; ``t``: its Student-t posterior predictive (``mapcli.classifier`` module notes).
mapcli ships ``t, nu 1`` (:data:`mapcli.classifier.VARIANCE_PRIOR_RUNS`,
:data:`mapcli.classifier.STUDENT_T`). Tune on a seed you do not report::

    mapcli simulate /work/tune_seed1 --seed 1
    python benchmarks/research_classifier.py /work/tune_seed1 --cache /tmp/eval-cache/tuning-seed-1

Prints, per variant and protocol, the ``mapcli`` row (exactly fit-demo + train +
assess, guards included) and the ``trivial`` baseline given the same Naive Bayes
(``evaluate`` gives trivial its stronger setting per protocol,
:data:`mapcli.evaluation.TRIVIAL_NB`), pooled: accuracy [Wilson 95 %], escapes, false
rejects, Brier.
The features come from ``evaluate``'s cache. Not a runtime part of mapcli.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator

from _common import pooled_line, research_corpus

from mapcli import classifier, evaluation
from mapcli.evaluation import STATION, evaluate, summarize

TIED = 1e12
"""Pseudo-runs that make both classes' variances the pooled ones (a linear rule)."""

VARIANTS: tuple[tuple[str, float, bool], ...] = (
    ("normal nu 0 (seed)", 0.0, False), ("normal nu 1", 1.0, False),
    ("normal nu 2", 2.0, False), ("normal nu 4", 4.0, False), ("normal nu 8", 8.0, False),
    ("normal nu 16", 16.0, False), ("normal nu 32", 32.0, False),
    ("normal tied", TIED, False),
    ("t nu 1 (shipped)", 1.0, True), ("t nu 2", 2.0, True),
    ("t nu 4", 4.0, True))


@contextlib.contextmanager
def variant(nu: float, student_t: bool) -> Iterator[None]:
    """The station's prior at ``nu`` pseudo-runs and its class-conditionals; the
    ``trivial`` baseline with them too."""
    shipped = (classifier.VARIANCE_PRIOR_RUNS, classifier.STUDENT_T, evaluation.TRIVIAL_NB)
    try:
        classifier.VARIANCE_PRIOR_RUNS, classifier.STUDENT_T = nu, student_t
        evaluation.TRIVIAL_NB = dict.fromkeys(evaluation.PROTOCOLS, (nu, student_t))
        yield
    finally:
        classifier.VARIANCE_PRIOR_RUNS, classifier.STUDENT_T, evaluation.TRIVIAL_NB = shipped


def main(argv: list[str]) -> int:
    _, data = research_corpus(argv, __doc__.split("\n")[0])
    for name, nu, student_t in VARIANTS:
        with variant(nu, student_t):
            summaries = summarize(evaluate(data, methods=(STATION, "trivial")))
        for s in summaries:
            print(pooled_line(f"{name:18s} {s.method:8s}", s), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
