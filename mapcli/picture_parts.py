"""The parts the report pictures share: colours, sizes, the view of an assessment
(:class:`AssessView`, :func:`assessment_view`), the training set, the banner and
the error picture. The pictures themselves: :mod:`mapcli.pictures` (their face),
:mod:`mapcli.assess_picture`, :mod:`mapcli.train_picture`."""

from __future__ import annotations

import math
import os
import textwrap
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mapcli.errors import ModelError, ReportError, UnsafeModelFile, UsageError
from mapcli.features import feature_width
from mapcli.labels import FAILURE, SUCCESS
from mapcli.model.axes import AXES, axis_columns
from mapcli.outcome import OUTCOME_KIND
from mapcli.reasons import Band

PLOT_HINT = "pip install 'mapcli[plot]'"
UNITS = ("N", "N", "N", "N·m", "N·m", "N·m")
AXIS_NAMES = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
FEATURE_LABELS = {"paper": "difference from demo (share)",
                  "bhattacharyya": "difference from demo",
                  "predictive": "difference from demo (predicted)",
                  "residual": "off the demo (log RMS)",
                  "transient": "off the demo (log RMS)"}

# Colours (colour-blind safe pairs from Okabe-Ito, with shapes as a second cue).
PASS_COLOUR, FAIL_COLOUR, ERROR_COLOUR = "#1b7837", "#c51b1b", "#b8860b"
SUCCESS_COLOUR, FAILURE_COLOUR = "#009e73", "#d55e00"
DEMO_COLOUR, RUN_COLOUR = "#0072b2", "#111111"
HIGHLIGHT_COLOUR = "#e69f00"  # the decisive reason's axis and span; used for nothing else
UNLIKE_COLOUR = "#cc79a7"     # the axis a run is unlike the good runs on, when not decisive
MUTED_COLOUR = "#777777"      # a strip label that disagrees with the verdict
BANNER_RECT = (0.012, 0.785, 0.976, 0.2)  # the assessment banner, figure fractions
TEXT_X = 0.49                 # where the banner's sentences start, banner fractions
FIGSIZE_IN, DPI = (16.0, 9.0), 120  # 1920 x 1080 px: a station screen
_JITTER_SEED = 0


def require_matplotlib() -> None:
    """Raise :class:`UsageError` (exit 2) unless matplotlib can be imported."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise UsageError("--report needs matplotlib, which is not installed",
                         hint=PLOT_HINT) from None


# --- what the pictures show ---------------------------------------------------


@dataclass(frozen=True)
class TrainingSet:
    """What the classifier was trained on (from ``classifier.joblib``).

    Attributes:
        features: ndarray of shape (n_runs, n_axes), one column per axis of ``axes``.
        labels: ``"success"`` / ``"failure"`` per run.
        logs: the training logs' paths, as given to ``train``.
        loo_p_success: ndarray of shape (n_runs,), leave-one-out p(success).
        feature_kind: the feature kind.
        axes: the modelled axes (all six of AXES by default).
    """

    features: np.ndarray
    labels: tuple[str, ...]
    logs: tuple[str, ...]
    loo_p_success: np.ndarray
    feature_kind: str
    axes: tuple[str, ...] = AXES
    outcomes: np.ndarray | None = None
    """(n_runs, 1 + n_axes) each run's outcome (:func:`mapcli.outcome.outcome_of`), or None
    (a model from before it): what another demo's runs are drawn against."""


