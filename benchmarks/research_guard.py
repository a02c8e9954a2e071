"""Research for issue 13: which runs the "unlike every training run" guard fails.

Runs ``mapcli evaluate`` in-process (its ``mapcli`` row, which applies the guard
as ``assess`` does) with three rules swapped into :mod:`mapcli.decision`:

* ``both`` (shipped, :func:`mapcli.decision.unlike_training`): flagged when on some
  axis the feature is beyond both classes' limits (``UNLIKE_Z`` sd, widened for a
  class of few runs by :func:`mapcli.decision.unlike_limit`);
* ``successes``: beyond ``UNLIKE_Z`` sd of the successes alone (the earlier rule);
* ``none``: no guard.

    python benchmarks/research_guard.py CACHE_DIR /work/tune_seed1/*/dataset*

Prints the pooled mapcli row per protocol and rule. Not a runtime part of mapcli.
"""

from __future__ import annotations

import json
import sys
from typing import Any

import numpy as np
from typer.testing import CliRunner

import mapcli.decision as decision
from mapcli.cli import app
from mapcli.labels import SUCCESS


def successes_only(naive_bayes: Any, features: np.ndarray, axes: Any, counts: Any) -> Any:
    row = naive_bayes.classes.index(SUCCESS)
    z = np.abs(np.asarray(features, dtype=float) - naive_bayes.theta[row]) / np.sqrt(
        naive_bayes.var[row])
    k = int(np.argmax(z))
    return decision.Unlike(str(axes[k]), float(z[k]), 0.0) if z[k] > decision.UNLIKE_Z else None


def main(argv: list[str]) -> int:
    cache, datasets = argv[0], argv[1:]
    rules = {"both": decision.unlike_training, "successes": successes_only,
             "none": lambda naive_bayes, features, axes, counts: None}
    for name, rule in rules.items():
        decision.unlike_training = rule  # type: ignore[assignment]
        result = CliRunner().invoke(app, ["evaluate", *datasets, "--json", "--features",
                                          "residual", "-q", "--cache", cache])
        for line in result.stdout.splitlines():
            record = json.loads(line)
            if record.get("record") == "summary" and record["method"] == "mapcli":
                p = record["pooled"]
                print(f"{name:9s} {record['protocol']:6s} accuracy {100 * p['accuracy']:5.1f} %"
                      f"  escape {100 * p['escape_rate']:5.1f} %  false reject "
                      f"{100 * p['false_reject_rate']:5.1f} %  Brier {p['brier']:.3f}  "
                      f"{p['confusion']}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
