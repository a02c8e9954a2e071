"""A long fuzz campaign: the mutations of ``tests/test_fuzz.py``, many more of them.

    python tests/fuzz_campaign.py --cases 10000 --seed 0

Builds its own inputs in a temporary folder (the fuzz bases of ``test_fuzz.py``:
ROS 2 with and without chunk CRCs, ROS 1, JSON, rosbags, the shipped sample log
when present; a toy model trained on a small snap-fit dataset), then for each
case mutates one base with 1-3 ops (``random_ops``: bit flips, overwritten
bytes, truncation, splices from the log itself or another, whole records
dropped, duplicated or swapped) and runs it through ``run_case``: inspect,
ingest and assess (with ``--recover`` when the strict read reports a damaged
log). Each case is one of

* ``ok``: a verdict;
* ``recovered``: a damaged log, assessed from what could be read;
* ``error``: a clean one-line :class:`~mapcli.errors.MapcliError`;
* ``crash``: anything else, including a CRC-protected log read silently wrong
  and a case running longer than ``--timeout`` seconds: a bug.

Case ``i`` of seed ``s`` draws from ``numpy.random.default_rng([s, i])``, so any
case can be rerun alone (``--first i --cases 1``). A crashing input is saved to
``--crash-dir`` (default ``fuzz-crashes/``) with a ``.txt`` holding the base,
the ops and the traceback. The summary lists the outcome counts and every
distinct error message (file and numbers blanked) with its count; ``--json``
also writes it as JSON. Exit code 1 if any case crashed.
"""

from __future__ import annotations

import argparse
import collections
import json
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402
from helpers.toy import write_dataset  # noqa: E402
from test_fuzz import mutate, random_ops, run_case, write_bases  # noqa: E402

OUTCOMES = ("ok", "recovered", "error", "crash")


class CaseTimeout(Exception):
    """A case ran longer than the campaign's per-case limit."""


def _alarm(signum: int, frame: Any) -> None:
    raise CaseTimeout()


def build_assessor(folder: Path) -> Any:
    """A toy model trained like ``conftest.toy_model``, loaded for assessment."""
    from mapcli.ingest import IngestSettings
    from mapcli.labels import read_labels
    from mapcli.station import fit_demo, load_assessor, train

    dataset = write_dataset(folder / "dataset1")
    model = folder / "model"
    fit_demo(model, dataset / "demo.mcap", settings=IngestSettings(samples=40), jobs=1)
    train(model, read_labels(dataset / "labels.csv"), kind="predictive", jobs=1)
    return load_assessor(model)


def describe(ops: list[tuple[Any, ...]]) -> str:
    return "\n".join(repr(op) for op in ops)


