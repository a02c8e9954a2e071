"""The ``assess`` table: one row per log, made to fit the terminal it prints to.

Columns, left to right: verdict, log, p(success), one feature per modelled axis, why,
time s. The folder every log shares is said once, in the title, and each row names
its log below it; a name still too long for its column is cut in the middle
(``part_…tion3.mcap``), never wrapped. The why cell is one short sentence, cut with an
ellipsis at its end when the column is narrow.

What goes when the terminal is narrow, in this order: the feature columns (they are
always in ``--json``; ``--wide`` keeps them), then the time column; each is shown only
when the table still fits with every name and sentence in full. The verdict, the log,
p(success) and the why cell always stay; when even they do not fit, rich narrows the
log and why columns, the wider first. rich lays the table out (``console.width``,
columns that narrow and cut with an ellipsis); this module only picks the columns, by
rich's own measurement of each candidate table.

Only the CLI calls this; nothing here decides a verdict.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import PurePath
from typing import Any, NamedTuple

from mapcli.model.axes import AXES
from mapcli.outcome import OUTCOME_KIND

_ELLIPSIS = "…"


def common_folder(logs: Sequence[str]) -> tuple[str, list[str]]:
    """The folder every log lies in, and each log's name below it::

        common_folder(["runs/a/rep_01.mcap", "runs/a/rep_02.mcap"])
        -> ("runs/a/", ["rep_01.mcap", "rep_02.mcap"])

    Whole path components only (``runs/dataset1/x`` and ``runs/dataset10/x`` share
    ``runs/``), and never the last one, so every name is non-empty. ``("", logs)``
    when the logs share no folder.
    """
    parts = [PurePath(log).parts for log in logs]
    if not parts:
        return "", []
    n = 0
    shortest = min(len(p) for p in parts) - 1  # keep at least each log's last component
    while n < shortest and all(p[n] == parts[0][n] for p in parts):
        n += 1
    names = [str(PurePath(*p[n:])) for p in parts]
    if n == 0:
        return "", names
    folder = str(PurePath(*parts[0][:n]))
    return (folder if folder.endswith(("/", "\\")) else folder + "/"), names


def middle_ellipsis(text: str, width: int) -> str:
    """``text`` in at most ``width`` characters, cut in the middle. The end of a log's
    name (its number, its extension) is what tells runs apart, so it keeps two thirds:
    ``middle_ellipsis("part_000123_station3.mcap", 16) == "part_…tion3.mcap"``."""
    if len(text) <= width:
        return text
    if width < 1:
        return ""
    keep = width - 1
    head = keep // 3
    return text[:head] + _ELLIPSIS + (text[head - keep:] if keep > head else "")


class _MiddleCut:
    """A table cell holding ``text`` on one line, cut in the middle to its column's width."""

    def __init__(self, text: str) -> None:
        self.text = text

    def __rich_measure__(self, console: Any, options: Any) -> Any:
        from rich.measure import Measurement

        return Measurement(1, len(self.text))

    def __rich_console__(self, console: Any, options: Any) -> Any:
        from rich.text import Text

        yield Text(middle_ellipsis(self.text, options.max_width), no_wrap=True)


# --- the why cell ---------------------------------------------------------------------

_MOVES = {("rise", "below"): "rose more gently", ("rise", "above"): "rose more sharply",
          ("drop", "below"): "dropped more gently", ("drop", "above"): "dropped more sharply"}


def reason_sentence(reason: Any) -> str:
    """A reason (:mod:`mapcli.reasons`) as the table says it: ``Tz rose more gently than
    any good run``, ``Tz was below the success band from 4.3 to 5.4 s``; a conformity
    reason is its own sentence (``unlike the good runs: took 2.1 s; good runs 3.4-3.9 s``).
    The JSON's ``text`` carries the numbers."""
    from mapcli.reasons import DISPLAY

    if reason.kind == "conformity":  # already a sentence, in the operator's units
        return str(reason.text)
    axis = DISPLAY.get(reason.axis, reason.axis)
    if reason.kind == "transient":
        return f"{axis} {_MOVES[(reason.change, reason.direction)]} than any good run"
    return (f"{axis} was {reason.direction} the success band from {reason.t_start:.1f} "
            f"to {reason.t_end:.1f} s")


def why_text(result: Any) -> str:
    """The ``why`` cell of a FAIL: its first reason as a sentence and how many more there
    are (``Tz rose more gently than any good run (and 2 more reasons)``); for a FAIL
    without a reason, who decided: the wrench-rate guard (``logged at another wrench rate
    than the training runs``: the reasons are not what failed it), a check that left no
    reason (``unlike the good runs: failed for review``), or the
    classifier with the wrench inside the band and the clicks inside the good runs' range
    (``no clear reason: the classifier weighed the whole run``).

    Empty for a PASS: the reasons are what the band and the clicks say and the verdict
    is the classifier's; a good run can stray from the band here and there (on the tuning
    seed 14.5 % of good runs carry some reason, docs/station.md), so listing them beside a
    PASS would read as a contradiction. Its reasons stay in ``--json`` and the report.
    """
    if result.verdict == "pass":
        return ""
    if getattr(result, "guard", None) == "rate":
        return "logged at another wrench rate than the training runs"
    if not result.reasons:
        if getattr(result, "review", None):
            return "unlike the good runs: failed for review"
        return "no clear reason: the classifier weighed the whole run"
    more = len(result.reasons) - 1
    tail = "" if not more else f" (and {more} more reason{'s' if more > 1 else ''})"
    return reason_sentence(result.reasons[0]) + tail


