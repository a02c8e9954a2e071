"""Research for issue 13: does training on the runs of two demos carry over to a third?

``evaluate``'s ``demos`` protocol trains on ONE dataset (one demo and its labelled runs)
and judges another dataset's runs, each against its own demo. A station that re-teaches
its motion can instead train on the labelled runs of every demo it has (``labels.csv``'s
``demo`` column). This script measures that remedy: for every task with at least three
datasets and every dataset B of it, the ``mapcli`` row is trained on all the OTHER
datasets' runs together (each run's features against its own demo, as ``train`` computes
them) and judges B's runs against B's demo; the one-dataset ``demos`` protocol on the
same runs is printed beside it::

    python benchmarks/research_pooled_demos.py /work/tune_seed1 \
        --cache /tmp/eval-cache/tuning-seed-1

Prints per method the pooled accuracy [Wilson 95 %], escapes, false rejects, Brier.
Not a runtime part of mapcli.
"""

from __future__ import annotations

import sys

import numpy as np
from _common import research_corpus, stats_line

from mapcli.evaluation import PASS_FAIL_ONLY, STATION, _inputs, _predictor
from mapcli.metrics import verdict_stats
from mapcli.validation import ASSESS_THRESHOLD

METHODS = (STATION, "trivial", "dtw_1nn", "envelope")


def main(argv: list[str]) -> int:
    _, data = research_corpus(argv, __doc__.split("\n")[0])
    by_task: dict[str, list] = {}
    for d in data:
        by_task.setdefault(d.dataset.task, []).append(d)
    rows: dict[str, tuple[list[str], list[np.ndarray]]] = {}
    for method in METHODS:
        for protocol in ("one demo", "other demos"):
            rows[f"{method} {protocol}"] = ([], [])
    for group in by_task.values():
        if len(group) < 3:
            continue
        for b in group:
            others = [a for a in group if a is not b]
            for method in METHODS:
                predict = _predictor(method)
                tested = _inputs(b, method)
                for a in others:  # the demos protocol: one training dataset
                    labels, scores = rows[f"{method} one demo"]
                    labels += b.labels
                    scores.append(np.asarray(predict(_inputs(a, method), a.labels, tested),
                                             dtype=float))
                labels, scores = rows[f"{method} other demos"]
                train_x = np.concatenate([_inputs(a, method) for a in others])
                train_y = [label for a in others for label in a.labels]
                labels += b.labels
                scores.append(np.asarray(predict(train_x, train_y, tested), dtype=float))
    print("each dataset B judged against its own demo by a model trained on one other "
          "dataset (the demos protocol) or on all the others together")
    for name, (labels, scores) in rows.items():
        method = name.split()[0]
        v = verdict_stats(labels, np.concatenate(scores), threshold=ASSESS_THRESHOLD,
                          probabilistic=method not in PASS_FAIL_ONLY)
        print(stats_line(f"{name:22s}", v))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
