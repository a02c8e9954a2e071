"""Why a run looks the way it does: where it left the success band, and clicks unlike
the good runs'.

Two kinds of reason, two records: a :class:`SpanReason` is a stretch of time on one
axis where the run's step-averaged wrench left its band; a :class:`TransientReason`
has no time span: on one axis the run's sudden rises or drops
(:attr:`~mapcli.runs.Run.transients`, the mean of the 5 largest sample-to-sample
changes of the logged wrench: a snap's click) were well outside what the training
successes did (:class:`TransientRange`). :data:`Reason` is either, or the conformity
check's :class:`~mapcli.conformity.ConformityReason`.

**Spans.** The band a run is judged against (:func:`judging_band`) starts from the demo
GP's posterior predictive distribution of a new measurement, noise included, at the
RUN's own goal-relative inputs (the run DTW-aligned onto the demo's time steps): per
axis k, ``mu_k(x) = K_*^T K^-1 w_k`` and ``v_k(x) = var f_k(x) + sigma2_k``
(:meth:`~mapcli.model.gp.WrenchModel.predict` with ``noise=True``). It follows the
pose, not the clock. With the training successes' residual band
(:class:`~mapcli.band.SuccessBand`, ``m`` and ``V`` per step and axis) the band is
``mean = mu + m``, ``sd = sqrt(V + v)``: how good runs actually strayed from the demo;
without one, ``mean = mu``, ``sd = sqrt(v)``, and a reason only says "here the run
departs from the demonstration".

:func:`find_reasons` turns a band and the run's wrench into :class:`SpanReason` records:
per axis, the stretches of steps where ``z = (w - mean) / sd`` is beyond ``+-z`` (above
and below apart) and ``|w - mean|`` beyond a floor (:data:`REASON_FLOOR_SHARE` of the
demo's range on that axis), one-step gaps bridged, stretches shorter than ``min_steps``
dropped, ordered by severity (the area beyond the threshold, in sd·s). Times are on the
band's clock: the demonstration's time steps the run was aligned onto.

**Transients.** ``train`` keeps, per live axis, the smallest and largest rise ``R_k`` and
drop ``D_k`` of its successes (:func:`transient_range`), relative to the demo it trained
against (another demo, pressed harder or softer, moves its runs' clicks with it;
``assess`` scales the range back with :meth:`TransientRange.in_units_of`).
:func:`find_transient_reasons` flags a run's ``R_k`` or ``D_k`` beyond that range by more
than the range's own width on a log scale (:data:`TRANSIENT_MARGIN`) and at least
:data:`TRANSIENT_MIN_FACTOR`; fewer than :data:`TRANSIENT_MIN_GOOD` successes give none.
The min and max, not a quantile range: with 8-20 successes a robust range would drop the
very runs that show how far good clicks go, and the reason quotes the range so an
operator can check it.

**Order.** Transient reasons first (the farthest outside first), then the spans by
severity: a transient reason is the rarer on a good run for nearly as many failures.

**The click guard.** A run whose drop on the push axis (the force axis the good runs
press hardest along: where the snap shows) is weaker than every good run's by more than
:data:`CLICK_GUARD_MARGIN` times the range's log width (and at least
:data:`TRANSIENT_MIN_FACTOR`) is failed (:func:`weak_click`, a check of
:mod:`mapcli.verdict`): a missing or weak snap is how a part that did not latch shows,
and Naive Bayes weighs that one feature no more than seventeen others.

Every default here was measured on the tuning logs only; the numbers, and the commands
that give them, are in docs/method.md ("Reasons and the click guard, measured").
Nothing here prints.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from mapcli.band import SuccessBand
from mapcli.conformity import ConformityReason
from mapcli.errors import FitError, ModelError
from mapcli.features import TRANSIENT_FLOOR
from mapcli.model.axes import AXES
from mapcli.model.gp import WrenchModel
from mapcli.model.kernel import embed_inputs
from mapcli.model.numerics import single_threaded_blas

REASON_Z = 3.0
"""A step is outside the band where ``|w - mean| > REASON_Z * sd``."""

REASON_MIN_STEPS = 3
"""Stretches outside the band shorter than this many steps (after bridging) are blips."""

REASON_FLOOR_SHARE = 0.05
"""The band's half-width is at least this share of the demo's range on that axis."""

DISPLAY = dict(zip(AXES, ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz"), strict=True))
UNIT = dict(zip(AXES, ("N", "N", "N", "N·m", "N·m", "N·m"), strict=True))


@dataclass(frozen=True)
class Band:
    """Where a run's measured wrench is expected to lie, per step and axis.

    Attributes:
        t: ndarray of shape (N,), seconds of the run's time steps.
        mean: ndarray of shape (N, n_axes), expected wrench (N, N·m).
        sd: ndarray of shape (N, n_axes), > 0, the spread of a measurement about ``mean``.
        axes: the axes, one per column, a subsequence of :data:`~mapcli.model.axes.AXES`.
        floor: ndarray of shape (n_axes,), the least half-width of the band (N, N·m),
            or None for none.
    """

    t: np.ndarray
    mean: np.ndarray
    sd: np.ndarray
    axes: tuple[str, ...]
    floor: np.ndarray | None = None

    def z(self, wrench: np.ndarray) -> np.ndarray:
        """Standardised residual ``(wrench - mean) / sd``, shape (N, n_axes)."""
        return (np.asarray(wrench, dtype=float) - self.mean) / self.sd

    def half_width(self, z: float = REASON_Z) -> np.ndarray:
        """``max(z sd, floor)``, shape (N, n_axes): how far from ``mean`` is still inside."""
        width = z * self.sd
        return width if self.floor is None else np.maximum(width, self.floor)

    def outside(self, wrench: np.ndarray, z: float = REASON_Z) -> np.ndarray:
        """Steps outside the band, shape (N, n_axes) bool."""
        return np.asarray(np.abs(np.asarray(wrench, dtype=float) - self.mean)
                          > self.half_width(z))


@dataclass(frozen=True)
class SpanReason:
    """One stretch of time in which a run left the band on one axis.

    Attributes:
        axis: the axis (``"tz"``), one of the band's axes.
        direction: ``"above"`` or ``"below"`` the band.
        t_start, t_end: first and last step of the stretch, seconds.
        peak_sd: the largest excursion, signed, in sd units (``z`` at that step).
        peak: the same step's ``w - mean``, signed, in N or N·m.
        severity: ``sum (|z| - threshold) dt`` over the stretch, sd·s: what orders reasons.
    """

    axis: str
    direction: str
    t_start: float
    t_end: float
    peak_sd: float
    peak: float
    severity: float
    kind: ClassVar[str] = "span"

    @property
    def unit(self) -> str:
        return UNIT.get(self.axis, "")

    @property
    def text(self) -> str:
        """``Tz below the success band 4.3-5.1 s (peak 3.2 sd, -0.41 N·m)``."""
        return (f"{DISPLAY.get(self.axis, self.axis)} {self.direction} the success band "
                f"{self.t_start:.1f}-{self.t_end:.1f} s (peak {abs(self.peak_sd):.1f} sd, "
                f"{self.peak:+.3g} {self.unit})")

    @property
    def short(self) -> str:
        """``Tz low 4.3-5.1 s``: for a table cell."""
        word = "high" if self.direction == "above" else "low"
        return (f"{DISPLAY.get(self.axis, self.axis)} {word} "
                f"{self.t_start:.1f}-{self.t_end:.1f} s")

    def to_json(self) -> dict[str, object]:
        return {"kind": self.kind, "axis": self.axis, "direction": self.direction,
                "t_start_s": round(self.t_start, 3), "t_end_s": round(self.t_end, 3),
                "peak_sd": round(self.peak_sd, 3), "peak": float(f"{self.peak:.4g}"),
                "unit": self.unit, "text": self.text}


TRANSIENT_MARGIN = 1.0
"""A rise or drop is unlike the good runs' when it is beyond their range by more than
this many times the range's width on a log scale (``ln hi - ln lo``)."""

