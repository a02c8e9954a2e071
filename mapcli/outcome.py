"""The outcome of a run, and the classifier that judges runs of another demonstration.

The classifier's features and the conformity evidence are measured against the demo
the runs were recorded against, and carry its idiosyncrasies: the human pushes with
their own force, the robot with its own, so a run's residual against a re-taught demo
moves by several good-run standard deviations (docs/method.md, "Demo transfer"). What a
run *ends* with does not depend on who taught it:

* **Outcome** (:func:`outcome_of`): where the tool ended, ``ln`` of its distance to the
  goal (the commanded fixture pose), and the wrench it ended with: the mean over the
  last :data:`OUTCOME_SHARE` of the run's steps, per modelled axis (N, N·m). A jammed
  part stops short of the goal; a seated snap or screw ends holding its own force.
* **Transfer** (:func:`fit_transfer`): ``train`` fits a second Naive Bayes on the
  training runs' outcomes (the seed's maximum-likelihood variances) and keeps the good
  runs' clicks on the push axis as shares of their own push, and their conformity on the
  outcome, duration and path (which judges only a good-only model's runs of another
  demo: with a classifier it failed more good runs than it caught failures). ``assess``
  against a demo the classifier was not trained against judges by these
  (:func:`mapcli.verdict.transfer_checks`) instead of by features that move with the
  demo.

Nothing here prints; the verdict composes these as it composes the station's own
(:mod:`mapcli.verdict`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mapcli.conformity import END_FLOOR_M, Conformity, fit_conformity
from mapcli.errors import ModelError

OUTCOME_KIND = "outcome"
"""The ``feature_kind`` of an assessment judged by the transfer classifier."""

OUTCOME_SHARE = 0.08
"""The share of the run's (aligned) steps at its end whose mean wrench is the wrench it
ended with (docs/method.md: 4-15 % measured alike on the tuning seeds)."""


def outcome_names(axes: Sequence[str]) -> tuple[str, ...]:
    """The name of each value of :func:`outcome_of` for the modelled ``axes``."""
    from mapcli.features import feature_names

    return feature_names(OUTCOME_KIND, axes)


def transfer_names(axes: Sequence[str]) -> tuple[str, ...]:
    """The name of each value of :meth:`Transfer.evidence`."""
    return ("end", "duration", "path", *(f"{a} final" for a in axes))


@dataclass(frozen=True)
class Outcome:
    """How a run ended.

    Attributes:
        values: (1 + n_axes,) ``ln`` of the distance to the goal (m, plus
            :data:`END_FLOOR_M`), then the final wrench per axis (N, N·m).
        peak: (n_axes,) the run's peak |wrench| per axis (step means), N, N·m.
    """

    values: np.ndarray
    peak: np.ndarray

    @property
    def end_mm(self) -> float:
        return 1e3 * (math.exp(float(self.values[0])) - END_FLOOR_M)


def outcome_of(run: Any, columns: Sequence[int]) -> Outcome:
    """The :class:`Outcome` of a run (a :class:`~mapcli.runs.Run`, aligned to its demo
    or not) on the wrench ``columns`` of the modelled axes."""
    position = np.asarray(run.position, dtype=float)
    wrench = np.asarray(run.wrench, dtype=float)[:, list(columns)]
    tail = max(1, math.ceil(OUTCOME_SHARE * len(wrench)))
    end = math.log(float(np.linalg.norm(position[-1])) + END_FLOOR_M)
    return Outcome(np.concatenate([[end], wrench[-tail:].mean(axis=0)]),
                   np.max(np.abs(wrench), axis=0))


@dataclass(frozen=True)
class Transfer:
    """What judges runs of a demo the classifier was not trained against.

    Attributes:
        naive_bayes: a :class:`~mapcli.classifier.NaiveBayes` on :func:`outcome_of`'s
            values, or None (training runs of one class).
        conformity: the good runs' conformity on :meth:`evidence`, or None (too few).
        scale: (n_axes,) the good runs' mean peak |wrench|: the final wrench is compared
            as a share of it (so the conformity's sd floor is 5 % of a good run's peak).
        clicks: the good runs' rises and drops on the push axis as shares of their own
            peak there (a :class:`~mapcli.reasons.TransientRange` of that one axis,
            ``relative``), or None: a click is judged against the push that made it,
            which another demo's runs share.
        push: the index, among the modelled axes, of the push axis: the force axis the
            good runs press hardest along (the insertion; the torque axes' clicks moved
            with the controller on real logs, docs/method.md).
    """

    naive_bayes: Any
    conformity: Conformity | None
    scale: np.ndarray
    clicks: Any = None
    push: int = 0

    def clicks_for(self, peak: np.ndarray) -> Any:
        """The good runs' rises and drops on the push axis (a
        :class:`~mapcli.reasons.TransientRange` kept as shares of each run's peak there)
        in N for a run of ``peak`` (n_axes,) |wrench|: what its own clicks on that axis
        are compared with; None without a range."""
        if self.clicks is None:
            return None
        at = float(np.asarray(peak, dtype=float)[self.push])
        return self.clicks.in_units_of(np.full((2, 1), at))

    @property
    def conformity_applies(self) -> bool:
        """The good runs' conformity judges another demo's runs only in a good-only model,
        where it is the only judge: with a classifier it cost more good runs than the
        failures it caught (docs/method.md, "Demo transfer")."""
        return self.naive_bayes is None and self.conformity is not None

    def evidence(self, outcome: np.ndarray, conformity_evidence: np.ndarray) -> np.ndarray:
        """The conformity evidence across demos (:func:`transfer_names`): the outcome's end,
        the run's duration and path from its demo-relative conformity evidence
        (:func:`mapcli.conformity.evidence`), the final wrench as a share of
        :attr:`scale`. (3 + n_axes,)"""
        outcome = np.asarray(outcome, dtype=float)
        conf = np.asarray(conformity_evidence, dtype=float)
        return np.concatenate([outcome[:1], conf[:2], outcome[1:] / self.scale])

    def bases(self, demo_bases: np.ndarray) -> np.ndarray:
        """What turns :meth:`evidence` into operator units against a demo whose evidence
        bases are ``demo_bases`` (:func:`mapcli.conformity.evidence_bases`: its duration
        and path units come first), for :func:`mapcli.conformity.conformity_reason`."""
        return np.concatenate([[1e3], np.asarray(demo_bases, dtype=float)[:2], self.scale])

    def to_dict(self) -> dict[str, Any]:
        return {"naive_bayes": None if self.naive_bayes is None else self.naive_bayes.to_dict(),
                "conformity": None if self.conformity is None else self.conformity.to_dict(),
                "scale": [float(v) for v in self.scale],
                "clicks": None if self.clicks is None else self.clicks.to_dict(),
                "push": int(self.push)}

    @classmethod
    def from_dict(cls, data: Any) -> Transfer:
        """Raises: ModelError: not what :meth:`to_dict` writes."""
        from mapcli.classifier import NaiveBayes
        from mapcli.reasons import TransientRange

        damaged = ModelError("the transfer classifier in classifier.joblib is damaged",
                             hint="retrain: run `mapcli train` again")
        try:
            nb = (None if data["naive_bayes"] is None
                  else NaiveBayes.from_dict(data["naive_bayes"]))
            conformity = (None if data["conformity"] is None
                          else Conformity.from_dict(data["conformity"]))
            scale = np.asarray(data["scale"], dtype=float)
            clicks = (None if data["clicks"] is None
                      else TransientRange.from_dict(data["clicks"]))
            push = int(data["push"])
        except (ModelError, KeyError, TypeError, ValueError, AttributeError):
            raise damaged from None
        if (scale.ndim != 1 or not np.all(np.isfinite(scale)) or np.any(scale <= 0)
                or not 0 <= push < len(scale) or (clicks is not None and len(clicks.axes) != 1)):
            raise damaged
        return cls(nb, conformity, scale, clicks, push)


def good_peaks(peaks: np.ndarray, good: np.ndarray) -> np.ndarray:
    """The good runs' mean peak |wrench| per axis (every run's when none is good), at
    least 1e-6: ``peaks`` (n, n_axes), ``good`` (n,) bool. (n_axes,)"""
    peaks = np.asarray(peaks, dtype=float)
    good = np.asarray(good, dtype=bool)
    return np.maximum(peaks[good].mean(axis=0) if good.any() else peaks.mean(axis=0), 1e-6)


def push_axis(scale: np.ndarray, axes: Sequence[str]) -> int:
    """The push axis: the index of the force axis (a name starting with ``f``; any axis
    when none is) of the largest ``scale`` (n_axes,), the good runs' mean peak
    (:func:`good_peaks`): the insertion, where a snap's click shows."""
    forces = [k for k, a in enumerate(axes) if str(a).startswith("f")] or list(range(len(axes)))
    return max(forces, key=lambda k: float(scale[k]))


