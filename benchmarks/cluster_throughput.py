"""Throughput of ``mapcli assess --cluster`` with 1, 2 and 4 local Dask workers (not a test).

    python benchmarks/cluster_throughput.py [--logs N] [--workers 1,2,4] [--repeats R]

Starts a ``distributed.LocalCluster`` on 127.0.0.1 (worker processes, one thread
each) per worker count, assesses the first N reproductions of the shipped sample
datasets against ``sample_logs/model`` through the real CLI (``--cluster``, shared
path), once to warm the workers (imports) and then R timed runs, and prints one
Markdown row per setting: wall seconds (median) and logs per second. For comparison
it also times the local runs, ``--jobs 1`` and the default (forked workers, one per
core). Every cluster run's JSON lines must equal the local run's (bar elapsed_s).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _logs(count: int) -> list[str]:
    found = sorted((REPO / "sample_logs").glob("*/dataset*/rep_*.mcap"))
    return [str(p.relative_to(REPO)) for p in found[:count]]


def _assess(logs: list[str], *extra: str) -> tuple[float, list[dict]]:
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "mapcli", "assess", "-m", "sample_logs/model",
                           "--json", *extra, *logs], cwd=REPO, capture_output=True, text=True)
    wall = time.perf_counter() - started
    if done.returncode not in (0, 1):
        raise SystemExit(f"assess failed ({done.returncode}): {done.stderr.strip()}")
    records = [json.loads(line) for line in done.stdout.splitlines()]
    for record in records:
        record.pop("elapsed_s", None)
    return wall, records


def _cpu() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--logs", type=int, default=16)
    parser.add_argument("--workers", default="1,2,4")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    from distributed import LocalCluster

    logs = _logs(args.logs)
    print(f"{len(logs)} logs; nproc {os.cpu_count()}; {_cpu()}; load average before "
          f"{os.getloadavg()[0]:.2f}\n")
    print("| setting | wall s (median) | logs/s |\n| --- | ---: | ---: |")
    reference = None
    rows: list[tuple[str, list[str]]] = [("local --jobs 1", ["--jobs", "1"]),
                                          ("local (forked, all cores)", [])]
    for label, extra in rows:
        walls = []
        for _ in range(args.repeats):
            wall, records = _assess(logs, *extra)
            walls.append(wall)
            reference = reference or records
        median = statistics.median(walls)
        print(f"| {label} | {median:.1f} | {len(logs) / median:.2f} |", flush=True)
    for workers in (int(w) for w in args.workers.split(",")):
        with LocalCluster(n_workers=workers, processes=True, threads_per_worker=1,
                          host="127.0.0.1", dashboard_address=":0") as cluster:
            address = cluster.scheduler_address
            _assess(logs[:workers], "--cluster", address)  # warm: imports on each worker
            walls = []
            for _ in range(args.repeats):
                wall, records = _assess(logs, "--cluster", address)
                if records != reference:
                    raise SystemExit(f"--cluster with {workers} workers differs from local")
                walls.append(wall)
        median = statistics.median(walls)
        print(f"| --cluster, {workers} worker(s) | {median:.1f} | {len(logs) / median:.2f} |",
              flush=True)
    print(f"\nload average after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
