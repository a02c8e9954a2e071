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
a short loop over anti-diagonals, and owning it avoids a compiled dependency
(dtaidistance, tslearn) for a function whose invariants we test directly
(monotone, continuous path; zero cost for identical series).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mapcli import geometry
from mapcli.runs import Alignment, Run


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
    # summed a coordinate at a time, in order: for d < 8 the same bits as numpy's sum of
    # the (n, m, d) squares over their last axis, at a fifth of the time
    dist = np.zeros((n, m))
    for c in range(ref.shape[1]):
        diff = ref[:, c, None] - qry[None, :, c]
        dist += diff * diff
    np.sqrt(dist, out=dist)
    acc = _accumulated(dist)
    # Backtrack from (n, m) to (1, 1); ties prefer the diagonal, then the reference step.
    rows = acc.tolist()
    i, j = n, m
    steps = [(n - 1, m - 1)]
    while i > 1 or j > 1:
        candidates = ((rows[i - 1][j - 1], i - 1, j - 1), (rows[i - 1][j], i - 1, j),
                      (rows[i][j - 1], i, j - 1))
        _, i, j = min(candidates, key=lambda c: c[0])
        steps.append((i - 1, j - 1))
    path = np.array(steps[::-1], dtype=np.int64)
    return Warp(path=path, cost=float(acc[n, m]))


def _accumulated(dist: np.ndarray) -> np.ndarray:
    """The accumulated-cost matrix of DTW, computed one anti-diagonal at a time.

    ``acc[i, j] = dist[i-1, j-1] + min(acc[i-1, j-1], acc[i-1, j], acc[i, j-1])``
    with ``acc[0, 0] = 0`` and ``inf`` elsewhere on the borders. The cells of an
    anti-diagonal ``i + j = k`` depend only on the two before it, so each is one
    vectorised step. They are stored skewed, ``skew[k, i] = acc[i, k - i]``,
    which makes every step three ufuncs on slices; each cell is still one exact
    ``min`` and one addition, so the result is bit-identical to the plain
    row-by-row recurrence.

    Args:
        dist: ndarray of shape (n, m), local distances.

    Returns:
        ndarray of shape (n + 1, m + 1), a read-only view.
    """
    n, m = dist.shape
    diagonals = n + m + 1
    # local[k, i] = dist[i - 1, k - i - 1], inf outside: a skewed view of a padded copy
    # whose row i holds dist[i - 1] from column n + 1 on (column c = k - i + n).
    width = 2 * n + m + 1
    padded = np.full((n + 1, width), np.inf)
    padded[1:, n + 1:n + 1 + m] = dist
    local = np.lib.stride_tricks.as_strided(
        padded.ravel()[n:], shape=(diagonals, n + 1),
        strides=(padded.itemsize, padded.itemsize * (width - 1)), writeable=False)
    skew = np.full((diagonals, n + 1), np.inf)
    skew[0, 0] = 0.0
    best = np.empty(n)
    for k in range(2, diagonals):
        np.minimum(skew[k - 2, :n], skew[k - 1, :n], out=best)    # (i-1, j-1) and (i-1, j)
        np.minimum(best, skew[k - 1, 1:], out=best)               # (i, j-1)
        np.add(local[k, 1:], best, out=skew[k, 1:])
    # acc[i, j] = skew[i + j, i]
    return np.lib.stride_tricks.as_strided(
        skew, shape=(n + 1, m + 1), strides=(skew.itemsize * (n + 2), skew.itemsize * (n + 1)),
        writeable=False)


def align_run(run: Run, reference: Run) -> Run:
    """Express ``run`` on ``reference``'s time steps via DTW on goal-relative position.

    Returns:
        A run with ``reference.n_steps`` steps and ``meta.alignment`` recording the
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
        transients=run.transients,  # of the log as recorded: alignment does not touch them
    )
    return replace(aligned, meta=replace(run.meta, alignment=Alignment(
        reference=reference.meta.source, channels=("position",), step_pattern="symmetric1",
        dtw_cost_m=warp.cost, dtw_mean_cost_m=warp.mean_cost, path_length=len(warp.path),
        own_duration_s=float(run.t[-1] - run.t[0]) + float(run.t[1] - run.t[0]),
        own_steps=run.n_steps)))