# --- the table ------------------------------------------------------------------------


def _p_cell(p: float, line: float) -> str:
    """p to 3 decimals, never rounded across the pass line (a FAIL just below 0.5 reads
    ``<0.500``, not ``0.500``: :func:`mapcli.picture_words.p_text`)."""
    from mapcli.picture_words import p_text

    return p_text(p, line, 3)


class _Row(NamedTuple):
    verdict: Any        # rich Text: PASS, FAIL or ERROR
    name: str           # the log below the common folder
    p_success: str
    features: tuple[str, ...]
    why: str
    time_s: str


def _rows(results: Sequence[Any], names: Sequence[str], n_axes: int) -> list[_Row]:
    from rich.text import Text

    rows = []
    for r, name in zip(results, names, strict=True):
        if hasattr(r, "error"):
            rows.append(_Row(Text("ERROR", style="bold yellow"), name, "", ("",) * n_axes,
                             "not assessed: see its Error line", ""))
            continue
        verdict = (Text("PASS", style="bold green") if r.verdict == "pass"
                   else Text("FAIL", style="bold red"))
        # per axis its first feature; for another demo's run (judged by how it ended)
        # the final wrench on that axis, after the distance to the goal
        first = 1 if getattr(r, "feature_kind", "") == OUTCOME_KIND else 0
        rows.append(_Row(verdict, name, _p_cell(r.p_success, getattr(r, "threshold", 0.5)),
                         tuple(f"{v:.3f}" for v in r.features[first:first + n_axes]),
                         why_text(r), f"{r.elapsed_s:.2f}"))
    return rows


class _Layout(NamedTuple):
    features: bool  # one column per modelled axis: its first feature
    time: bool      # time s, the last column


def _layouts(wide: bool) -> list[_Layout]:
    """The tables to try, the fullest first: the first that fits at its natural width is
    printed, else the last one, which rich narrows to the width."""
    if wide:
        return [_Layout(features=True, time=True), _Layout(features=True, time=False)]
    return [_Layout(features=True, time=True), _Layout(features=False, time=True),
            _Layout(features=False, time=False)]


def _table(rows: Sequence[_Row], axes: Sequence[str], folder: str, layout: _Layout) -> Any:
    from rich.table import Table
    from rich.text import Text

    title = Text(f"logs in {folder}") if folder else None
    # "default": left, and not padded to the table's width with trailing spaces
    table = Table(title=title, title_justify="default", show_edge=False, pad_edge=False)
    table.add_column("verdict", no_wrap=True)
    # log and why may narrow (no_wrap=False lets rich take width from them, the wider
    # first), but their cells never wrap: the name is cut in the middle, the sentence
    # at its end.
    table.add_column("log")
    table.add_column("p(success)", justify="right", no_wrap=True)
    if layout.features:
        for axis in axes:
            table.add_column(axis, justify="right", no_wrap=True)
    table.add_column("why", overflow="ellipsis")
    if layout.time:
        table.add_column("time s", justify="right", no_wrap=True)
    for row in rows:
        cells: list[Any] = [row.verdict, _MiddleCut(row.name), row.p_success]
        if layout.features:
            cells.extend(row.features)
        cells.append(Text(row.why, no_wrap=True))
        if layout.time:
            cells.append(row.time_s)
        table.add_row(*cells)
    return table


def fitted_table(console: Any, results: Sequence[Any], *, wide: bool = False) -> Any:
    """The assess table of ``results`` (Assessment or AssessFailure records) for
    ``console``: on a terminal the fullest of :func:`_layouts` whose natural width
    (rich's measurement, nothing cut) is at most ``console.width``, else the narrowest;
    off a terminal (a station script's log file) the fullest, whatever its width."""
    # One model per batch, so every assessed row has the same (the demo's live) axes.
    axes = next((r.axes for r in results if not hasattr(r, "error")), AXES)
    folder, names = common_folder([str(r.log) for r in results])
    rows = _rows(results, names, len(axes))
    *fuller, last = _layouts(wide)
    if not console.is_terminal:
        return _table(rows, axes, folder, fuller[0])
    for layout in fuller:
        table = _table(rows, axes, folder, layout)
        if natural_width(console, table) <= console.width:
            return table
    return _table(rows, axes, folder, last)


def natural_width(console: Any, renderable: Any) -> int:
    """How wide ``renderable`` prints with nothing cut (rich's measurement), in cells."""
    unbounded = console.options.update_width(max(console.width, 100_000))
    return int(console.measure(renderable, options=unbounded).maximum)


class AssessTable:
    """Collects assessments and prints them as one table fitted to the console."""

    def __init__(self, console: Any, *, wide: bool = False) -> None:
        self.console = console
        self.wide = wide
        self.rows: list[Any] = []

    def add(self, result: Any) -> None:
        self.rows.append(result)

    def print(self) -> None:
        table = fitted_table(self.console, self.rows, wide=self.wide)
        if self.console.is_terminal:
            self.console.print(table)
            return
        width = self.console.width  # off a terminal nothing is cut: the table's own width
        self.console.width = max(width, natural_width(self.console, table))
        try:
            self.console.print(table)
        finally:
            self.console.width = width
