"""Figures 3 and 4: per-part latency of `mapcli assess` and batch throughput.

Figure 3: ``mapcli assess -m MODEL LOG`` on one sample log, each time in a
fresh process under ``/usr/bin/time -v``, interleaved with its floors
``python -c "import numpy"`` and ``python -c "<the imports assess truly
needs>"`` (numpy, threadpoolctl, mcap's reader, mcap_ros2's decoder, typer for the
command line; the model's joblib files are read without joblib), median wall and CPU
(user + sys) over ``--rounds``. Targets: issue 15's (median <= 0.6 s; one call over 60
logs >= 40 parts/s).

Two settings of Python's bytecode cache, both reported:

* ``installed``: the bytecode of mapcli is compiled once and reused (what
  ``pip install`` gives a station: it compiles the package on install).
  The runs use ``PYTHONPYCACHEPREFIX`` pointing to a fresh folder, warmed by
  one run first.
* ``as this VM runs it``: this VM sets ``PYTHONDONTWRITEBYTECODE=1`` and
  mapcli is an editable install, so each run compiles mapcli's own sources.

Then the import-time profile (``python -X importtime``) of one assess run and the time
typer takes to build the command line (figure 3c, in this process),
summarised by top-level package, and the check that scikit-learn and
matplotlib are not imported.

Figure 4: ``mapcli assess -m MODEL`` of ``--batch`` logs (default 60: the 60
reproductions of the model's task, three datasets) in one call, fresh process,
parts per second = logs / wall.

The model is ``--model``, else ``sample_logs/model``, else one fitted and
trained into /tmp from ``sample_logs/square_snap_fit/dataset1``; the single
log is ``rep_01.mcap`` of the dataset its demo came from.

    python benchmarks/bench_assess.py [--model DIR] [--rounds 15]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from _common import (
    REPO,
    TIME_V,
    ensure_model,
    median,
    met,
    model_dataset,
    print_machine,
    row,
    task_logs,
)

LATENCY_TARGET_S = 0.6
BATCH_TARGET = 40.0
NEEDED = "import numpy, threadpoolctl, mcap.reader, mcap_ros2.decoder, typer"
# Not needed to assess: heavy third-party packages (scipy included: the assess path's
# linear algebra is numpy's; pydantic, which typer 0.29 parses options through; joblib,
# whose model files mapcli.safe_joblib reads itself), and
# mapcli's modules that only train, report, evaluate or simulate use (matplotlib and
# scikit-learn live there).
HEAVY = ("scipy", "sklearn", "matplotlib", "PIL", "pandas", "torch", "IPython", "pydantic",
         "joblib", "mapcli.pictures", "mapcli.evaluation", "mapcli.baselines", "mapcli.sim")


def timed_run(argv: list[str], env: dict[str, str]) -> tuple[float, float, int, int]:
    """``(wall_s, cpu_s, max_rss_kb, exit_code)`` of one fresh process."""
    proc = subprocess.run([TIME_V, "-f", "%e %U %S %M", *argv], capture_output=True,
                          text=True, env=env, cwd=REPO, check=False)
    last = proc.stderr.strip().splitlines()[-1].split()
    if len(last) < 4 or not all(re.fullmatch(r"[0-9.]+", v) for v in last[:4]):
        raise SystemExit(f"no timing from {argv}: {proc.stderr[-500:]}")
    wall, user, sys_, rss = float(last[0]), float(last[1]), float(last[2]), int(last[3])
    return wall, user + sys_, rss, proc.returncode


def latency(model: Path, rounds: int) -> list[str]:
    log = model_dataset(model) / "rep_01.mcap"
    assess = [sys.executable, "-m", "mapcli", "assess", "-m", str(model), str(log)]
    mapcli_bin = Path(sys.executable).with_name("mapcli")
    if mapcli_bin.exists():
        assess = [str(mapcli_bin), "assess", "-m", str(model), str(log)]
    cache = tempfile.mkdtemp(prefix="mapcli-pycache-")
    installed = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    installed["PYTHONPYCACHEPREFIX"] = cache
    as_is = dict(os.environ)
    commands = {
        "mapcli assess (installed: bytecode cached)": (assess, installed),
        "mapcli assess (as this VM runs it)": (assess, as_is),
        'floor: python -c "import numpy"': ([sys.executable, "-c", "import numpy"], installed),
        "floor: the imports assess needs": ([sys.executable, "-c", NEEDED], installed),
    }
    for argv, env in commands.values():  # warm the caches (page cache, bytecode)
        timed_run(argv, env)
    results: dict[str, list[tuple[float, float, int, int]]] = defaultdict(list)
    for _ in range(rounds):
        for name, (argv, env) in commands.items():
            results[name].append(timed_run(argv, env))
    codes = {r[3] for r in results["mapcli assess (installed: bytecode cached)"]}
    if not codes <= {0, 1}:
        raise SystemExit(f"assess exited with {codes}")
    rows = []
    print(f"{'command':46s} {'median wall s':>13s} {'min':>6s} {'max':>6s} "
          f"{'median cpu s':>12s} {'max RSS MiB':>11s}")
    for name, values in results.items():
        walls = [v[0] for v in values]
        cpus = [v[1] for v in values]
        rss = max(v[2] for v in values) / 1024
        print(f"{name:46s} {median(walls):13.3f} {min(walls):6.2f} {max(walls):6.2f} "
              f"{median(cpus):12.3f} {rss:11.0f}")
        is_assess = name.startswith("mapcli")
        rows.append(row(
            f"3. {name}, {rounds} fresh runs", f"median <= {LATENCY_TARGET_S:.1f} s"
            if is_assess else "(floor)",
            f"median {median(walls):.2f} s wall (min {min(walls):.2f}, max {max(walls):.2f}), "
            f"{median(cpus):.2f} s CPU, {rss:.0f} MiB peak RSS",
            met(median(walls) <= LATENCY_TARGET_S) if is_assess else "-",
            "`python benchmarks/bench_assess.py`"))
    return rows + [import_profile(assess, installed)]


def import_profile(assess: list[str], env: dict[str, str]) -> str:
    argv = [sys.executable, "-X", "importtime", "-m", "mapcli", *assess[assess.index("assess"):]]
    proc = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=REPO, check=False)
    per_top: dict[str, int] = defaultdict(int)
    modules: list[tuple[str, int, int]] = []  # (name, self us, cumulative us)
    for line in proc.stderr.splitlines():
        m = re.match(r"import time:\s+(\d+) \|\s+(\d+) \|(\s*)(\S+)", line)
        if not m:
            continue
        self_us, cumulative_us, name = int(m.group(1)), int(m.group(2)), m.group(4)
        modules.append((name, self_us, cumulative_us))
        per_top[name.split(".")[0]] += self_us
    total = sum(per_top.values())
    print()
    print(f"import-time profile of one assess run (python -X importtime; {len(modules)} "
          f"modules, {total / 1e3:.0f} ms in all). Self time summed by top-level package:")
    for name, us in sorted(per_top.items(), key=lambda kv: -kv[1])[:14]:
        print(f"  {name:24s} {us / 1e3:7.1f} ms")
    print("top entries by cumulative time (a module's own time plus what it imports):")
    for name, _, cumulative in sorted(modules, key=lambda m: -m[2])[:20]:
        print(f"  {name:52s} {cumulative / 1e3:7.1f} ms")
    names = {name for name, _, _ in modules}
    heavy = sorted(h for h in HEAVY if any(n == h or n.startswith(h + ".") for n in names))
    print(f"heavy or train-only modules imported by assess: {', '.join(heavy) or 'none'} "
          f"(checked: {', '.join(HEAVY)})")
    top = ", ".join(f"{n} {us / 1e3:.0f} ms" for n, us in
                    sorted(per_top.items(), key=lambda kv: -kv[1])[:6])
    return row("3b. import-time profile of assess",
               "no scikit-learn, matplotlib or train-only module",
               f"{total / 1e3:.0f} ms of imports: {top}; heavy: {', '.join(heavy) or 'none'}",
               met(not heavy), "`python -X importtime -m mapcli assess -m MODEL LOG`")


def cli_build(rounds: int = 7) -> str:
    """Figure 3c: what typer spends building mapcli's command line, which every run pays
    (``typer.main.get_command`` reads each command's parameters from its annotations)."""
    import typer.main

    from mapcli.cli import app

    times = []
    for _ in range(rounds):
        started = time.perf_counter()
        typer.main.get_command(app)
        times.append(time.perf_counter() - started)
    print(f"typer builds the command line: median {median(times) * 1e3:.1f} ms "
          f"(min {min(times) * 1e3:.1f}) over {rounds}, in this process")
    return row("3c. typer builds the command line (every run pays it)", "(part of 3)",
               f"median {median(times) * 1e3:.1f} ms of {rounds}", "-",
               "`python benchmarks/bench_assess.py`")


def batch(model: Path, rounds: int, count: int) -> str:
    logs = task_logs(model, count)
    mapcli_bin = Path(sys.executable).with_name("mapcli")
    argv = ([str(mapcli_bin)] if mapcli_bin.exists() else [sys.executable, "-m", "mapcli"]) + [
        "assess", "-m", str(model), *map(str, logs)]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = tempfile.mkdtemp(prefix="mapcli-pycache-")
    timed_run(argv, env)
    walls, cpus = [], []
    for _ in range(rounds):
        wall, cpu, _, code = timed_run(argv, env)
        if code not in (0, 1):
            raise SystemExit(f"batch assess exited with {code}")
        walls.append(wall)
        cpus.append(cpu)
    rate = len(logs) / median(walls)
    print(f"batch: {len(logs)} logs ({len(set(logs))} distinct) in one call: median "
          f"{median(walls):.2f} s wall, {median(cpus):.2f} s CPU over {rounds} runs -> "
          f"{rate:.1f} parts/s")
    return row(f"4. `mapcli assess` of {len(logs)} logs in one call",
               f">= {BATCH_TARGET:g} parts/s",
               f"{rate:.1f} parts/s ({median(walls):.2f} s wall, {median(cpus):.2f} s CPU, "
               f"median of {rounds})", met(rate >= BATCH_TARGET),
               "`python benchmarks/bench_assess.py`")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=None,
                        help="trained model dir (default sample_logs/model, else built in /tmp)")
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--batch-rounds", type=int, default=3)
    parser.add_argument("--batch", type=int, default=60, help="logs in the batch call")
    args = parser.parse_args()
    print_machine("Figures 3 and 4: per-part latency and batch throughput of mapcli assess")
    model = ensure_model(args.model)
    print(f"model: {model}; logs from {model_dataset(model).parent.relative_to(REPO)}")
    rows = latency(model, args.rounds)
    rows.append(cli_build())
    print()
    rows.append(batch(model, args.batch_rounds, args.batch))
    print()
    print(row("figure", "target", "measured", "met", "command"))
    print("\n".join(rows))


if __name__ == "__main__":
    main()
