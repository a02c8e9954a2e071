"""Research for issue 13: how far another demo's good runs sit from one demo's, per feature.

The ``demos`` protocol trains on dataset A and judges dataset B's runs, each against B's
own demo. For every ordered pair (A, B) of datasets of a task and every feature of the
shipped ``transient`` kind, this prints, in units of A's successes' standard deviation:

* the **demo shift**: B's successes' mean less A's successes' mean;
* the **failure separation**: A's failures' mean less A's successes' mean;

then, per feature group (residual, rises, drops) and axis, the median of ``|shift|`` over
the pairs and of ``|separation|`` over the datasets. Where a good run of another demo
sits as far from the training successes as a failed run of the same demo does, no
classifier trained on one dataset can tell the two apart on that feature. Label-free
features only (the cache of ``evaluate``)::

    python benchmarks/research_demo_shift.py /work/tune_seed1 \
        --cache /tmp/eval-cache/tuning-seed-1

Not a runtime part of mapcli.
"""

from __future__ import annotations

import sys

import numpy as np
from _common import research_corpus

from mapcli.features import feature_names
from mapcli.labels import SUCCESS

KIND = "transient"
GROUPS = ("residual", "rises", "drops")


def _stats(features: np.ndarray, labels: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray,
                                                                  np.ndarray]:
    good = np.array([label == SUCCESS for label in labels])
    return (features[good].mean(axis=0), features[good].std(axis=0, ddof=1),
            features[~good].mean(axis=0))


def main(argv: list[str]) -> int:
    _, data = research_corpus(argv, __doc__.split("\n")[0])
    axes = tuple(data[0].axes)
    names = feature_names(KIND, axes)
    shifts: list[np.ndarray] = []
    separations: list[np.ndarray] = []
    by_task: dict[str, list] = {}
    for d in data:
        by_task.setdefault(d.dataset.task, []).append(d)
        mean, sd, fail = _stats(d.features[KIND], d.labels)
        separations.append((fail - mean) / sd)
    for group in by_task.values():
        for a in group:
            mean_a, sd_a, _ = _stats(a.features[KIND], a.labels)
            for b in group:
                if b is not a:
                    mean_b, _, _ = _stats(b.features[KIND], b.labels)
                    shifts.append((mean_b - mean_a) / sd_a)
    shift = np.median(np.abs(np.vstack(shifts)), axis=0).reshape(len(GROUPS), len(axes))
    sep = np.median(np.abs(np.vstack(separations)), axis=0).reshape(len(GROUPS), len(axes))
    print(f"{len(shifts)} ordered pairs of datasets, {len(separations)} datasets; "
          f"median |difference| in training-success sd ({len(names)} features)")
    print(f"{'':22s}" + "".join(f"{a:>8s}" for a in axes))
    for g, group_name in enumerate(GROUPS):
        print(f"{group_name + ' demo shift':22s}" + "".join(f"{v:8.1f}" for v in shift[g]))
        print(f"{group_name + ' failure sep.':22s}" + "".join(f"{v:8.1f}" for v in sep[g]))
    all_shift = np.abs(np.vstack(shifts))
    print(f"pairs with some feature shifted > 3 sd: {np.mean(all_shift.max(axis=1) > 3):.0%}; "
          f"features shifted > 3 sd per pair, median: "
          f"{np.median((all_shift > 3).sum(axis=1)):.0f} of {len(names)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