TRANSIENT_MIN_FACTOR = 1.1
"""... and at least this factor beyond the range's bound (a range of equal values)."""

TRANSIENT_MIN_GOOD = 8
"""A range of fewer training successes than this gives no transient reasons."""

CLICK_GUARD_MIN_GOOD = 5
"""The click guard bites from this many training successes, as the conformity check does
(:data:`mapcli.conformity.MIN_GOOD_RUNS`): its margin already widens with the spread of
few runs. Chosen on the tuning logs: from 8, it left every ``modes`` split (5-7 good
runs) unguarded (docs/method.md, the click guard). The reasons' lists keep
:data:`TRANSIENT_MIN_GOOD`."""

CLICK_GUARD_MARGIN = 0.5
"""A drop on the push axis weaker than the good runs' by more than this many times their
range's log width fails the run for review (:func:`weak_click`), against the station's
own demo and another demo alike. Chosen on the tuning logs (docs/method.md, the click
guard): every axis's rises and drops at 1.5 let 7.3 % of unseen failure modes pass; the
push axis's drop alone at 0.5, 4.7 %, with fewer good runs failed."""

CHANGES = ("rise", "drop")
"""The rows of a run's transients (:attr:`~mapcli.runs.Run.transients`)."""

_WORDS = {("rise", "below"): ("rises gentler", "rises gentle"),
          ("rise", "above"): ("rises sharper", "rises sharp"),
          ("drop", "below"): ("drops weaker", "drops weak"),
          ("drop", "above"): ("drops sharper", "drops sharp")}