def campaign(args: argparse.Namespace) -> dict[str, Any]:
    counts: collections.Counter[str] = collections.Counter()
    per_base: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    messages: dict[str, collections.Counter[str]] = {"error": collections.Counter(),
                                                     "recovered": collections.Counter()}
    crashes: list[dict[str, Any]] = []
    crash_dir = Path(args.crash_dir)
    signal.signal(signal.SIGALRM, _alarm)
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="mapcli-fuzz-") as scratch:
        root = Path(scratch)
        bases = write_bases(root / "bases")
        assessor = build_assessor(root / "toy")
        setup_s = time.perf_counter() - started
        path = root / "case.mcap"
        for i in range(args.first, args.first + args.cases):
            rng = np.random.default_rng([args.seed, i])
            which = int(rng.integers(0, 64))
            base, donor = bases[which % len(bases)], bases[(which + 1) % len(bases)]
            ops = random_ops(rng)
            data = mutate(base.data, ops, donor.data)
            path.write_bytes(data)
            signal.setitimer(signal.ITIMER_REAL, args.timeout)
            try:
                outcome, detail = run_case(path, base, assessor)
            except BaseException as exc:  # noqa: BLE001 - a crash is what we look for
                if isinstance(exc, KeyboardInterrupt):
                    raise
                outcome = "crash"
                detail = ("timeout" if isinstance(exc, CaseTimeout)
                          else f"{type(exc).__name__}: {exc}".splitlines()[0][:300])
                crash_dir.mkdir(parents=True, exist_ok=True)
                saved = crash_dir / f"seed{args.seed}-case{i:06d}-{base.name}.mcap"
                saved.write_bytes(data)
                saved.with_suffix(".txt").write_text(
                    f"seed {args.seed} case {i} base {base.name} donor {donor.name}\n"
                    f"rerun: python tests/fuzz_campaign.py --seed {args.seed} --first {i} "
                    f"--cases 1\nops:\n{describe(ops)}\n\n{traceback.format_exc()}")
                crashes.append({"case": i, "base": base.name, "detail": detail,
                                "saved": str(saved)})
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
            counts[outcome] += 1
            per_base[base.name][outcome] += 1
            if outcome in messages:
                messages[outcome][detail] += 1
            if args.progress and (i - args.first + 1) % args.progress == 0:
                done = i - args.first + 1
                print(f"{done}/{args.cases} cases, {dict(counts)}, "
                      f"{(time.perf_counter() - started):.0f} s", file=sys.stderr, flush=True)
    elapsed = time.perf_counter() - started
    return {
        "seed": args.seed,
        "first": args.first,
        "cases": args.cases,
        "outcomes": {name: counts[name] for name in OUTCOMES},
        "per_base": {name: {o: c[o] for o in OUTCOMES} for name, c in sorted(per_base.items())},
        "distinct_errors": len(messages["error"]),
        "errors": messages["error"].most_common(),
        "distinct_recovered": len(messages["recovered"]),
        "recovered": messages["recovered"].most_common(),
        "crashes": crashes,
        "setup_s": round(setup_s, 1),
        "elapsed_s": round(elapsed, 1),
        "ms_per_case": round(1000 * (elapsed - setup_s) / max(args.cases, 1), 1),
    }


def print_summary(summary: dict[str, Any]) -> None:
    out = sys.stdout
    out.write(f"fuzz campaign: seed {summary['seed']}, cases {summary['first']}.."
              f"{summary['first'] + summary['cases'] - 1} ({summary['cases']}), "
              f"{summary['elapsed_s']} s ({summary['ms_per_case']} ms/case)\n")
    out.write("outcomes: " + ", ".join(f"{k} {v}" for k, v in summary["outcomes"].items())
              + "\n")
    out.write("per base:\n")
    for name, row in summary["per_base"].items():
        out.write(f"  {name:11s} " + ", ".join(f"{k} {v}" for k, v in row.items()) + "\n")
    out.write(f"distinct error messages: {summary['distinct_errors']}\n")
    for message, count in summary["errors"]:
        out.write(f"  {count:6d}  {message}\n")
    out.write(f"distinct damaged-log messages (then recovered): {summary['distinct_recovered']}\n")
    for message, count in summary["recovered"]:
        out.write(f"  {count:6d}  {message}\n")
    out.write(f"crashes: {len(summary['crashes'])}\n")
    for crash in summary["crashes"]:
        out.write(f"  case {crash['case']} ({crash['base']}): {crash['detail']} -> "
                  f"{crash['saved']}\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=1000, help="number of cases")
    parser.add_argument("--seed", type=int, default=0, help="campaign seed")
    parser.add_argument("--first", type=int, default=0, help="index of the first case")
    parser.add_argument("--timeout", type=float, default=60.0,
                        help="seconds one case may take before it counts as a crash")
    parser.add_argument("--crash-dir", default="fuzz-crashes",
                        help="folder for crashing inputs (created on the first crash)")
    parser.add_argument("--json", help="also write the summary to this JSON file")
    parser.add_argument("--progress", type=int, default=0,
                        help="print a progress line to stderr every N cases")
    args = parser.parse_args(argv)
    summary = campaign(args)
    print_summary(summary)
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
    return 1 if summary["crashes"] else 0


if __name__ == "__main__":
    sys.exit(main())
