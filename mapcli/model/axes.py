"""The six wrench axes, and which of them carry signal.

A GP cannot be fitted to an axis that never varies (a 3-axis force sensor's
torques, published as 0). :func:`live_axes` finds the axes that carry signal
(:func:`is_constant`, :data:`CONSTANT_TOLERANCE`); the station fits a demo's live
axes only and every run on the same axes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mapcli.errors import FitError

AXES: tuple[str, ...] = ("fx", "fy", "fz", "tx", "ty", "tz")
"""Wrench axes in column order of a wrench array: forces (N), then torques (N m)."""

CONSTANT_TOLERANCE = 1e-9
"""An axis is constant when ``max_n |w_n - w_0| <= CONSTANT_TOLERANCE * max(1, |w_0|)``:
a million times below the resolution of any F/T sensor (~1e-3 N), so only a channel
that is published as one fixed number (a 3-axis sensor's torques, a dead channel) is
caught, up to the rounding of resampling."""


def is_constant(w: np.ndarray) -> bool:
    """True if the values (N,) do not vary beyond :data:`CONSTANT_TOLERANCE`.

    Non-finite values are not constant (they are reported as non-finite elsewhere).
    """
    w = np.asarray(w, dtype=float)
    if w.size == 0:
        return True
    x0 = float(w[0])
    return bool(np.max(np.abs(w - x0)) <= CONSTANT_TOLERANCE * max(1.0, abs(x0)))


def live_axes(wrench: np.ndarray) -> tuple[str, ...]:
    """The axes of a wrench (N, 6) that carry signal, i.e. are not :func:`is_constant`.

    Raises:
        FitError: mis-shaped wrench, or every axis constant.
    """
    wrench = np.asarray(wrench, dtype=float)
    if wrench.ndim != 2 or wrench.shape[1] != len(AXES):
        raise FitError(f"wrench of shape {wrench.shape}; expected (N, 6)")
    live = tuple(axis for k, axis in enumerate(AXES) if not is_constant(wrench[:, k]))
    if not live:
        values = " ".join(f"{axis} {constant_text(float(wrench[0, k]))}"
                          for k, axis in enumerate(AXES)) if wrench.shape[0] else ""
        raise FitError(f"every wrench axis is constant ({values}) over all {wrench.shape[0]} "
                       "steps, so no wrench model can be fitted; check that the F/T "
                       "sensor was streaming")
    return live


def constant_text(x: float) -> str:
    """A constant axis's value for a message: ``0.0``, ``-1.5``, ``3.14159``."""
    return repr(float(f"{x:.6g}"))


def axis_columns(names: Sequence[str]) -> tuple[int, ...]:
    """Column of each named axis in a (N, 6) wrench, e.g. ``("fx", "tz") -> (0, 5)``.

    Raises:
        FitError: no names, or names that are not a subsequence of :data:`AXES`.
    """
    index = tuple(AXES.index(a) if a in AXES else -1 for a in names)
    if not index or -1 in index or list(index) != sorted(set(index)):
        raise FitError(f"wrench axes {' '.join(map(str, names)) or '(none)'} are not a "
                       f"non-empty subsequence of {' '.join(AXES)}")
    return index