@dataclass(frozen=True)
class TransientReason:
    """On one axis, the run's sudden rises or drops were unlike the good runs'.

    No time span: a transient is the mean of the 5 largest sample-to-sample changes of
    the logged wrench over the whole run window (:func:`mapcli.runs.wrench_transients`).

    Attributes:
        axis: the axis (``"fz"``).
        change: ``"rise"`` or ``"drop"`` (of the value as logged, sign included).
        direction: ``"above"`` or ``"below"`` the good runs' range.
        value: the run's mean of its largest rises (or drops, as magnitudes), N or N·m
            per sample.
        good_min, good_max: the training successes' range of the same, N or N·m.
        severity: how far outside, ``value / good_max`` or ``good_min / value`` (> 1;
            inf for a run with none at all): what orders transient reasons.
    """

    axis: str
    change: str
    direction: str
    value: float
    good_min: float
    good_max: float
    severity: float
    kind: ClassVar[str] = "transient"

    @property
    def unit(self) -> str:
        return UNIT.get(self.axis, "")

    @property
    def text(self) -> str:
        """``Fz drops weaker than good runs (largest 0.4 vs 0.88-1.4 N)``: the run's
        value against the good runs' range, two digits (the report's banner line is short;
        the JSON has the values)."""
        words = _WORDS[(self.change, self.direction)][0]
        return (f"{DISPLAY.get(self.axis, self.axis)} {words} than good runs "
                f"(largest {self.value:.2g} vs {self.good_min:.2g}-{self.good_max:.2g} "
                f"{self.unit})")

    @property
    def short(self) -> str:
        """``Fz drops weak``: for a table cell."""
        return f"{DISPLAY.get(self.axis, self.axis)} {_WORDS[(self.change, self.direction)][1]}"

    def to_json(self) -> dict[str, object]:
        """The span reason's keys (``t_start_s``, ``t_end_s``, ``peak_sd``, ``peak`` null)
        and ``change``, ``value``, ``good_min``, ``good_max``."""
        return {"kind": self.kind, "axis": self.axis, "direction": self.direction,
                "t_start_s": None, "t_end_s": None, "peak_sd": None, "peak": None,
                "change": self.change, "value": float(f"{self.value:.4g}"),
                "good_min": float(f"{self.good_min:.4g}"),
                "good_max": float(f"{self.good_max:.4g}"), "unit": self.unit,
                "text": self.text}


Reason = SpanReason | TransientReason | ConformityReason
"""A reason of either kind: both have ``kind``, ``axis``, ``direction``, ``text``,
``short``, ``severity`` and ``to_json()``; only a :class:`SpanReason` has a time span."""


