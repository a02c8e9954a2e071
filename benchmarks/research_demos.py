"""Research for issue 13: why the ``demos`` protocol fails, and what transfers.

``evaluate``'s ``demos`` protocol trains on dataset A and assesses dataset B's runs,
each against B's OWN demo: a new demonstration fitted, the classifier kept. This
script scores the other reading of "the MAP generalises to other demonstrations":
the MAP is reused as trained, so B's runs (reproductions of another demonstration)
are aligned to and compared with A's demo, the one the classifier learnt against.
Same classifier, same rows otherwise (``evaluate``'s predictors), pooled over every
ordered pair (A, B) of datasets of a task::

    python benchmarks/research_demos.py /work/tune_seed1 --cache /tmp/eval-cache/tuning-seed-1

Prints per method: accuracy [Wilson 95 %], escape rate, false-reject rate, Brier.
Features against another dataset's demo are cached like ``evaluate``'s (keyed by the
demo's sha256). Not a runtime part of mapcli.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from _common import stats_line

from mapcli.evaluation import (
    PASS_FAIL_ONLY,
    STATION,
    Dataset,
    _inputs,
    _predictor,
    featurize,
    load_dataset,
)
from mapcli.metrics import verdict_stats
from mapcli.validation import ASSESS_THRESHOLD

METHODS = (STATION, "transient", "residual", "bhattacharyya", "band", "envelope",
           "dtw_1nn", "trivial")


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("root", type=Path, help="TASK/datasetN folders with labels.csv")
    parser.add_argument("--cache", type=Path, required=True)
    args = parser.parse_args(argv)
    by_task: dict[str, list[Dataset]] = {}
    for folder in sorted(p.parent for p in args.root.glob("*/*/labels.csv")):
        dataset = load_dataset(folder)
        by_task.setdefault(dataset.task, []).append(dataset)
    labels: dict[str, list[str]] = {m: [] for m in METHODS}
    scores: dict[str, list[np.ndarray]] = {m: [] for m in METHODS}
    for group in by_task.values():
        for a in group:
            trained = featurize(a, cache=args.cache)
            for b in group:
                if b is a:
                    continue
                # B's runs against A's demo: the MAP as trained
                tested = featurize(replace(b, demo_path=a.demo_path), cache=args.cache)
                for method in METHODS:
                    p = _predictor(method)(_inputs(trained, method), trained.labels,
                                           _inputs(tested, method))
                    labels[method] += tested.labels
                    scores[method].append(np.asarray(p, dtype=float))
    print(f"{args.root}: demos with the MAP reused (B's runs against A's demo), pooled")
    for method in METHODS:
        v = verdict_stats(labels[method], np.concatenate(scores[method]),
                          threshold=ASSESS_THRESHOLD,
                          probabilistic=method not in PASS_FAIL_ONLY)
        print(stats_line(f"{method:13s}", v))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
