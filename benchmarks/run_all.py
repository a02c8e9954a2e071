"""Run every benchmark in turn and keep each one's output (what docs/performance.md quotes).

    python benchmarks/run_all.py [OUT_DIR]      # default benchmarks/results (git-ignored)

The scripts run one after another, never in parallel: each measures
side by side within itself, and two at once would only add noise.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCRIPTS = [
    ("bench_fit.py", []),
    ("bench_fit.py", ["--restarts", "5", "--per-dataset", "1"]),
    ("bench_jobs.py", []),
    ("bench_assess.py", []),
    ("bench_ingest.py", ["--check"]),
    ("bench_scaling.py", []),
]


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "results"
    out.mkdir(parents=True, exist_ok=True)
    for script, args in SCRIPTS:
        name = "_".join([Path(script).stem, *[a.lstrip("-") for a in args]])
        started = time.perf_counter()
        with open(out / f"{name}.txt", "w") as f:
            code = subprocess.call([sys.executable, str(HERE / script), *args], stdout=f,
                                   stderr=subprocess.STDOUT, cwd=HERE)
        print(f"{name}: exit {code}, {time.perf_counter() - started:.0f} s -> {out / name}.txt",
              flush=True)


if __name__ == "__main__":
    main()