@dataclass(frozen=True)
class TransientRange:
    """The training successes' sudden rises and drops, per axis: their smallest and largest.

    Attributes:
        axes: the axes, one per column, a subsequence of :data:`~mapcli.model.axes.AXES`.
        lo, hi: ndarray of shape (2, n_axes), >= 0, lo <= hi: row 0 the rises, row 1 the
            drops (:data:`CHANGES`), N or N·m per sample.
        n_success: how many successes the range is of.
    """

    axes: tuple[str, ...]
    lo: np.ndarray
    hi: np.ndarray
    n_success: int
    relative: bool = False
    """True: ``lo`` and ``hi`` are ratios to the demo's own rises and drops (what
    ``train`` keeps); False: N or N·m (:meth:`in_units_of` gives those)."""

    def in_units_of(self, demo_transients: np.ndarray) -> TransientRange:
        """The range in newtons for a demo whose rises and drops are ``demo_transients``
        (2, n_axes) on :attr:`axes`; a range already in newtons is returned as is."""
        if not self.relative:
            return self
        scale = np.maximum(np.asarray(demo_transients, dtype=float), TRANSIENT_FLOOR)
        return replace(self, lo=self.lo * scale, hi=self.hi * scale, relative=False)

    def to_dict(self) -> dict[str, Any]:
        """Plain arrays, strings, an int and a bool: model data the restricted joblib
        loader accepts."""
        return {"axes": list(self.axes), "lo": np.asarray(self.lo, dtype=float),
                "hi": np.asarray(self.hi, dtype=float), "n_success": int(self.n_success),
                "relative": bool(self.relative)}

    @classmethod
    def from_dict(cls, data: Any) -> TransientRange:
        """Inverse of :meth:`to_dict`.

        Raises:
            ModelError: missing keys, wrong shapes, negative, non-finite or crossed values.
        """
        damaged = ("the good runs' transient range in classifier.joblib is damaged "
                   "(wrong shapes or values); retrain the model")
        try:
            found = cls(axes=tuple(str(a) for a in data["axes"]),
                        lo=np.asarray(data["lo"], dtype=float),
                        hi=np.asarray(data["hi"], dtype=float),
                        n_success=int(data["n_success"]),
                        relative=bool(data.get("relative", False)))
        except (KeyError, TypeError, ValueError, AttributeError):
            raise ModelError(damaged) from None
        shape = (len(CHANGES), len(found.axes))
        if (found.lo.shape != shape or found.hi.shape != shape or not found.axes
                or not set(found.axes) <= set(AXES)
                or not np.all(np.isfinite(found.lo)) or not np.all(np.isfinite(found.hi))
                or np.any(found.lo < 0.0) or np.any(found.hi < found.lo)
                or found.n_success < 1):
            raise ModelError(damaged)
        return found


def transient_range(transients: np.ndarray, axes: tuple[str, ...], *,
                    relative: bool = False) -> TransientRange:
    """The range of the training successes' transients.

    Args:
        transients: ndarray of shape (n_success, 2, n_axes), each success's
            :attr:`~mapcli.runs.Run.transients` on ``axes`` (``relative``: divided by
            its demo's, :func:`relative_transients`).
        axes: the axes of the last dimension.
    """
    values = np.asarray(transients, dtype=float)
    if values.ndim != 3 or values.shape[0] < 1 or values.shape[1:] != (len(CHANGES), len(axes)):
        raise FitError(f"transients of shape {values.shape} are not (n_success, 2, "
                       f"{len(axes)})")
    return TransientRange(tuple(axes), values.min(axis=0), values.max(axis=0),
                          int(values.shape[0]), relative)



def relative_transients(run_transients: np.ndarray, demo_transients: np.ndarray
                        ) -> np.ndarray:
    """A run's rises and drops as ratios to its demo's, both (2, n_axes), each at least
    :data:`TRANSIENT_FLOOR`. (2, n_axes)"""
    return (np.maximum(np.asarray(run_transients, dtype=float), TRANSIENT_FLOOR)
            / np.maximum(np.asarray(demo_transients, dtype=float), TRANSIENT_FLOOR))


def weak_click(good: TransientRange, transients: np.ndarray, push: int
               ) -> TransientReason | None:
    """The click guard: the run's drop on axis ``push`` (a column of ``good``: the push
    axis, where the snap shows) below the good runs' range by more than
    :data:`CLICK_GUARD_MARGIN` times its log width (at least
    :data:`TRANSIENT_MIN_FACTOR`), or None; never from fewer than
    :data:`CLICK_GUARD_MIN_GOOD` successes. ``transients`` (2, n_axes) in the range's
    units. Rises and the other axes' drops are left to the reasons and the classifier:
    judged at this margin they failed more good runs than unseen failures they caught
    (docs/method.md, the click guard)."""
    if good.n_success < CLICK_GUARD_MIN_GOOD:
        return None
    values = _checked_shape(good, transients)
    one = replace(good, axes=(good.axes[push],), lo=good.lo[:, [push]], hi=good.hi[:, [push]])
    return next((r for r in find_transient_reasons(one, values[:, [push]],
                                                   margin=CLICK_GUARD_MARGIN,
                                                   min_good=CLICK_GUARD_MIN_GOOD)
                 if r.change == "drop" and r.direction == "below"), None)


