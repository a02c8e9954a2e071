"""Experiment behind docs/performance.md section 8: could the polish skip its extra starts?

The polish runs L-BFGS-B from up to ``1 + restarts`` local maxima of the grid screen;
the extra starts cost over half of a fit and rarely win. Skipping an extra start whose
value at the start (the screen's cell, or the cell refined as in
``experiment_newton.py``) is more than ``G`` nats below the best optimum polished so
far would be safe if an extra start's polished optimum were never far above its start
value. Measured on the demo and the first four reproductions of every dataset under
the given roots (N steps, six axes, each start polished as shipped)::

    python benchmarks/experiment_skip_starts.py sample_logs /work/tune_seed1 [--samples 150]

Prints how far the polish climbs from each start, and per ``G`` how many extra starts
the rule would skip and on how many axes the best optimum would then be lower.
Not a runtime part of mapcli.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _common import screened_axes
from experiment_newton import lbfgsb, refined
from threadpoolctl import threadpool_limits

from mapcli.ingest import IngestSettings, ingest
from mapcli.model import optimise as opt
from mapcli.model.kernel import InputScaling, embed_inputs


def starts_table(roots: list[Path], samples: int) -> np.ndarray:
    """(axis, start index, value at the screen cell, at the refined cell, polished) rows."""
    settings = IngestSettings(samples=samples)
    rows = []
    axis = 0
    for root in roots:
        for folder in sorted({p.parent for p in root.glob("*/dataset*/labels.csv")}):
            demo = ingest(folder / "demo.mcap", settings)
            runs = [demo] + [ingest(r, settings, align_to=demo)
                             for r in sorted(folder.glob("rep_*.mcap"))[:4]]
            scaling = InputScaling.from_demo(demo.t, demo.position)
            for run in runs:
                if np.any(np.ptp(run.wrench, axis=0) == 0):
                    continue
                inputs = embed_inputs(run.t, run.position, run.orientation, scaling)
                with threadpool_limits(1, user_api="blas"):
                    for a in screened_axes(inputs, run.wrench):
                        objective = opt.Objective(a.d2, a.w)
                        for i, start in enumerate(a.starts):
                            moved = refined(a.spectra, a.column, a.bounds, start,
                                            a.d2.shape[0])
                            rows.append((axis, i, objective(np.asarray(start))[0],
                                         objective(moved)[0],
                                         lbfgsb(objective, start, a.box)[0]))
                        axis += 1
    return np.array(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("roots", type=Path, nargs="+", help="TASK/datasetN folders below")
    parser.add_argument("--samples", type=int, default=150)
    args = parser.parse_args()
    rows = starts_table(args.roots, args.samples)
    axis, index = rows[:, 0].astype(int), rows[:, 1].astype(int)
    polished = rows[:, 4]
    extra = int((index > 0).sum())
    print(f"{axis.max() + 1} axes, {len(rows)} starts ({extra} extra)")
    for column, name in ((2, "screen cell"), (3, "refined cell")):
        climb = polished - rows[:, column]
        print(f"polished minus {name}: largest {climb.max():.1f} nats, 99th percentile "
              f"{np.percentile(climb, 99):.1f}")
        for gap in (1.0, 5.0, 20.0):
            skipped = lower = 0
            for a in np.unique(axis):
                mine = np.flatnonzero(axis == a)
                best = polished[mine[index[mine] == 0][0]]
                for j in mine[index[mine] > 0]:
                    if rows[j, column] + gap >= best:
                        best = max(best, polished[j])
                    else:
                        skipped += 1
                top = polished[mine].max()
                lower += best < top - 1e-6 * max(abs(top), 1.0)
            print(f"  skip below best - {gap:g}: {skipped} of {extra} extra starts skipped, "
                  f"best optimum lower on {lower} axes")


if __name__ == "__main__":
    main()
