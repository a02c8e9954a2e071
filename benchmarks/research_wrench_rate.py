"""How much a station's wrench rate moves on its own: the figures behind
:data:`mapcli.decision.RATE_TOLERANCE`.

For every log under each ROOT, the wrench rate :func:`mapcli.runs.wrench_rate` gives in
the run's window (the overlap of the wrench and pose streams, as ``ingest`` takes it),
with header stamps (the default time base of these logs) and with ``--time-base log``
(the recorder's receive times, jittered); beside it one over the median sample period.

    python benchmarks/research_wrench_rate.py sample_logs /work/tune_seed1 /work/hiro_mcap

Prints, per ROOT and time base, the logs and the smallest and largest rate of each
estimate. Not a runtime part of mapcli.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from mapcli.logs import read_log
from mapcli.runs import wrench_rate


def window_times(path: Path, time_base: str | None) -> np.ndarray:
    streams = read_log(path, time_base=time_base)
    wrench, pose = streams.wrench.t_ns, streams.pose.t_ns
    start, end = max(int(wrench[0]), int(pose[0])), min(int(wrench[-1]), int(pose[-1]))
    return np.asarray(wrench[(wrench >= start) & (wrench <= end)], dtype=np.int64)


def main(roots: list[str]) -> None:
    for root in roots:
        logs = sorted(Path(root).rglob("*.mcap"))
        for base in (None, "log"):
            mean, median = [], []
            for log in logs:
                t = window_times(log, base)
                periods = np.diff(t)
                mean.append(wrench_rate(t))
                median.append(1e9 / float(np.median(periods[periods > 0])))
            print(f"{root} ({len(logs)} logs, time base {base or 'auto'}): "
                  f"wrench_rate {min(mean):.2f}-{max(mean):.2f} Hz, "
                  f"1/median period {min(median):.2f}-{max(median):.2f} Hz")


if __name__ == "__main__":
    main(sys.argv[1:] or ["sample_logs"])
