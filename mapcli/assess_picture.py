"""The assessment report picture (PNG) of one log, for an operator at a QA station.

The banner says the verdict at a glance (a box and a frame in its colour, green PASS,
red FAIL) with p(success), and in sentences computed from what the panels draw
(:mod:`mapcli.picture_words`): the decisive reason first, what the panels show of the
band, the path against the good runs', and what to do. Each modelled wrench axis is
drawn against its band, its steps off the band in red; the decisive reason's axis is
framed in orange and labelled (a span reason's span shaded), the axis the run is
unlike the good runs on, when that is not the decisive reason, in purple. Beside each
axis, the run's feature against the training runs of each class and which class that
value looks like, qualified in grey when that is not what the verdict says.

``mapcli.pictures.assessment_figure`` and ``draw_assessment`` are its names elsewhere;
the parts all pictures share live there.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mapcli.labels import FAILURE, SUCCESS
from mapcli.model.axes import AXES
from mapcli.outcome import OUTCOME_KIND
from mapcli.picture_parts import (
    _JITTER_SEED,
    AXIS_NAMES,
    BANNER_RECT,
    DEMO_COLOUR,
    DPI,
    ERROR_COLOUR,
    FAIL_COLOUR,
    FAILURE_COLOUR,
    FIGSIZE_IN,
    FRAME_PX,
    HIGHLIGHT_COLOUR,
    MUTED_COLOUR,
    PASS_COLOUR,
    RUN_COLOUR,
    SUCCESS_COLOUR,
    TEXT_X,
    UNITS,
    UNLIKE_COLOUR,
    AssessView,
    _feature_scale,
    _few_ticks,
    _figure,
    _no_labels,
    _not_modelled,
    _strip,
)
from mapcli.reasons import REASON_Z


def assessment_figure(view: AssessView) -> Any:
    """The assessment picture of one log, as a matplotlib Figure (Agg canvas).

    Its sentences are :func:`mapcli.picture_words.picture_words` of what it draws."""
    from mapcli.picture_words import (
        axis_weights,
        off_band_title,
        panel_label,
        picture_words,
        strip_word,
    )

    a = view.assessment
    passed = a.verdict == "pass"
    colour = PASS_COLOUR if passed else FAIL_COLOUR
    figure = _figure()
    _verdict_frame(figure, colour)
    band, run, training = view.band, view.run_wrench, view.training
    good_runs = np.array(training.labels) == SUCCESS
    assert view.strip_training is not None and view.strip_run is not None
    assert view.strip_votes is not None
    strips = {axis: strip_word(float(view.strip_votes[k]), passed,
                               good_only=a.p_classifier is None, guard=a.guard,
                               value=float(view.strip_run[k]),
                               good=view.strip_training[good_runs, k])
              for k, axis in enumerate(band.axes)}
    words = picture_words(
        a, threshold=view.threshold, band=band, run=run,
        weights=axis_weights(view.votes, a.feature_names),
        path_mm=None if view.dtw_mean_cost_m is None else 1e3 * view.dtw_mean_cost_m,
        good_path_mm=view.good_path_mm,
        muted=[axis for axis, said in strips.items() if said.tone == "muted"])
    _assess_banner(figure, view, words, colour)

    outer = figure.add_gridspec(2, 3, left=0.055, right=0.98, bottom=0.12, top=0.735,
                                wspace=0.3, hspace=0.4)
    rng = np.random.default_rng(_JITTER_SEED)
    half = band.half_width(REASON_Z)
    outside_all = band.outside(run, REASON_Z)
    handles: dict[str, Any] = {}
    for j, axis in enumerate(AXES):
        row, col = divmod(j, 3)
        if axis not in band.axes:
            _not_modelled(figure.add_subplot(outer[row, col]), j)
            continue
        k = band.axes.index(axis)  # its column in the band, the run and the features
        cell = outer[row, col].subgridspec(1, 2, width_ratios=[4.0, 1.2], wspace=0.38)
        ax = figure.add_subplot(cell[0], label=f"wrench {axis}")
        lo, hi = band.mean[:, k] - half[:, k], band.mean[:, k] + half[:, k]
        handles["band"] = ax.fill_between(band.t, lo, hi, color=DEMO_COLOUR, alpha=0.2,
                                          linewidth=0)
        handles["mean"], = ax.plot(band.t, band.mean[:, k], color=DEMO_COLOUR, linewidth=2)
        handles["demo"], = ax.plot(band.t, view.demo_wrench[:, k], color=DEMO_COLOUR,
                                   linewidth=0, marker=".", markersize=3, alpha=0.5)
        handles["run"], = ax.plot(band.t, run[:, k], color=RUN_COLOUR, linewidth=1.8)
        outside = outside_all[:, k]
        if outside.any():
            handles["out"] = ax.scatter(band.t[outside], run[outside, k], s=14,
                                        color=FAIL_COLOUR, zorder=4)
        labels = [(r, c) for r, c in ((words.lead, HIGHLIGHT_COLOUR),
                                      (words.unlike, UNLIKE_COLOUR))
                  if r is not None and r.axis == axis]
        above = 0
        for slot, (reason, tint) in enumerate(labels):
            label = panel_label(reason)
            _highlight(ax, reason, label, tint, slot, above)
            above += 1 + bool(label[1])
        ax.set_title(f"{AXIS_NAMES[j]} ({UNITS[j]})", fontsize=16, loc="left",
                     fontweight="bold")
        ax.set_title(off_band_title(float(outside.mean())), fontsize=12, loc="right",
                     color="#444444")
        ax.set_ylabel(f"{'force' if j < 3 else 'torque'} ({UNITS[j]})", fontsize=12)
        ax.set_xlabel("time along the demonstration (s)", fontsize=11)
        ax.tick_params(labelsize=11)
        ax.grid(alpha=0.3)
        ax.margins(x=0.01)

        fx = figure.add_subplot(cell[1], label=f"strip {axis}")
        values = view.strip_training[:, k]
        _strip(fx, values, training.labels, rng)
        run_value = float(view.strip_run[k])
        fx.axhline(run_value, color=RUN_COLOUR, linewidth=2.5, zorder=5)
        handles["value"] = fx.scatter([0.5], [run_value], marker="D", s=70, color=RUN_COLOUR,
                                      zorder=6)
        _feature_scale(fx, np.append(values, run_value))
        said = strips[axis]
        tone = {"good": SUCCESS_COLOUR, "failed": FAILURE_COLOUR}.get(said.tone, MUTED_COLOUR)
        fx.set_title(said.text + (f"\n({said.note})" if said.note else ""),
                     fontsize=10.5 if said.note else 12, color=tone,
                     fontweight="normal" if said.tone == "muted" else "bold")
        fx.tick_params(labelsize=9)
        fx.yaxis.set_minor_formatter(_no_labels())
        fx.yaxis.set_major_locator(_few_ticks(fx))
        fx.grid(alpha=0.3, axis="y")
    from matplotlib.lines import Line2D

    legend = [(handles["demo"], "demo"),
              ((handles["band"], handles["mean"]), "band (expected here)"),
              (handles["run"], "this run"),
              (handles.get("out") or Line2D([], [], color=FAIL_COLOUR, marker="o",
                                            linewidth=0), "off the band"),
              (Line2D([], [], color=SUCCESS_COLOUR, marker="o", linewidth=0, markersize=8),
               "good training runs"),
              (Line2D([], [], color=FAILURE_COLOUR, marker="s", linewidth=0, markersize=8),
               "failed training runs"),
              (handles["value"], "this run's final wrench (right of each axis)"
               if a.feature_kind == OUTCOME_KIND else
               "this run's difference from demo (right of each axis)")]
    if not training.labels.count(FAILURE):  # a good-only model: no failed runs drawn
        del legend[5]
    figure.legend([h for h, _ in legend], [t for _, t in legend], loc="lower center",
                  ncol=7, fontsize=12, frameon=False, bbox_to_anchor=(0.5, 0.015),
                  handletextpad=0.4, columnspacing=1.3, markerscale=1.4)
    return figure


def _assess_banner(figure: Any, view: AssessView, words: Any, colour: str) -> None:
    """The verdict box, the big p(success), the log and the model at the left; the
    picture's sentences (:class:`~mapcli.picture_words.Words`) at the right, wrapped
    to the width they have (measured), smaller when there are many."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.patches import FancyBboxPatch

    from mapcli.picture_words import p_text

    a = view.assessment
    ax = figure.add_axes(BANNER_RECT, label="banner")
    ax.set_axis_off()
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    word = "PASS" if a.verdict == "pass" else "FAIL"
    ax.add_patch(FancyBboxPatch((0.005, 0.06), 0.17, 0.88,
                                boxstyle="round,pad=0,rounding_size=0.04", facecolor=colour,
                                edgecolor="none", transform=ax.transAxes))
    ax.text(0.09, 0.5, word, color="white", fontsize=60, fontweight="bold", ha="center",
            va="center", transform=ax.transAxes)
    ax.text(0.188, 0.78, f"p(success) {p_text(a.p_success, view.threshold, 2)}", color=colour,
            fontsize=32, fontweight="bold", ha="left", va="center", transform=ax.transAxes)
    training = view.training
    n_good, n_failed = training.labels.count(SUCCESS), training.labels.count(FAILURE)
    left = [(a.log, "", 12.0, "bold"), (a.model, "model ", 11.5, "normal"),
            (f"demo {a.demo}, trained on " + (f"{n_good} good + {n_failed} failed runs"
                                               if n_failed else f"{n_good} good runs only"),
             "", 11.5, "normal")]
    renderer = figure.canvas.get_renderer()
    room = (TEXT_X - 0.198) * BANNER_RECT[2] * FIGSIZE_IN[0] * DPI
    for i, (text, prefix, size, weight) in enumerate(left):
        font = FontProperties(size=size, weight=weight)
        ax.text(0.188, 0.47 - 0.17 * i, _keep_end(text, prefix, renderer, font, room),
                fontsize=size, fontweight=weight, ha="left", va="center", color="#222222",
                transform=ax.transAxes)
    width_px = (1.0 - TEXT_X - 0.004) * BANNER_RECT[2] * FIGSIZE_IN[0] * DPI
    height_px = BANNER_RECT[3] * FIGSIZE_IN[1] * DPI
    for size in (12.5, 12.0, 11.0, 10.0):
        rows = [(row, i == 0) for i, line in enumerate((words.decided, *words.lines))
                for row in _wrap(line, renderer, FontProperties(
                    size=size, weight="bold" if i == 0 else "normal"), width_px)]
        step = 1.32 * size * DPI / 72.0
        if len(rows) * step <= height_px - 6 or size == 10.0:
            break
    fitting = max(1, int((height_px - 6) // step))
    if len(rows) > fitting:
        rows = rows[:fitting - 1] + [(rows[fitting - 1][0].rstrip(" .") + " …", False)]
    for i, (row, first) in enumerate(rows):
        tint = ERROR_COLOUR if row.startswith("warning") else "#222222"
        ax.text(TEXT_X, 1.0 - (3 + i * step) / height_px, row, fontsize=size, ha="left",
                va="top", fontweight="bold" if first else "normal", color=tint,
                transform=ax.transAxes, gid="sentence")


def _keep_end(text: str, prefix: str, renderer: Any, font: Any, width_px: float) -> str:
    """``prefix + text``, the start of ``text`` cut (``…/dataset1/rep_01.mcap``) until it
    is no wider than ``width_px`` at ``font``."""
    shown = text
    while len(shown) > 8 and renderer.get_text_width_height_descent(
            prefix + shown, font, ismath=False)[0] > width_px:
        shown = "…" + shown[2:]
    return prefix + shown


def _wrap(text: str, renderer: Any, font: Any, width_px: float) -> list[str]:
    """``text`` in rows no wider than ``width_px`` at ``font`` (greedy, by words;
    continuation rows indented)."""
    rows: list[str] = []
    row = ""
    for token in text.split(" "):
        trial = f"{row} {token}" if row else ("   " + token if rows else token)
        if row and renderer.get_text_width_height_descent(trial, font, ismath=False)[0] \
                > width_px:
            rows.append(row)
            row = "   " + token
        else:
            row = trial
    return rows + [row]


def _verdict_frame(figure: Any, colour: str) -> None:
    """A thick frame in the verdict's colour around the whole picture: PASS and FAIL
    differ at a glance, even in a thumbnail."""
    from matplotlib.patches import Rectangle

    w, h = FIGSIZE_IN[0] * DPI, FIGSIZE_IN[1] * DPI
    dx, dy = FRAME_PX / w, FRAME_PX / h
    for x, y, width, height in ((0, 0, 1, dy), (0, 1 - dy, 1, dy), (0, 0, dx, 1),
                                (1 - dx, 0, dx, 1)):
        figure.patches.append(Rectangle((x, y), width, height, transform=figure.transFigure,
                                        facecolor=colour, edgecolor="none", zorder=10))


def _highlight(ax: Any, reason: Any, label: tuple[str, str], colour: str, slot: int,
               above: int) -> None:
    """A reason on its axis: the axes framed in its colour (by the first, ``slot`` 0),
    the reason labelled (``label``: a line and one under it, or ``""``; below ``above``
    lines of labels), and a span reason's span shaded (the others have none: they are
    about the whole run).

    The same for a PASS (whose banner calls it a note) and a FAIL (whose banner says why).
    """
    if reason.kind == "span":
        ax.axvspan(reason.t_start, reason.t_end, color=colour, alpha=0.22, linewidth=0,
                   zorder=0)
    for spine in ax.spines.values() if slot == 0 else ():
        spine.set_edgecolor(colour)
        spine.set_linewidth(3.0)
    head, sub = label
    ax.text(0.5, 0.97 - 0.085 * above - 0.03 * slot, head + (f"\n{sub}" if sub else ""),
            transform=ax.transAxes, ha="center", va="top", fontsize=10.5, gid="reason",
            fontweight="bold", color=colour, zorder=6, linespacing=1.15,
            bbox={"facecolor": "white", "edgecolor": colour, "alpha": 0.9, "pad": 3})
