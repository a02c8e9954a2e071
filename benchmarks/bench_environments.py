"""Same-run ratio of ``mapcli assess`` latency between two Python environments.

For a dependency's version (the typer pin of issue 15): the same checkout, two
interpreters with different packages installed, e.g.::

    python -m venv /tmp/env-b && /tmp/env-b/bin/pip install -e . "typer==0.29.5"
    python benchmarks/bench_environments.py .venv/bin/python /tmp/env-b/bin/python

Each round runs ``python -m mapcli assess -m sample_logs/model
sample_logs/screwing/dataset1/rep_01.mcap`` once per environment, alternately, each a
fresh process with its bytecode compiled once into its own ``PYTHONPYCACHEPREFIX``
(what ``pip install`` gives a station); the first round warms and is dropped. Prints
each side's median wall time and the median of the per-round ratios (B / A). A ratio
near 1.00 is a tie on this noisy 2-core VM.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
COMMAND = ["-m", "mapcli", "assess", "-m", "sample_logs/model",
           "sample_logs/screwing/dataset1/rep_01.mcap"]


def version_of(python: str, package: str) -> str:
    out = subprocess.run([python, "-c", f"import importlib.metadata as m; "
                          f"print(m.version({package!r}))"],
                         capture_output=True, text=True, check=False)
    return out.stdout.strip() or "not installed"


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("python_a", help="interpreter of environment A")
    parser.add_argument("python_b", help="interpreter of environment B")
    parser.add_argument("--rounds", type=int, default=21)
    parser.add_argument("--package", default="typer", help="whose versions to print")
    args = parser.parse_args(argv)
    sides = {"A": args.python_a, "B": args.python_b}
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    caches = {side: tempfile.mkdtemp(prefix=f"bench-env-{side}-") for side in sides}
    times: dict[str, list[float]] = {side: [] for side in sides}
    for round_ in range(args.rounds + 1):
        for side, python in sides.items():
            started = time.perf_counter()
            subprocess.run([python, *COMMAND], cwd=REPO, capture_output=True, check=True,
                           env={**env, "PYTHONPYCACHEPREFIX": caches[side]})
            if round_:
                times[side].append(time.perf_counter() - started)
    for side, python in sides.items():
        print(f"{side}: {python} ({args.package} {version_of(python, args.package)}): "
              f"median {statistics.median(times[side]):.3f} s over {args.rounds} fresh runs")
    ratios = [b / a for a, b in zip(times["A"], times["B"], strict=True)]
    quartiles = statistics.quantiles(ratios, n=4)
    print(f"B / A: {statistics.median(ratios):.2f} "
          f"(quartiles {quartiles[0]:.2f}-{quartiles[2]:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
