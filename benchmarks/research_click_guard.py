"""Research for issue 13: the click guard (:func:`mapcli.reasons.weak_click`).

The ``mapcli`` row of ``evaluate`` (exactly fit-demo + train + assess) with the guard's
variants: off; the margin (times the good runs' log width, :data:`CLICK_GUARD_MARGIN`);
weaker clicks only (``below``, shipped) or sharper too (``both``); the good runs' range
relative to their demo's clicks (shipped) or in newtons (``absolute``: every demo's
clicks taken as 1). Tune on a seed you do not report::

    mapcli simulate /work/tune_seed1 --seed 1
    python benchmarks/research_click_guard.py /work/tune_seed1 --cache /tmp/eval-cache/tuning-seed-1

Prints one line per variant and protocol: pooled accuracy [Wilson 95 %], escapes,
false rejects, Brier. The features come from ``evaluate``'s cache (the same key as
``benchmarks/evaluation_page.py``). Not a runtime part of mapcli.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from dataclasses import replace

import numpy as np
from _common import pooled_line, research_corpus

from mapcli import reasons, validation
from mapcli.evaluation import STATION, evaluate, summarize

VARIANTS = (("off", 0.0, "below", "relative"),
            ("shipped", reasons.CLICK_GUARD_MARGIN, "below", "relative"),
            ("margin 0.5", 0.5, "below", "relative"),
            ("margin 1.0", 1.0, "below", "relative"),
            ("margin 2.0", 2.0, "below", "relative"),
            ("margin 3.0", 3.0, "below", "relative"),
            ("both sides", reasons.CLICK_GUARD_MARGIN, "both", "relative"),
            ("absolute", reasons.CLICK_GUARD_MARGIN, "below", "absolute"))


@contextlib.contextmanager
def guard(margin: float, sides: str) -> Iterator[None]:
    """The shipped guard with another margin, or off (margin 0), or both directions."""
    shipped_weak, shipped_margin = validation._weak_clicks, reasons.CLICK_GUARD_MARGIN

    def both(good: reasons.TransientRange, transients: np.ndarray
             ) -> reasons.TransientReason | None:
        found = reasons.find_transient_reasons(good, transients, margin=margin)
        return found[0] if found else None

    try:
        reasons.CLICK_GUARD_MARGIN = margin
        if margin <= 0.0:
            validation._weak_clicks = lambda _x, _y, test: np.zeros(len(test), dtype=bool)
        elif sides == "both":
            reasons.weak_click = both
        yield
    finally:
        validation._weak_clicks, reasons.CLICK_GUARD_MARGIN = shipped_weak, shipped_margin
        reasons.weak_click = _SHIPPED_WEAK_CLICK


_SHIPPED_WEAK_CLICK = reasons.weak_click


def main(argv: list[str]) -> int:
    _, data = research_corpus(argv, __doc__.split("\n")[0])
    for name, margin, sides, scale in VARIANTS:
        rows = data if scale == "relative" else [
            replace(d, demo_transients=np.ones_like(d.demo_transients)) for d in data]
        with guard(margin, sides):
            summaries = summarize(evaluate(rows, methods=(STATION,)))
        for s in summaries:
            print(pooled_line(f"{name:11s}", s))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
