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
pooled variance (a linear rule); mapcli ships ``nu = 1``
(:data:`mapcli.classifier.VARIANCE_PRIOR_RUNS`). Tune on a seed you do not report::

    mapcli simulate /work/tune_seed1 --seed 1
    python benchmarks/research_classifier.py /work/tune_seed1 --cache /tmp/eval-cache/tuning-seed-1

Prints, per variant and protocol, the ``mapcli`` row (exactly fit-demo + train +
assess, guards included) and the ``trivial`` baseline given the same prior (``evaluate``
keeps trivial at the seed's estimate, its stronger setting on states and loo), pooled:
accuracy [Wilson 95 %], escapes, false rejects, Brier.
The features come from ``evaluate``'s cache. Not a runtime part of mapcli.
"""

from __future__ import annotations

import contextlib
import functools
import sys
from collections.abc import Iterator

from _common import print_station_and_trivial, research_corpus

from mapcli import classifier, evaluation, validation

TIED = 1e12
"""Pseudo-runs that make both classes' variances the pooled ones (a linear rule)."""

VARIANTS: tuple[tuple[str, float], ...] = (
    ("nu 0 (the seed)", 0.0), ("nu 1 (shipped)", 1.0), ("nu 2", 2.0), ("nu 4", 4.0),
    ("nu 8", 8.0), ("nu 16", 16.0), ("nu 32", 32.0), ("tied", TIED))


@contextlib.contextmanager
def variant(nu: float) -> Iterator[None]:
    """The station's prior at ``nu`` pseudo-runs; the ``trivial`` baseline with it too."""
    shipped_nu, shipped_trivial = classifier.VARIANCE_PRIOR_RUNS, evaluation.nb_predict
    try:
        classifier.VARIANCE_PRIOR_RUNS = nu
        evaluation.nb_predict = functools.partial(validation.nb_predict, prior_runs=nu)
        yield
    finally:
        classifier.VARIANCE_PRIOR_RUNS, evaluation.nb_predict = shipped_nu, shipped_trivial


def main(argv: list[str]) -> int:
    _, data = research_corpus(argv, __doc__.split("\n")[0])
    for name, nu in VARIANTS:
        with variant(nu):
            print_station_and_trivial(data, name)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
