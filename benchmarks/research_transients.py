"""Research for issue 13: the wrench transients the step means smooth away.

A snap-fit's click is a drop of a few newtons between two wrench samples; averaged
into 100 steps of a 4 s run it is gone, so no GP feature can see a hook that caught
only its edge. This script adds, per axis, ``ln`` of the mean of the ``k`` largest
sample-to-sample rises and drops of the logged wrench (:func:`mapcli.runs.wrench_transients`,
over the whole log here) to the ``residual`` features, and scores them with the
splits of :mod:`research_features` (stratified 5-fold ``states``, ``loo``, ``demos``).

Tune on a seed you do not report::

    mapcli simulate /work/tune_seed1 --seed 1
    python benchmarks/research_features.py ingest /work/tune_seed1 /tmp/feat13-cache
    python benchmarks/research_transients.py /work/tune_seed1 /tmp/feat13-cache

Prints, per candidate: mean | states | loo | demos (mean, pooled [Wilson 95 %], escape
rate, Brier). Not a runtime part of mapcli.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import research_features as rf  # noqa: E402

from mapcli.labels import read_labels  # noqa: E402
from mapcli.logs import read_log  # noqa: E402
from mapcli.runs import wrench_transients  # noqa: E402

TOPS = (1, 3, 5, 8, 12)


def transients_of(root: Path, task: str, dataset: str, log: str, top: int) -> np.ndarray:
    """ln of the (2, 6) rises and drops of one log's whole wrench stream."""
    values = read_log(root / task / dataset / log).wrench.values
    return np.log(np.maximum(wrench_transients(values, top), 1e-9))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path, help="the mapcli simulate tree")
    parser.add_argument("cache", type=Path, help="research_features.py ingest's cache")
    args = parser.parse_args(argv)
    data = []
    main_module = sys.modules["__main__"]  # the cache pickles research_features' records
    main_module.DatasetRecord = rf.DatasetRecord  # type: ignore[attr-defined]  # as __main__'s
    main_module.RunRecord = rf.RunRecord  # type: ignore[attr-defined]
    for ctx in rf.contexts(rf.load_cache(args.cache)):
        features = rf.run_features(ctx)
        for top in TOPS:
            features.values[f"T{top}"] = np.stack([
                transients_of(args.root, ctx.record.task, ctx.record.name, run.log, top).ravel()
                for run in ctx.record.runs])
        assert [r.path.name for r in read_labels(args.root / ctx.record.task / ctx.record.name
                                                 / "labels.csv")] == [r.log for r in
                                                                       ctx.record.runs]
        data.append((ctx, features))
    residual = rf.plain("residual", log=False)
    methods = {"residual": rf.nb_method(residual), "envelope": rf.baseline("envelope")}
    for top in TOPS:
        methods[f"residual + transients k={top}"] = rf.nb_method(
            rf.combine(residual, rf.plain(f"T{top}", log=False)))
        methods[f"transients alone k={top}"] = rf.nb_method(rf.plain(f"T{top}", log=False))
    print(f"{'candidate':34s} {'mean':>5s} | states | loo | demos")
    for name, method in methods.items():
        rows = rf.summarise(rf.run_protocols(method, data), name != "envelope")
        print(rf.format_rows(name, rows), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