def find_transient_reasons(good: TransientRange, transients: np.ndarray, *,
                           margin: float = TRANSIENT_MARGIN,
                           min_factor: float = TRANSIENT_MIN_FACTOR,
                           min_good: int = TRANSIENT_MIN_GOOD
                           ) -> tuple[TransientReason, ...]:
    """The rises and drops of a run well outside the good runs' range, farthest first.

    Args:
        good: the training successes' range.
        transients: ndarray of shape (2, n_axes), the run's on ``good.axes``.
        margin: beyond the range by more than this many times its log width.
        min_factor: and by at least this factor.
        min_good: none from a range of fewer successes.

    Returns:
        The reasons, by decreasing severity (ties: rises before drops, then axis order).
    """
    if good.n_success < min_good:
        return ()
    values = _checked_shape(good, transients)
    lo, hi, factor = _range_factors(good, margin, min_factor)
    reasons: list[TransientReason] = []
    for c, change in enumerate(CHANGES):
        for k, axis in enumerate(good.axes):
            value = float(values[c, k])
            if value > hi[c, k] * factor[c, k]:
                direction, severity = "above", value / hi[c, k]
            elif value * factor[c, k] < lo[c, k]:
                direction = "below"
                severity = lo[c, k] / value if value > 0.0 else float("inf")
            else:
                continue
            reasons.append(TransientReason(axis, change, direction, value,
                                           float(good.lo[c, k]), float(good.hi[c, k]),
                                           float(severity)))
    order = sorted(range(len(reasons)), key=lambda i: (-reasons[i].severity, i))
    return tuple(reasons[i] for i in order)


def _checked_shape(good: TransientRange, transients: np.ndarray) -> np.ndarray:
    """``transients`` as floats, of the range's shape (2, n_axes).

    Raises:
        FitError: another shape (a run against a demo of other axes).
    """
    values = np.asarray(transients, dtype=float)
    if values.shape != good.lo.shape:
        raise FitError(f"transients of shape {values.shape} cannot be judged against a range "
                       f"of shape {good.lo.shape}; retrain against this demo")
    return values


