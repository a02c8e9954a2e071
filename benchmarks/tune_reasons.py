"""Choose the reasons' rules on the tuning logs (not a benchmark): the span reasons'
threshold z and min_steps, and the transient reasons' margin.

    python benchmarks/tune_reasons.py /work/tune_seed1   # made by `mapcli simulate --seed 1`
    python benchmarks/tune_reasons.py /work/tune_seed1 --success-band
    python benchmarks/tune_reasons.py /work/tune_seed1 --transients

For every dataset folder (demo.mcap + labels.csv) the demo's GPs are fitted as
``fit-demo`` does, every labelled run is ingested and aligned to it as ``assess``
does, and its band comes from :func:`mapcli.reasons.judging_band`: the demo's alone, or
with ``--success-band`` the demo's with the band of the dataset's training successes
(:mod:`mapcli.band`), the run judged held out of it (a success is judged against the
band of the other successes, a failure against the band of all). Prints, per
(z, min_steps) at the default floor and then per floor share at z = 3, the share of
successes and of failures with at least one reason, and how well the largest
``|z|`` of a run ranks failures above successes (AUC).

``--transients`` (implies ``--success-band``): each run's rises and drops against the
range of its dataset's training successes (:func:`mapcli.reasons.transient_range`;
again a success held out of it), per margin (:data:`~mapcli.reasons.TRANSIENT_MARGIN`,
times the range's log width) and per fixed factor beyond the range: the share of
successes and failures with a transient reason, and the failures left with no reason
at all, with the span reasons (at their defaults) alone and with both; then at the
default margin, the successes with a transient reason when the range is of only a
few successes (a seeded draw of them, five times).
Never run on the sample logs: they are the held-out data.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mapcli.band import fit_band, residuals
from mapcli.ingest import IngestSettings, ingest
from mapcli.labels import SUCCESS, read_labels
from mapcli.model.axes import axis_columns, live_axes
from mapcli.model.gp import WrenchModel
from mapcli.model.kernel import InputScaling
from mapcli.reasons import (
    REASON_FLOOR_SHARE,
    TRANSIENT_MARGIN,
    TRANSIENT_MIN_FACTOR,
    TRANSIENT_MIN_GOOD,
    Band,
    find_reasons,
    find_transient_reasons,
    judging_band,
    transient_range,
)


@dataclass(frozen=True)
class Judged:
    """One labelled run as ``assess`` would judge it.

    Attributes:
        dataset: its dataset folder; ``index``: its row in that dataset's labels.
        transients: ndarray of shape (2, n_axes), its rises and drops on the live axes.
    """

    dataset: str
    index: int
    success: bool
    band: Band
    wrench: np.ndarray  # (N, n_axes) on the band's axes
    span: np.ndarray    # (n_axes,) the demo's range per axis
    transients: np.ndarray

    def __iter__(self):  # type: ignore[no-untyped-def]  # (success, band, wrench, span)
        return iter((self.success, self.band, self.wrench, self.span))


def collect(root: Path, success_band: bool = False) -> list[Judged]:
    """Every labelled run of every dataset, judged held out (see the module notes)."""
    out: list[Judged] = []
    for labels in sorted(root.glob("*/*/labels.csv")):
        folder = labels.parent
        settings = IngestSettings()
        demo = ingest(folder / "demo.mcap", settings)
        live = live_axes(demo.wrench)
        model = WrenchModel.fit(demo.t, demo.position, demo.orientation, demo.wrench,
                                InputScaling.from_demo(demo.t, demo.position), axes=live)
        examples = read_labels(labels)
        runs = [ingest(example.path, settings, align_to=demo) for example in examples]
        good = np.array([example.label == SUCCESS for example in examples])
        r = np.stack([residuals(model, run)[0] for run in runs]) if success_band else None
        for i, run in enumerate(runs):
            learned = None
            if r is not None:
                pool = good.copy()
                pool[i] = False  # the run judged is never in its own band
                learned = fit_band(r[pool])
            band = judging_band(model, run.t, run.position, run.orientation, learned)
            columns = list(axis_columns(live))
            wrench = np.asarray(run.wrench)[:, columns]
            out.append(Judged(str(folder), i, bool(good[i]), band, wrench,
                              np.ptp(model.wrench, axis=0),
                              np.asarray(run.transients)[:, columns]))
        print(f"{folder}: {len(out)} runs so far", file=sys.stderr)
    return out


def rates(runs: list[Judged], z: float, min_steps: int,
          share: float | None = None) -> tuple[float, float]:
    """(share of successes, share of failures) with at least one reason."""
    success = np.array([s for s, *_ in runs])
    has = np.array([bool(find_reasons(b if share is None else replace(b, floor=share * span),
                                      w, z=z, min_steps=min_steps))
                    for _, b, w, span in runs])
    return float(has[success].mean()), float(has[~success].mean())


def transient_flags(runs: list[Judged], margin: float, min_factor: float = 1.0,
                    n_good: int | None = None, seed: int = 0,
                    min_good: int | None = 1) -> np.ndarray:
    """(n_runs,) bool: the run has a transient reason against the range of its dataset's
    other successes (``n_good`` of them drawn at random when given; ``min_good`` None:
    mapcli's :data:`~mapcli.reasons.TRANSIENT_MIN_GOOD`)."""
    rng = np.random.default_rng(seed)
    flags = []
    for run in runs:
        pool = [r.transients for r in runs if r.dataset == run.dataset and r.success
                and r.index != run.index]
        if n_good is not None:
            pool = [pool[i] for i in rng.choice(len(pool), min(n_good, len(pool)),
                                                replace=False)]
        good = transient_range(np.stack(pool), run.band.axes)
        least = {} if min_good is None else {"min_good": min_good}
        flags.append(bool(find_transient_reasons(good, run.transients, margin=margin,
                                                 min_factor=min_factor, **least)))
    return np.array(flags)


def transients_table(runs: list[Judged]) -> None:
    success = np.array([r.success for r in runs])
    spans = np.array([bool(find_reasons(r.band, r.wrench)) for r in runs])
    print(f"span reasons alone: successes {spans[success].mean():.1%}, failures "
          f"{spans[~success].mean():.1%}, failures with none {(~spans[~success]).sum()} "
          f"of {(~success).sum()}")
    print("| rule | successes with a transient reason | failures with one | "
          "failures with no reason (spans + transients) | successes with any reason |")
    print("|---|---|---|---|---|")
    rules = [(f"margin {m:g} x log width", m, 1.0) for m in (0.5, 0.75, 1.0, 1.25, 1.5, 2.0)]
    rules += [(f"margin 1 x log width, at least x{f:g}", 1.0, f) for f in (1.1, 1.25, 1.5)]
    rules += [(f"fixed factor x{f:g}", 0.0, f) for f in (1.25, 1.5, 2.0, 3.0)]
    for name, margin, factor in rules:
        flags = transient_flags(runs, margin, factor)
        either = flags | spans
        print(f"| {name} | {flags[success].mean():.1%} | {flags[~success].mean():.1%} | "
              f"{(~either[~success]).sum()} | {either[success].mean():.1%} |")
    flags = transient_flags(runs, TRANSIENT_MARGIN, TRANSIENT_MIN_FACTOR, min_good=None)
    either = flags | spans
    print(f"| mapcli's defaults (and no transient reason from fewer than {TRANSIENT_MIN_GOOD} "
          f"successes) | {flags[success].mean():.1%} | {flags[~success].mean():.1%} | "
          f"{(~either[~success]).sum()} | {either[success].mean():.1%} |")
    print(f"| successes in the range | successes with a transient reason "
          f"(margin {TRANSIENT_MARGIN:g}, at least x{TRANSIENT_MIN_FACTOR:g}; "
          f"mean of 5 draws) |")
    print("|---|---|")
    for n_good in (3, 5, 6, 7, 8, 9):
        shares = [transient_flags(runs, TRANSIENT_MARGIN, TRANSIENT_MIN_FACTOR, n_good,
                                  seed)[success].mean() for seed in range(5)]
        print(f"| {n_good} | {np.mean(shares):.1%} |")


def main(root: str, success_band: bool = False, transients: bool = False) -> None:
    runs = collect(Path(root), success_band or transients)
    if transients:
        transients_table(runs)
        return
    success = np.array([s for s, *_ in runs])
    print(f"{len(runs)} runs: {success.sum()} successes, {(~success).sum()} failures")
    peak = np.array([np.abs(b.z(w)).max() for _, b, w, _ in runs])
    above = peak[~success][:, None] > peak[success][None, :]
    ties = peak[~success][:, None] == peak[success][None, :]
    print(f"AUC of the largest |z| (failures above successes): "
          f"{float(np.mean(above + 0.5 * ties)):.2f}")
    print(f"| z | min_steps | successes with a reason | failures with a reason |  "
          f"(floor {REASON_FLOOR_SHARE:.0%} of the demo's range)")
    print("|---|---|---|---|")
    for z in (2.0, 3.0, 4.0, 6.0, 8.0):
        for min_steps in (1, 3, 5, 10, 20):
            s, f = rates(runs, z, min_steps)
            print(f"| {z:g} | {min_steps} | {s:.0%} | {f:.0%} |")
    print("| floor share | min_steps | successes with a reason | failures with a reason |  (z 3)")
    print("|---|---|---|---|")
    for share in (0.1, 0.3, 0.5, 0.75, 1.0):
        for min_steps in (3, 5, 20):
            s, f = rates(runs, 3.0, min_steps, share)
            print(f"| {share:g} | {min_steps} | {s:.0%} | {f:.0%} |")


if __name__ == "__main__":
    main(sys.argv[1], "--success-band" in sys.argv[2:], "--transients" in sys.argv[2:])