def training_set(model_dir: str | os.PathLike[str]) -> TrainingSet:
    """Read the training features and labels stored with a model's classifier.

    Raises:
        ModelError: no classifier, or a payload without the training data.
    """
    from mapcli.model_store import CLASSIFIER_FILE, load_joblib, read_model

    snapshot = read_model(model_dir)
    if CLASSIFIER_FILE not in snapshot.files:
        raise ModelError("model has no classifier yet", path=snapshot.path,
                         hint="run `mapcli train` first")
    try:
        payload = load_joblib(snapshot.files[CLASSIFIER_FILE], snapshot.path / CLASSIFIER_FILE)
        features = np.asarray(payload["features"], dtype=float)
        labels = tuple(str(label) for label in payload["labels"])
        logs = tuple(str(entry.get("path", "")) for entry in payload.get("logs", []))
        loo = np.asarray(payload.get("loo_p_success", [np.nan] * len(labels)), dtype=float)
        kind = str(payload["feature_kind"])
        axes = tuple(str(a) for a in payload.get("axes", AXES))
        axis_columns(axes)
        outcomes = (None if payload.get("outcomes") is None
                    else np.asarray(payload["outcomes"], dtype=float))
    except UnsafeModelFile:
        raise
    except Exception:
        raise ModelError("the classifier's training data cannot be read (classifier.joblib is "
                         "not what mapcli writes)", path=snapshot.path,
                         hint="retrain: run `mapcli train` again") from None
    if features.ndim != 2 or features.shape != (len(labels), feature_width(kind, len(axes))):
        raise ModelError(f"the classifier's training features have shape {features.shape} "
                         f"for {len(labels)} labels", path=snapshot.path,
                         hint="retrain: run `mapcli train` again")
    if len(logs) != len(labels):
        logs = tuple("" for _ in labels)
    if loo.shape != (len(labels),):
        loo = np.full(len(labels), np.nan)
    if outcomes is not None and outcomes.shape != (len(labels), 1 + len(axes)):
        outcomes = None
    return TrainingSet(features, labels, logs, loo, kind, axes, outcomes)


@dataclass(frozen=True)
class AssessView:
    """Everything an assessment picture shows.

    Attributes:
        assessment: the :class:`~mapcli.station.Assessment`.
        threshold: p(success) below which the part fails.
        run_wrench: ndarray of shape (n_steps, n_axes), the run DTW-aligned onto the
            demo, on the demo's modelled axes (``band.axes``).
        band: the band the run was judged against (:class:`~mapcli.reasons.Band`).
        demo_wrench: ndarray of shape (n_steps, n_axes), the demo's measured wrench.
        training: the classifier's training set (:class:`TrainingSet`).
        votes: ndarray of shape (n_features,), per feature ``ln N(m_k | success) - ln N(m_k |
            failure)`` (seed eq. 7) of the classifier that judged the run (the transfer
            classifier for another demo's run): positive speak for success.
        strip_training, strip_run, strip_votes: what each axis's strip draws, (n_runs,
            n_axes), (n_axes,), (n_axes,): the training runs' feature of that axis, the
            run's, and its vote (the residual; for another demo's run the final wrench).
        dtw_mean_cost_m: the DTW alignment's mean cost (metres of position mismatch).
        good_path_mm: the good runs' range of the same, millimetres (the model's
            conformity record), or None (no record, or another demo than theirs).
    """

    assessment: Any
    threshold: float
    run_wrench: np.ndarray
    band: Band
    demo_wrench: np.ndarray
    training: TrainingSet
    votes: np.ndarray
    dtw_mean_cost_m: float | None
    good_path_mm: tuple[float, float] | None = None
    strip_training: np.ndarray | None = None
    strip_run: np.ndarray | None = None
    strip_votes: np.ndarray | None = None


def axis_votes(classifier: Any, features: Sequence[float] | np.ndarray) -> np.ndarray:
    """Per-axis log-likelihood ratio ``ln N(m_k|success) - ln N(m_k|failure)`` (seed eq. 7).
    (n_axes,); zeros for a good-only model (no classifier)."""
    if classifier is None:
        return np.zeros(len(features))
    log_normal = classifier.axis_log_likelihood(np.asarray(features, dtype=float))[0]  # (2, n)
    s, f = classifier.classes.index(SUCCESS), classifier.classes.index(FAILURE)
    return np.asarray(log_normal[s] - log_normal[f])