def _range_factors(good: TransientRange, margin: float, min_factor: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The range's ends and the factor beyond them that counts (2, n_axes) each."""
    tiny = 1e-12  # a range touching 0 has an infinite log width: nothing is below it
    lo, hi = np.maximum(good.lo, tiny), np.maximum(good.hi, tiny)
    return lo, hi, np.maximum((hi / lo) ** margin, min_factor)


def click_limit(good: TransientRange, push: int) -> float | None:
    """The click guard's line (:func:`weak_click`): a run whose drop on axis ``push`` is
    below this is failed for review, in the range's units; None when the range is of
    fewer than :data:`CLICK_GUARD_MIN_GOOD` successes (no guard)."""
    if good.n_success < CLICK_GUARD_MIN_GOOD:
        return None
    lo, _, factor = _range_factors(good, CLICK_GUARD_MARGIN, TRANSIENT_MIN_FACTOR)
    drop = CHANGES.index("drop")
    return float(lo[drop, push] / factor[drop, push])


def click_guard_summary(good: TransientRange, demo: str, push: int) -> dict[str, Any] | None:
    """What ``mapcli info`` shows of the click guard, for the manifest (plain JSON): the
    push axis, the line below which its drop fails a run for review and the good runs'
    range, in N for ``demo``; None without a guard (:func:`click_limit`).

    Args:
        good: the range in newtons (:meth:`TransientRange.in_units_of` ``demo``'s).
        push: the push axis's column in ``good``.
    """
    limit = click_limit(good, push)
    if limit is None or good.relative:
        return None
    drop = CHANGES.index("drop")
    return {"demo": demo, "n_success": int(good.n_success), "axis": good.axes[push],
            "drop_below": limit, "drop_lo": float(good.lo[drop, push]),
            "drop_hi": float(good.hi[drop, push])}


def ordered(spans: tuple[SpanReason, ...], transients: tuple[TransientReason, ...] = ()
            ) -> tuple[Reason, ...]:
    """All of a run's reasons in the order they are shown: the transient ones first, then
    the spans (each as found: most severe first); see the module notes."""
    return (*transients, *spans)


def judging_band(model: WrenchModel, t: np.ndarray, position: np.ndarray,
                 orientation: np.ndarray, success: SuccessBand | None = None) -> Band:
    """The band a run is judged against: the demo GP's predictive at the run's inputs,
    shifted and widened by the training successes' residual band when there is one.

    With ``success`` (:class:`~mapcli.band.SuccessBand`, ``m`` and ``V`` per step and
    axis): ``mean = mu + m`` and ``sd = sqrt(V + v_pred)``, the band the ``band``
    feature standardises by; without: ``mean = mu``, ``sd = sqrt(v_pred)``.

    Args:
        model: the demo's fitted :class:`~mapcli.model.gp.WrenchModel`.
        t: ndarray of shape (N,), the run's time steps, seconds (aligned onto the demo).
        position: ndarray of shape (N, 3), the run's goal-relative position, metres.
        orientation: ndarray of shape (N, 4), the run's goal-relative quaternions.
        success: the success band, (N, n_axes) on the model's axes, or None.

    Returns:
        A :class:`Band` on the model's axes, floored at :data:`REASON_FLOOR_SHARE` of
        the demo's range per axis.
    """
    inputs = embed_inputs(t, position, orientation, model.scaling)
    n = inputs.shape[0]
    mean = np.empty((n, len(model.axes)))
    sd = np.empty((n, len(model.axes)))
    with single_threaded_blas():  # reproducible bits, as everywhere else
        for k in range(len(model.axes)):
            mean[:, k], sd[:, k] = model.predict(inputs, k, return_std=True, noise=True)
    if success is not None:
        if success.mean.shape != mean.shape:
            raise FitError(f"a success band of shape {success.mean.shape} cannot judge a run "
                           f"of shape {mean.shape} (steps, axes); retrain against this demo")
        mean = mean + success.mean
        sd = np.sqrt(success.var + sd ** 2)
    floor = REASON_FLOOR_SHARE * np.ptp(np.asarray(model.wrench, dtype=float), axis=0)
    return Band(np.asarray(t, dtype=float), mean, sd, model.axis_names, floor)


def find_reasons(band: Band, wrench: np.ndarray, *, z: float = REASON_Z,
                 min_steps: int = REASON_MIN_STEPS) -> tuple[SpanReason, ...]:
    """The stretches where ``wrench`` leaves ``band``, most severe first.

    Args:
        band: the band (N steps, n_axes).
        wrench: ndarray of shape (N, n_axes), the measured wrench on the band's axes.
        z: threshold in sd units.
        min_steps: shortest stretch kept, in steps (after one-step gaps are bridged).

    Returns:
        The reasons, by decreasing severity (ties: larger peak first, then axis order).
    """
    wrench = np.asarray(wrench, dtype=float)
    scores = band.z(wrench)
    outside = band.outside(wrench, z)
    t = band.t
    dt = np.gradient(t) if t.size > 1 else np.ones_like(t)
    reasons = []
    for k, axis in enumerate(band.axes):
        for direction, sign in (("above", 1.0), ("below", -1.0)):
            signed = sign * scores[:, k]
            for start, stop in _stretches(outside[:, k] & (signed > 0), min_steps):
                part = slice(start, stop)
                peak = start + int(np.argmax(signed[part]))
                reasons.append(SpanReason(
                    axis=axis, direction=direction, t_start=float(t[start]),
                    t_end=float(t[stop - 1]), peak_sd=float(scores[peak, k]),
                    peak=float(wrench[peak, k] - band.mean[peak, k]),
                    severity=float(np.sum((signed[part] - z).clip(min=0) * dt[part]))))
    # A floored step can be outside with |z| < z: its severity share is then 0, and the
    # stretch still ranks by its peak among equals.
    order = sorted(range(len(reasons)), key=lambda i: (-reasons[i].severity,
                                                       -abs(reasons[i].peak_sd), i))
    return tuple(reasons[i] for i in order)


def _stretches(outside: np.ndarray, min_steps: int) -> list[tuple[int, int]]:
    """``[start, stop)`` of the runs of True in ``outside`` (N,), one-step gaps bridged,
    at least ``min_steps`` long."""
    bridged = outside.copy()
    if outside.size >= 3:  # a lone inside step between two outside ones is outside
        bridged[1:-1] |= outside[:-2] & outside[2:]
    edges = np.diff(np.concatenate(([0], bridged.astype(np.int8), [0])))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(int(a), int(b)) for a, b in zip(starts, stops, strict=True)
            if b - a >= max(min_steps, 1)]
