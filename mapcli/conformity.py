"""Conformity to the good runs: does this run look like the training successes?

The classifier asks which labelled class a run is nearer to; a failure unlike both
classes is then a coin toss. This check asks the other question, of the successes
alone, so labelled failures can neither widen nor narrow what counts as good:

* **Evidence** (:func:`evidence`): what a failure changes that the classifier's
  features may not show, each as a natural log relative to the run's own demo (so
  another demo's good runs stay on one scale): the run's duration, its path's DTW
  mismatch with the demo, and per modelled axis its residual against the demo GP
  (the ``residual`` feature), its largest rises and drops (clicks) and its peak
  |wrench| (the force level).
* **Score** (:meth:`Conformity.score`): the largest |z| over that evidence, z against
  the training successes' mean and standard deviation (floored at
  :data:`SD_FLOOR`): one number, and the feature that set it is the reason.
* **Limit** (:func:`fit_conformity`): a run fails when any one feature lies outside
  the good runs' Student-t prediction interval, each interval at ``rate / d`` for
  ``d`` features (Bonferroni: at most ``rate`` of good runs, like the training ones,
  fail on any feature): the limit on the score is ``sqrt(1 + 1/n) t_(n-1)`` at that
  two-sided tail. It needs no more good runs than a station has and bites from
  :data:`MIN_GOOD_RUNS` (a conformal quantile of held-out scores could reject nothing
  below ``n = 1/rate - 1``, 49 runs at 2 %). Each training success is also scored
  against the others (leave one success out): how many of them that fails is the
  false-reject rate measured on the station's own good runs, which ``train`` shows.

Why these choices, and the rates measured on the tuning seeds: docs/method.md,
"Conformity to the good runs". Nothing here prints; the verdict composes this check with the others
(:mod:`mapcli.verdict`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mapcli.errors import ModelError

CONFORMITY_RATE = 0.02
"""The false-reject rate the conformity limit allows by default (``train
--conformity-rate``): the share of good parts, like the training successes, that the
limit is set to fail. Chosen on the tuning seeds (docs/method.md)."""

MIN_GOOD_RUNS = 5
"""Training successes the conformity check needs: fewer and it is not applied (a
two-class model says so in ``train``'s line), and ``train`` refuses a good-only model."""

SD_FLOOR = 0.05
"""Each evidence feature's spread among the good runs is taken as at least this (every
feature is a natural log, so 0.02 is 2 %): a feature the good runs happen to agree on
to the last digit does not fail a run for a deviation of a few per cent."""

END_FLOOR_M = 1e-4
"""Metres added to a run's distance to the goal before its ``ln`` (the ``end`` evidence
of :mod:`mapcli.outcome`): 0.1 mm, below which the goal pose itself is not known."""

_LEVEL_FLOOR = 1e-6  # newtons / newton-metres: ln of a peak is taken of at least this
_PATH_FLOOR_M = 1e-6  # metres: ln of the DTW mismatch is taken of at least this


def evidence_names(axes: Sequence[str]) -> tuple[str, ...]:
    """The name of each value of :func:`evidence` for the modelled ``axes``."""
    return ("duration", "path", *(f"{a} {what}" for what in ("residual", "rise", "drop",
                                                             "level") for a in axes))


@dataclass(frozen=True)
class RunEvidence:
    """What the conformity check reads of one run, in operator units and as evidence.

    Attributes:
        values: ndarray of shape (2 + 4 n_axes,), named by :func:`evidence_names`: natural
            logs relative to the run's demo.
        duration_s: the run's own duration as logged.
        path_mm: its mean DTW mismatch with the demo's path.
        peak: ndarray of shape (n_axes,), its peak |wrench| per axis (step means), N / N·m.
    """

    values: np.ndarray
    duration_s: float
    path_mm: float
    peak: np.ndarray


def evidence(transient_features: np.ndarray, run_transients: np.ndarray,
             demo_transients: np.ndarray, duration_s: float, demo_duration_s: float,
             path_m: float, peak: np.ndarray, demo_peak: np.ndarray) -> RunEvidence:
    """A run's conformity evidence against its demo.

    Args:
        transient_features: (3 n_axes,) the run's ``transient`` features (residual
            ``f_k``, ``ln R_k``, ``ln D_k``; :mod:`mapcli.features`); only the residuals
            are taken from it.
        run_transients, demo_transients: (2, n_axes) rises and drops of the run and of
            the demo, on the modelled axes.
        duration_s, demo_duration_s: the run's and the demo's own durations.
        path_m: the run's mean DTW mismatch with the demo's path (metres).
        peak, demo_peak: (n_axes,) peak |wrench| of the run and of the demo.
    """
    from mapcli.features import TRANSIENT_FLOOR

    n = len(peak)
    residual = np.asarray(transient_features, dtype=float)[:n]
    clicks = (np.log(np.maximum(np.asarray(run_transients, dtype=float), TRANSIENT_FLOOR))
              - np.log(np.maximum(np.asarray(demo_transients, dtype=float), TRANSIENT_FLOOR)))
    level = (np.log(np.maximum(np.asarray(peak, dtype=float), _LEVEL_FLOOR))
             - np.log(np.maximum(np.asarray(demo_peak, dtype=float), _LEVEL_FLOOR)))
    values = np.concatenate([[math.log(duration_s / demo_duration_s),
                              math.log(max(path_m, _PATH_FLOOR_M))],
                             residual, clicks[0], clicks[1], level])
    return RunEvidence(values, float(duration_s), 1e3 * float(path_m),
                       np.asarray(peak, dtype=float))


@dataclass(frozen=True)
class Unconforming:
    """Why a run is unlike the good runs: the evidence feature farthest from them.

    ``z`` is signed (above or below the good runs' mean); ``score`` and ``limit`` are
    the run's largest |z| and the model's limit for it; ``low`` / ``high`` the good
    runs' range of that feature (the same log units as ``value``)."""

    feature: str
    z: float
    score: float
    limit: float
    value: float
    low: float
    high: float
    p_value: float


@dataclass(frozen=True)
class Conformity:
    """The good runs' evidence and the limit a run's score must stay within.

    Attributes:
        names: (d,) what each evidence value is (:func:`evidence_names`).
        mean, sd: (d,) the training successes' mean and (floored) standard deviation.
        low, high: (d,) their smallest and largest values.
        held_out: (n,) each success's score against the others (leave one out).
        held_out_failed: how many of those exceeded the limit their n - 1 runs give.
        rate: the false-reject rate the limit allows.
        limit: the score beyond which a run is unlike the good runs.
    """

    names: tuple[str, ...]
    mean: np.ndarray
    sd: np.ndarray
    low: np.ndarray
    high: np.ndarray
    held_out: np.ndarray
    held_out_failed: int
    rate: float
    limit: float

    @property
    def n_runs(self) -> int:
        return len(self.held_out)

    def z(self, values: np.ndarray) -> np.ndarray:
        """Signed deviations of evidence rows (..., d) from the good runs'. (..., d)"""
        return (np.asarray(values, dtype=float) - self.mean) / self.sd

    def score(self, values: np.ndarray) -> np.ndarray:
        """The nonconformity score of evidence rows (..., d): the largest |z|. (...)"""
        return np.max(np.abs(self.z(values)), axis=-1)

    def p_value(self, score: float) -> float:
        """The chance that a good run, like the training ones, scores at least this high
        on some feature: ``min(1, d P(|T| > score / sqrt(1 + 1/n)))`` (the Bonferroni
        bound the limit is set by; below :attr:`rate` exactly beyond the limit)."""
        return _p_value(score, self.n_runs, len(self.names))

    def held_out_p(self) -> np.ndarray:
        """Each training success's :meth:`p_value` against the others (n - 1 runs). (n,)"""
        return np.array([_p_value(float(s), self.n_runs - 1, len(self.names))
                         for s in self.held_out])

    def check(self, values: np.ndarray) -> Unconforming | None:
        """The run's :class:`Unconforming` when its score exceeds the limit, else None."""
        z = self.z(values)
        k = int(np.argmax(np.abs(z)))
        score = float(abs(z[k]))
        if not score > self.limit:
            return None
        return Unconforming(self.names[k], float(z[k]), score, self.limit,
                            float(np.asarray(values)[k]), float(self.low[k]),
                            float(self.high[k]), self.p_value(score))

    def to_dict(self) -> dict[str, Any]:
        return {"names": list(self.names), "mean": self.mean.tolist(), "sd": self.sd.tolist(),
                "low": self.low.tolist(), "high": self.high.tolist(),
                "held_out": self.held_out.tolist(), "held_out_failed": self.held_out_failed,
                "rate": self.rate, "limit": self.limit}

    @classmethod
    def from_dict(cls, data: Any) -> Conformity:
        """Raises: ModelError: not what :meth:`to_dict` writes."""
        damaged = ModelError("the good runs' conformity in classifier.joblib is damaged",
                             hint="retrain: run `mapcli train` again")
        try:
            names = tuple(str(n) for n in data["names"])
            arrays = [np.asarray(data[k], dtype=float) for k in ("mean", "sd", "low", "high")]
            held_out = np.asarray(data["held_out"], dtype=float)
            failed, rate, limit = (int(data["held_out_failed"]), float(data["rate"]),
                                   float(data["limit"]))
        except (KeyError, TypeError, ValueError):
            raise damaged from None
        shapes_ok = all(a.shape == (len(names),) for a in arrays) and held_out.ndim == 1
        finite = all(np.all(np.isfinite(a)) for a in (*arrays, held_out))
        if not (shapes_ok and finite and len(held_out) >= MIN_GOOD_RUNS
                and np.all(arrays[1] > 0) and 0.0 < rate < 1.0 and limit > 0.0):
            raise damaged
        mean, sd, low, high = arrays
        return cls(names, mean, sd, low, high, held_out, failed, rate, limit)


def conformity_limit(n_runs: int, n_features: int, rate: float) -> float:
    """The score limit for ``n_runs`` good runs and ``n_features`` evidence features:
    ``sqrt(1 + 1/n) t_(n-1)`` at the two-sided tail ``rate / n_features``."""
    from mapcli.numbers import t_quantile_two_sided

    n = n_runs
    return math.sqrt(1.0 + 1.0 / n) * t_quantile_two_sided(n - 1, rate / n_features)


def fit_conformity(good: np.ndarray, names: Sequence[str], rate: float = CONFORMITY_RATE
                   ) -> Conformity | None:
    """The good runs' conformity from their evidence rows (n, d); None with fewer than
    :data:`MIN_GOOD_RUNS` runs. ``rate``: the false-reject rate allowed, in (0, 1)."""
    good = np.asarray(good, dtype=float)
    n, d = good.shape
    if n < MIN_GOOD_RUNS:
        return None
    held_out = np.empty(n)
    for i in range(n):
        others = np.delete(good, i, axis=0)
        held_out[i] = float(np.max(np.abs((good[i] - others.mean(axis=0))
                                          / _floored_sd(others))))
    failed = int(np.sum(held_out > conformity_limit(n - 1, d, rate)))
    return Conformity(tuple(names), good.mean(axis=0), _floored_sd(good), good.min(axis=0),
                      good.max(axis=0), held_out, failed, float(rate),
                      conformity_limit(n, d, rate))


def _floored_sd(rows: np.ndarray) -> np.ndarray:
    return np.maximum(rows.std(axis=0, ddof=1), SD_FLOOR)


def _p_value(score: float, n_runs: int, n_features: int) -> float:
    from mapcli.numbers import t_tail_two_sided

    tail = t_tail_two_sided(score / math.sqrt(1.0 + 1.0 / n_runs), n_runs - 1)
    return min(1.0, n_features * tail)


def run_evidence(run: Any, demo_run: Any, axes: Sequence[str],
                 transient_features: np.ndarray) -> RunEvidence:
    """:func:`evidence` of ``run`` (a :class:`~mapcli.runs.Run` aligned to ``demo_run``,
    the demo's run) on the modelled ``axes``, with the run's ``transient`` features.

    Raises:
        ValueError: the run was not aligned to a demo.
        RunError: the run or the demo has no transients (:func:`mapcli.runs.transients_of`).
    """
    from mapcli.model.axes import axis_columns
    from mapcli.runs import transients_of

    alignment = run.meta.alignment
    if alignment is None:
        raise ValueError("the run's conformity evidence needs it aligned to the demo")
    columns = list(axis_columns(tuple(axes)))
    demo_t = np.asarray(demo_run.t)
    demo_duration = float(demo_t[-1] - demo_t[0]) + float(demo_t[1] - demo_t[0])
    return evidence(transient_features, transients_of(run)[:, columns],
                    transients_of(demo_run)[:, columns], alignment.own_duration_s,
                    demo_duration, alignment.dtw_mean_cost_m,
                    np.max(np.abs(np.asarray(run.wrench)[:, columns]), axis=0),
                    np.max(np.abs(np.asarray(demo_run.wrench)[:, columns]), axis=0))


def evidence_bases(demo_run: Any, axes: Sequence[str]) -> np.ndarray:
    """What ``exp`` of each evidence value is multiplied by to give operator units for
    this demo: seconds (duration), millimetres (path), a ratio (residual), N or N·m
    per sample (rises, drops), N or N·m (level). (2 + 4 n_axes,)"""
    from mapcli.model.axes import axis_columns
    from mapcli.runs import transients_of

    columns = list(axis_columns(tuple(axes)))
    t = np.asarray(demo_run.t)
    transients = transients_of(demo_run)[:, columns]
    peak = np.max(np.abs(np.asarray(demo_run.wrench)[:, columns]), axis=0)
    return np.concatenate([[float(t[-1] - t[0]) + float(t[1] - t[0]), 1e3],
                           np.ones(len(columns)), transients[0], transients[1], peak])


_UNITS = {"fx": "N", "fy": "N", "fz": "N", "tx": "N·m", "ty": "N·m", "tz": "N·m"}


@dataclass(frozen=True)
class ConformityReason:
    """A run unlike the good runs, in operator words: the feature, the run's value and the
    good runs' range in units (``"took 2.1 s; good runs 3.4-3.9 s"``).

    Attributes:
        feature: the evidence feature (``"duration"``, ``"path"``, ``"fz level"`` ...).
        axis: the wrench axis it is of, or ``""`` (duration, path).
        direction: ``"above"`` or ``"below"`` the good runs.
        value, good_min, good_max: in :attr:`unit`.
        z, limit: its deviation in the good runs' sd, and the limit on any feature's.
    """

    feature: str
    axis: str
    direction: str
    value: float
    good_min: float
    good_max: float
    unit: str
    z: float
    limit: float
    kind = "conformity"

    @property
    def severity(self) -> float:
        return abs(self.z) / self.limit

    @property
    def text(self) -> str:
        """A sentence: what the run did against what the good runs did."""
        what = self.feature.split(" ")[-1]
        axis = self.axis.capitalize()
        more = self.direction == "above"
        rng = f"good runs {self.good_min:.3g}-{self.good_max:.3g} {self.unit}".rstrip()
        if what == "duration":
            return f"unlike the good runs: took {self.value:.3g} s; {rng}"
        if what == "path":
            return (f"unlike the good runs: path {self.value:.3g} mm from the demo's; {rng}")
        if what == "end":
            return f"unlike the good runs: ended {self.value:.2g} mm from the goal; {rng}"
        if what == "final":
            return (f"unlike the good runs: ended holding {axis} at {self.value:.3g} "
                    f"{self.unit}; {rng}")
        if what == "level":
            edge = self.good_max if more else self.good_min
            pct = abs(self.value / edge - 1.0) * 100 if edge else float("inf")
            return (f"unlike the good runs: peak {axis} {pct:.0f} % {'above' if more else 'below'}"
                    f" any good run's ({self.value:.3g} {self.unit}; {rng})")
        if what in ("rise", "drop"):
            edge = self.good_max if more else self.good_min
            factor = self.value / edge if more else edge / max(self.value, 1e-12)
            return (f"unlike the good runs: {axis} {what}s {factor:.2g}x "
                    f"{'sharper' if more else 'weaker'} than any good run's "
                    f"({self.value:.2g} {self.unit} per sample; {rng} per sample)")
        return (f"unlike the good runs: {axis} "
                + (f"strays {self.value / self.good_max:.2g}x farther from the demo's "
                   "force than any good run" if more else
                   f"follows the demo's force {self.good_min / max(self.value, 1e-12):.2g}x "
                   "closer than any good run"))

    @property
    def short(self) -> str:
        """For a table cell: ``unlike good runs: duration``."""
        return f"unlike good runs: {self.feature}"

    def to_json(self) -> dict[str, object]:
        return {"kind": self.kind, "axis": self.axis or None, "direction": self.direction,
                "t_start_s": None, "t_end_s": None, "peak_sd": None, "peak": None,
                "feature": self.feature, "value": float(f"{self.value:.4g}"),
                "good_min": float(f"{self.good_min:.4g}"),
                "good_max": float(f"{self.good_max:.4g}"), "unit": self.unit,
                "z": round(self.z, 2), "limit": round(self.limit, 2), "text": self.text}


def conformity_reason(unlike: Unconforming, names: Sequence[str], bases: np.ndarray
                      ) -> ConformityReason:
    """:class:`ConformityReason` of a check's :class:`Unconforming`, in the units of
    ``bases`` (:func:`evidence_bases`, or :meth:`mapcli.outcome.Transfer.bases` for the
    evidence across demos; residuals as the ratio of RMS residual to the demo's power)."""
    k = list(names).index(unlike.feature)
    base = float(bases[k])
    parts = unlike.feature.split(" ")
    axis = parts[0] if len(parts) == 2 else ""
    what = parts[-1]
    unit = ("s" if what == "duration" else "mm" if what in ("path", "end") else
            "" if what == "residual" else _UNITS.get(axis, ""))

    def units(value: float) -> float:
        if what == "final":  # a signed share of the good runs' peak (mapcli.outcome)
            return base * value
        if what == "end":  # ln of metres plus the outcome's floor, shown in mm
            return base * (math.exp(value) - END_FLOOR_M)
        return base * math.exp(value)

    return ConformityReason(unlike.feature, axis, "above" if unlike.z > 0 else "below",
                            units(unlike.value), units(unlike.low), units(unlike.high), unit,
                            unlike.z, unlike.limit)
