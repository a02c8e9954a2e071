"""Figure 6: how GP fits and ingest scale (time and peak memory).

Fits: the six-axis fit of the square snap-fit demo resampled to N = 50, 100,
200, 500, 1000 steps, each N in a fresh process (``_child.py fit``): median
wall time over a few fits, the tracemalloc peak of one fit and the process's
peak RSS before and after fitting.

Ingest: logs of 10 s, 1 min and 10 min with F/T at 1 kHz and pose at 100 Hz
(``logs_for_bench.py``), each read in a fresh process by ``mapcli``'s
``read_log`` and, side by side, by plain mcap_ros2 decoding
(``_child.py read`` / ``plain``), under ``/usr/bin/time -v``. Bounded memory
means RSS grows by the arrays only (~100 bytes per message: 6 or 7 float64
plus two int64 times, a few copies while sorting), not by decoded message
objects (several hundred bytes each).

    python benchmarks/bench_scaling.py [--sizes 50 100 200 500 1000] [--seconds 10 60 600]
    python benchmarks/bench_scaling.py --sizes 500 --seconds     # one fit size, no ingest
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from _common import REPO, TIME_V, met, print_machine, row
from logs_for_bench import write_log

CHILD = str(Path(__file__).with_name("_child.py"))


def child(*args: str) -> tuple[dict, int]:
    """The child's JSON report and its peak RSS (KiB) from /usr/bin/time -v."""
    import subprocess

    proc = subprocess.run([TIME_V, "-v", sys.executable, CHILD, *args], capture_output=True,
                          text=True, cwd=REPO, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"{args} failed: {proc.stderr[-800:]}")
    rss = next(int(line.split(":")[1]) for line in proc.stderr.splitlines()
               if "Maximum resident set size" in line)
    return json.loads(proc.stdout.strip().splitlines()[-1]), rss


def fits(sizes: list[int]) -> list[str]:
    rows = []
    print(f"{'N':>5s} {'fit s':>8s} {'fits':>5s} {'tracemalloc MiB':>15s} "
          f"{'RSS before fit MiB':>18s} {'peak RSS MiB':>12s}")
    for n in sizes:
        repeats = 5 if n <= 200 else (2 if n <= 500 else 1)
        report, rss = child("fit", str(n), str(repeats))
        peak = report["tracemalloc_peak_kb"] / 1024
        before = report["rss_before_kb"] / 1024
        print(f"{n:5d} {report['wall_s']:8.3f} {repeats:5d} {peak:15.1f} {before:18.0f} "
              f"{rss / 1024:12.0f}")
        rows.append(row(f"6a. six-axis fit, N = {n}", "(scaling)",
                        f"{report['wall_s'] * 1e3:.0f} ms (median of {repeats}); fit's own peak "
                        f"{peak:.1f} MiB (tracemalloc), process peak RSS {rss / 1024:.0f} MiB "
                        f"({before:.0f} MiB before the fit)", "-",
                        f"`python benchmarks/bench_scaling.py --sizes {n} --seconds`"))
    return rows


def ingest(workdir: Path, seconds: list[int]) -> list[str]:
    rows = []
    base_rss = None
    print(f"{'log':>6s} {'messages':>9s} {'mapcli s':>9s} {'plain s':>8s} {'ratio':>6s} "
          f"{'mapcli RSS MiB':>14s} {'plain RSS MiB':>13s} {'mapcli B/msg':>12s}")
    for s in seconds:
        path = write_log(workdir, s)
        ours, ours_rss = child("read", str(path))
        theirs, theirs_rss = child("plain", str(path))
        messages = ours["messages"]  # wrench plus pose
        if base_rss is None:
            base_rss, base_messages = ours_rss, messages
        per_msg = ((ours_rss - base_rss) * 1024 / (messages - base_messages)
                   if messages > base_messages else float("nan"))
        ratio = ours["wall_s"] / theirs["wall_s"]
        label = f"{s} s" if s < 60 else f"{s // 60} min"
        print(f"{label:>6s} {int(messages):9d} {ours['wall_s']:9.2f} {theirs['wall_s']:8.2f} "
              f"{ratio:6.2f} {ours_rss / 1024:14.0f} {theirs_rss / 1024:13.0f} "
              f"{per_msg:12.0f}")
        rows.append(row(f"6b. ingest (read_log) of a {label} log, 1 kHz F/T + 100 Hz pose",
                        "memory bounded (streamed)",
                        f"{ours['wall_s']:.2f} s vs plain decode {theirs['wall_s']:.2f} s "
                        f"({ratio:.2f}x); peak RSS {ours_rss / 1024:.0f} MiB vs "
                        f"{theirs_rss / 1024:.0f} MiB" + (
                            f"; +{per_msg:.0f} B per extra message" if per_msg == per_msg
                            else ""),
                        met(per_msg != per_msg or per_msg < 300),
                        f"`python benchmarks/bench_scaling.py --sizes --seconds {s}`"))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="*", default=[50, 100, 200, 500, 1000])
    parser.add_argument("--seconds", type=int, nargs="*", default=[10, 60, 600])
    parser.add_argument("--workdir", type=Path, default=Path("/tmp/mapcli-bench"))
    args = parser.parse_args()
    print_machine("Figure 6: scaling of GP fits and ingest")
    rows = fits(args.sizes) if args.sizes else []
    print()
    rows += ingest(args.workdir, args.seconds) if args.seconds else []
    print()
    print(row("figure", "target", "measured", "met", "command"))
    print("\n".join(rows))


if __name__ == "__main__":
    main()