def assessment_view(assessor: Any, assessment: Any, *, threshold: float,
                    training: TrainingSet | None = None) -> AssessView:
    """What a picture of ``assessment`` needs, from the aligned run it carries (no re-ingest).

    Args:
        assessor: the :class:`~mapcli.station.Assessor` that made ``assessment``.
        assessment: its :class:`~mapcli.station.Assessment`.
        threshold: the verdict threshold used.
        training: reuse it across logs (it depends on the model only).
    """
    from mapcli.station import run_band

    demo = assessor.demo
    run = assessment.run
    assert run is not None, "an Assessment made by Assessor.assess carries its run"
    cost = run.meta.alignment.dtw_mean_cost_m if run.meta.alignment is not None else None
    wrench = np.asarray(run.wrench)
    training = training if training is not None else training_set(assessor.model_dir)
    n = len(demo.axes)
    features = np.asarray(assessment.features, dtype=float)
    if assessment.feature_kind == OUTCOME_KIND:  # another demo's run: how it ended
        votes = axis_votes(None if assessor.transfer is None else assessor.transfer.naive_bayes,
                           features)
        drawn = (np.full((len(training.labels), n), np.nan) if training.outcomes is None
                 else training.outcomes[:, 1:])
        strips = (drawn, features[1:], votes[1:])
    else:
        votes = axis_votes(assessor.classifier, features)
        strips = (training.features[:, :n], features[:n], votes[:n])
    return AssessView(
        assessment=assessment, threshold=threshold,
        run_wrench=wrench[:, list(axis_columns(demo.axes))],
        band=run_band(demo, run, assessor.success_band),
        demo_wrench=np.asarray(demo.model.wrench, dtype=float),
        training=training, votes=votes,
        dtw_mean_cost_m=float(cost) if cost is not None else None,
        good_path_mm=good_path_mm(assessor),
        strip_training=strips[0], strip_run=strips[1], strip_votes=strips[2])


def good_path_mm(assessor: Any) -> tuple[float, float] | None:
    """The good runs' range of the mean DTW mismatch with the demo's path, millimetres,
    from the model's conformity record; None without one, or against a demo the good
    runs were not recorded against."""
    from mapcli.conformity import evidence_bases

    conformity = assessor.conformity
    if conformity is None or assessor.other_demo or "path" not in conformity.names:
        return None
    k = conformity.names.index("path")
    base = float(evidence_bases(assessor.demo.run, assessor.demo.axes)[k])
    return base * math.exp(conformity.low[k]), base * math.exp(conformity.high[k])


def report_names(logs: Iterable[str | os.PathLike[str]]) -> list[str]:
    """``<log stem>.png`` for each log.

    Raises:
        UsageError: two logs with the same stem (their pictures would overwrite each other).
    """
    names: dict[str, str] = {}
    out = []
    for log in logs:
        path = Path(log)
        name = f"{path.stem if path.suffix else path.name}.png"
        if name in names:
            raise UsageError(f"{names[name]} and {log} would both be reported as {name}",
                             hint="assess them in separate calls with separate --report "
                                  "folders")
        names[name] = str(log)
        out.append(name)
    return out


def make_output_dir(directory: str | os.PathLike[str], *, what: str, option: str) -> Path:
    """Create an output folder (and parents): ``what`` names it in the error, ``option``
    the command-line option that gave it.

    Raises:
        UsageError: it exists and is not a folder, or cannot be created.
    """
    path = Path(directory)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"cannot create the {what} folder ({exc.strerror or exc})",
                         path=path, hint=f"pass a writable folder to {option}") from None
    return path


def prepare_report_dir(directory: str | os.PathLike[str]) -> Path:
    """Create the report folder (and parents).

    Raises:
        UsageError: it exists and is not a folder, or cannot be created.
    """
    return make_output_dir(directory, what="report", option="--report")


# --- drawing ------------------------------------------------------------------


def _figure() -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=FIGSIZE_IN, dpi=DPI, facecolor="white")
    FigureCanvasAgg(figure)
    return figure


def _save(figure: Any, path: Path) -> Path:
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        figure.savefig(tmp, format="png", dpi=DPI, metadata={"Software": None})
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ReportError(f"cannot write the report ({exc.strerror or exc})", path=path,
                          hint="check that the --report folder is writable") from None
    return path