def fit_transfer(outcomes: np.ndarray, peaks: np.ndarray, conformity_evidence: np.ndarray,
                 labels: Sequence[str], axes: Sequence[str], rate: float,
                 transients: np.ndarray | None = None) -> Transfer:
    """The :class:`Transfer` of training runs: ``outcomes`` (n, 1 + n_axes) and ``peaks``
    (n, n_axes) of :func:`outcome_of`, ``conformity_evidence`` (n, 2 + 4 n_axes), their
    ``labels``; ``rate`` the conformity's false-reject rate; ``transients`` (n, 2, n_axes)
    the runs' rises and drops in N or N·m (None: no click range)."""
    from mapcli.classifier import fit_naive_bayes
    from mapcli.labels import SUCCESS
    from mapcli.reasons import transient_range

    outcomes = np.asarray(outcomes, dtype=float)
    good = np.asarray(labels) == SUCCESS
    nb = (fit_naive_bayes(outcomes, list(labels)) if 0 < good.sum() < len(good) else None)
    peaks = np.asarray(peaks, dtype=float)
    scale = good_peaks(peaks, good)
    push = push_axis(scale, axes)
    clicks = None
    if transients is not None and good.any():
        shares = (np.asarray(transients, dtype=float)[good][:, :, [push]]
                  / np.maximum(peaks[good][:, [push]], 1e-6)[:, None, :])
        clicks = transient_range(shares, (str(axes[push]),), relative=True)
    transfer = Transfer(nb, None, scale, clicks, push)
    rows = np.array([transfer.evidence(o, c) for o, c in
                     zip(outcomes[good], np.asarray(conformity_evidence)[good], strict=True)])
    conformity = (fit_conformity(rows, transfer_names(axes), rate) if len(rows) else None)
    return Transfer(nb, conformity, scale, clicks, push)
