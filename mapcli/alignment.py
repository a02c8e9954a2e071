"""Dynamic Time Warping of a run onto a reference run's time steps.

The seed assumes a demonstration and a reproduction have the same N time
steps, "fulfilled by applying ... Dynamic Time Warping". mapcli aligns on the
goal-relative **position** only (metres, the same units in both runs), with the
classic symmetric step pattern (match, insertion, deletion; each step costs
the Euclidean distance of the two samples), no window constraint, and
endpoints anchored (both series start and end together).

After alignment the run is expressed on the reference's N steps: every value
of the run (position, orientation, wrench) that the path matches to reference
step i is averaged into step i (quaternions after hemisphere alignment, then
renormalised), and the step's time is the reference's: the seed's "same
duration with N time steps". The run's own duration stays in its metadata.

Why our own DTW: the cost matrix for N ~ 100-200 is tiny, the recurrence is
twenty lines of numpy-fed Python, and owning it avoids a compiled dependency
(dtaidistance, tslearn) for a function whose invariants we test directly
(monotone, continuous path; zero cost for identical series).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mapcli import geometry
from mapcli.runs import Run, with_meta


@dataclass(frozen=True)
class Warp:
    """A DTW alignment.

    Attributes:
        path: (L, 2) int index pairs (i into the reference, j into the query),
            starting at (0, 0), ending at (n-1, m-1), each step advancing i, j or both by one.
        cost: total accumulated distance along the path.
    """

    path: np.ndarray
    cost: float

    @property
    def mean_cost(self) -> float:
        """Cost per path step (metres for position alignment)."""
        return self.cost / len(self.path)


def dtw(reference: np.ndarray, query: np.ndarray) -> Warp:
    """Align two series with DTW.

    Args:
        reference: (n, d) series.
        query: (m, d) series.

    Returns:
        The optimal :class:`Warp`; ties prefer the diagonal step.
    """
    ref = np.asarray(reference, dtype=float).reshape(len(reference), -1)
    qry = np.asarray(query, dtype=float).reshape(len(query), -1)
    n, m = len(ref), len(qry)
    if n == 0 or m == 0:
        raise ValueError("dtw needs two non-empty series")
    dist = np.sqrt(((ref[:, None, :] - qry[None, :, :]) ** 2).sum(axis=-1))
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    dist_rows = dist.tolist()
    acc_rows = acc.tolist()
    for i in range(1, n + 1):
        prev, row, drow = acc_rows[i - 1], acc_rows[i], dist_rows[i - 1]
        left = row[0]
        for j in range(1, m + 1):
            best = prev[j - 1]
            if prev[j] < best:
                best = prev[j]
            if left < best:
                best = left
            left = drow[j - 1] + best
            row[j] = left
    acc = np.array(acc_rows)
    # Backtrack from (n, m) to (1, 1).
    i, j = n, m
    steps = [(n - 1, m - 1)]
    while i > 1 or j > 1:
        candidates = ((acc[i - 1, j - 1], i - 1, j - 1), (acc[i - 1, j], i - 1, j),
                      (acc[i, j - 1], i, j - 1))
        _, i, j = min(candidates, key=lambda c: c[0])
        steps.append((i - 1, j - 1))
    path = np.array(steps[::-1], dtype=np.int64)
    return Warp(path=path, cost=float(acc[n, m]))


def align_run(run: Run, reference: Run) -> Run:
    """Express ``run`` on ``reference``'s time steps via DTW on goal-relative position.

    Returns:
        A run with ``reference.n_steps`` steps and ``meta["alignment"]`` recording the
        reference's source, the DTW cost and the run's own duration.
    """
    warp = dtw(reference.position, run.position)
    n = reference.n_steps
    ref_idx, run_idx = warp.path[:, 0], warp.path[:, 1]
    counts = np.bincount(ref_idx, minlength=n).astype(float)

    def step_means(values: np.ndarray) -> np.ndarray:
        sums = np.zeros((n, values.shape[1]))
        np.add.at(sums, ref_idx, values[run_idx])
        return sums / counts[:, None]

    quats = geometry.align_hemispheres(run.orientation)
    orientation = geometry.canonical(geometry.normalize(step_means(quats)))
    aligned = Run(
        t=reference.t.copy(),
        position=step_means(run.position),
        orientation=orientation,
        wrench=step_means(run.wrench),
        meta=run.meta,
    )
    return with_meta(
        aligned,
        alignment={
            "reference": dict(reference.meta.get("source", {})),
            "channels": ["position"],
            "step_pattern": "symmetric1",
            "dtw_cost_m": warp.cost,
            "dtw_mean_cost_m": warp.mean_cost,
            "path_length": len(warp.path),
            "own_duration_s": float(run.t[-1] - run.t[0]) + float(run.t[1] - run.t[0]),
            "own_steps": run.n_steps,
        },
    )
