"""Choose the reasons' threshold z and min_steps on the tuning logs (not a benchmark).

    python benchmarks/tune_reasons.py /work/tune_seed1   # made by `mapcli simulate --seed 1`
    python benchmarks/tune_reasons.py /work/tune_seed1 --success-band

For every dataset folder (demo.mcap + labels.csv) the demo's GPs are fitted as
``fit-demo`` does, every labelled run is ingested and aligned to it as ``assess``
does, and its band comes from :func:`mapcli.reasons.judging_band`: the demo's alone, or
with ``--success-band`` the demo's with the band of the dataset's training successes
(:mod:`mapcli.band`), the run judged held out of it (a success is judged against the
band of the other successes, a failure against the band of all). Prints, per
(z, min_steps) at the default floor and then per floor share at z = 3, the share of
successes and of failures with at least one reason, and how well the largest
``|z|`` of a run ranks failures above successes (AUC).
Never run on the sample logs: they are the held-out data.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from mapcli.band import fit_band, residuals
from mapcli.ingest import IngestSettings, ingest
from mapcli.labels import SUCCESS, read_labels
from mapcli.model.axes import axis_columns, live_axes
from mapcli.model.gp import WrenchModel
from mapcli.model.kernel import InputScaling
from mapcli.reasons import REASON_FLOOR_SHARE, Band, find_reasons, judging_band


def collect(root: Path, success_band: bool = False
            ) -> list[tuple[bool, Band, np.ndarray, np.ndarray]]:
    """(success, band, run wrench (N, n_axes), demo's range per axis (n_axes,)) per run."""
    out: list[tuple[bool, Band, np.ndarray, np.ndarray]] = []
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
            wrench = np.asarray(run.wrench)[:, list(axis_columns(live))]
            out.append((bool(good[i]), band, wrench, np.ptp(model.wrench, axis=0)))
        print(f"{folder}: {len(out)} runs so far", file=sys.stderr)
    return out


def rates(runs: list[tuple[bool, Band, np.ndarray, np.ndarray]], z: float, min_steps: int,
          share: float | None = None) -> tuple[float, float]:
    """(share of successes, share of failures) with at least one reason."""
    success = np.array([s for s, *_ in runs])
    has = np.array([bool(find_reasons(b if share is None else replace(b, floor=share * span),
                                      w, z=z, min_steps=min_steps))
                    for _, b, w, span in runs])
    return float(has[success].mean()), float(has[~success].mean())


def main(root: str, success_band: bool = False) -> None:
    runs = collect(Path(root), success_band)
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
    main(sys.argv[1], "--success-band" in sys.argv[2:])