def _banner(figure: Any, rect: tuple[float, float, float, float], word: str, colour: str,
            big: str, lines: Sequence[str], *, big_size: float = 38.0) -> None:
    """A coloured verdict box, a big number beside it, and a few lines of context.

    Context lines are cut to fit the screen (about 80 characters, the first 60).
    """
    from matplotlib.patches import FancyBboxPatch

    ax = figure.add_axes(rect)
    ax.set_axis_off()
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.add_patch(FancyBboxPatch((0.005, 0.08), 0.17, 0.84,
                                boxstyle="round,pad=0,rounding_size=0.04", facecolor=colour,
                                edgecolor="none", transform=ax.transAxes))
    ax.text(0.09, 0.5, word, color="white", fontsize=min(64.0, 240.0 / max(len(word), 1)),
            fontweight="bold", ha="center", va="center", transform=ax.transAxes)
    ax.text(0.19, 0.5, big, color=colour, fontsize=big_size, fontweight="bold", ha="left",
            va="center", transform=ax.transAxes)
    y = 0.95
    for i, line in enumerate(lines):
        line = _short(line, 56) if i == 0 else _cut(line, 84)
        ax.text(0.535, y, line, fontsize=15 if i == 0 else 12, ha="left", va="top",
                fontweight="bold" if i == 0 else "normal", transform=ax.transAxes,
                color="#222222" if not line.startswith("warning") else ERROR_COLOUR)
        y -= 0.19 if i == 0 else 0.155


def _short(text: str, width: int) -> str:
    """Keep the end of a path: ``…/dataset1/rep_01.mcap``."""
    return text if len(text) <= width else "…" + text[-(width - 1):]


def _cut(text: str, width: int) -> str:
    return text if len(text) <= width else text[:width - 1] + "…"


def _strip(ax: Any, values: np.ndarray, labels: Sequence[str], rng: np.random.Generator) -> None:
    """Training values by class: a box and jittered dots at x = 0 (success), 1 (failure)."""
    groups = [values[np.array(labels) == cls] for cls in (SUCCESS, FAILURE)]
    colours = (SUCCESS_COLOUR, FAILURE_COLOUR)
    markers = ("o", "s")
    boxes = ax.boxplot([g for g in groups], positions=[0, 1], widths=0.55, showfliers=False,
                       patch_artist=True, medianprops={"color": "#333333", "linewidth": 1.5},
                       whiskerprops={"color": "#777777"}, capprops={"color": "#777777"})
    for patch, colour in zip(boxes["boxes"], colours, strict=True):
        patch.set_facecolor(colour)
        patch.set_alpha(0.18)
        patch.set_edgecolor(colour)
    for x, group, colour, marker in zip((0, 1), groups, colours, markers, strict=True):
        jitter = rng.uniform(-0.18, 0.18, len(group))
        ax.scatter(x + jitter, group, s=26, color=colour, marker=marker, alpha=0.85,
                   edgecolors="white", linewidths=0.5, zorder=3)
    ax.set_xticks([0, 1], ["succ.", "fail."])
    ax.set_xlim(-0.6, 1.6)


def _no_labels() -> Any:
    from matplotlib.ticker import NullFormatter

    return NullFormatter()


def _feature_scale(ax: Any, values: np.ndarray) -> None:
    positive = values[np.isfinite(values) & (values > 0)]
    if positive.size == values.size and positive.size and positive.max() / positive.min() > 300:
        ax.set_yscale("log")


FRAME_PX = 14
"""Width of the verdict-coloured frame around an assessment picture, pixels."""


def _few_ticks(ax: Any) -> Any:
    from matplotlib.ticker import LogLocator, MaxNLocator

    return LogLocator(numticks=4) if ax.get_yscale() == "log" else MaxNLocator(4)


def _not_modelled(ax: Any, j: int) -> None:
    """The cell of an axis that was constant in the demo: said, not drawn."""
    ax.set_axis_off()
    ax.text(0.5, 0.5, f"{AXIS_NAMES[j]}: constant in the demo,\nnot modelled", fontsize=14,
            ha="center", va="center", color="#666666", transform=ax.transAxes)


def draw_error(log: str, error: str, path: str | os.PathLike[str]) -> Path:
    """Write the picture of a log that could not be assessed (exit code 2)."""
    figure = _figure()
    _banner(figure, (0.01, 0.80, 0.98, 0.18), "ERROR", ERROR_COLOUR, "not assessed",
            [_short(log, 70), "exit code 2: fix the cause, then assess the log again",
             "no verdict: neither pass nor scrap the part on this run",
             "what to do on exit code 2: docs/station.md"])
    wrapped = "\n".join(textwrap.wrap(error, 64))
    figure.text(0.04, 0.7, wrapped, fontsize=26, ha="left", va="top", color="#222222",
                family="monospace", linespacing=1.5)
    return _save(figure, Path(path))
