"""Research for issue 13: Naive Bayes with each feature's evidence clipped.

Within a dataset the confident false rejects (p near 0 for a good run) come from one
feature far outside the training successes, most often a rise or drop on a lateral axis
6-13 of the successes' standard deviations away, where the failures' wider spread gives
that one feature 15-74 nats of evidence for "failed". The variant bounds what one feature
can say: the log-odds of eq. 8 becomes

    ln p(success) / p(failure) + sum_k clip(d_k, -c, c),
    d_k = ln N(m_k | mu_k,success, s_k,success^2) - ln N(m_k | mu_k,failure, s_k,failure^2)

with the same fitted means, variances (the station's prior) and class prior; the guards
and features are unchanged. ``c`` = 2, 4, 8 nats are the candidates (pre-registered rule:
``/work/wt/_notes/rule_clipped_evidence.md``, restated in docs/method.md). The
``mapcli`` row::

    python benchmarks/research_clipped_evidence.py /work/tune_seed1 \\
        --cache /tmp/eval-cache/tuning-seed-1 [--failures 4]

Prints per variant and protocol (states, loo, demos) the pooled accuracy [Wilson 95 %],
escapes, false rejects and Brier. Not a runtime part of mapcli.
"""

from __future__ import annotations

import sys

import numpy as np
from _common import print_station, research_corpus

from mapcli.classifier import NaiveBayes

CLIPS = (None, 2.0, 4.0, 8.0)  # None: shipped


def clipped_joint(clip: float):  # noqa: ANN201
    """:meth:`NaiveBayes.joint_log_likelihood` with each feature's log-ratio clipped:
    the failure column is ``ln p(failure)``, the success column ``ln p(success)`` plus
    the clipped sum, so :meth:`predict_proba` and :meth:`log_odds` follow."""
    def joint(self: NaiveBayes, X: np.ndarray) -> np.ndarray:
        terms = self.axis_log_likelihood(X)                     # (n, 2, n_features)
        s, f = self.classes.index("success"), self.classes.index("failure")
        ratio = np.clip(terms[:, s, :] - terms[:, f, :], -clip, clip).sum(axis=1)
        out = np.empty((terms.shape[0], 2))
        out[:, f] = np.log(self.class_prior[f])
        out[:, s] = np.log(self.class_prior[s]) + ratio
        return out
    return joint


def main(argv: list[str]) -> int:
    _, data = research_corpus(argv, __doc__.split("\n")[0])
    shipped = NaiveBayes.joint_log_likelihood
    for clip in CLIPS:
        label = "shipped" if clip is None else f"c = {clip:g}"
        NaiveBayes.joint_log_likelihood = shipped if clip is None else clipped_joint(clip)
        try:
            print_station(data, f"{label:8s}")
        finally:
            NaiveBayes.joint_log_likelihood = shipped
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
