"""Compare fitted output by value: numbers within a tolerance, everything else exactly.

BLAS/LAPACK (and numpy's SIMD loops) round differently on different CPUs, so a model
rebuilt on another machine differs from the shipped one in the last bits of its
floats, and an optimiser (L-BFGS-B on the GP likelihood) can carry such a difference
a little further. Byte equality of fitted files is a promise on one machine only;
across machines the promise is the one these helpers check: the same structure, the
same strings, ints, labels, shapes and dtypes, and floats within a stated tolerance.

    differences(expected, actual, FITTED)
        -> ["naive_bayes.var[0][1]: 1900.7558 != 1900.9 (abs 0.14, rel 7.5e-05; allowed ...)"]

An empty list means equal. Each entry names the field by its path in the payload.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mapcli.model_store import load_joblib


@dataclass(frozen=True)
class Tolerance:
    """``|a - b| <= atol + rtol * |expected|`` for floats (numpy's ``isclose`` rule).

    Attributes:
        rtol: relative tolerance.
        atol: absolute tolerance.
        by_key: a dict key (the last name in a path, e.g. ``loo_p_success``) -> the
            tolerance for the values under it, for quantities (probabilities) where
            a relative bound is the wrong one.
    """

    rtol: float
    atol: float = 0.0
    by_key: Mapping[str, Tolerance] = field(default_factory=dict)

    def close(self, expected: float, actual: float) -> bool:
        if math.isnan(expected) or math.isnan(actual):
            return math.isnan(expected) and math.isnan(actual)
        if math.isinf(expected) or math.isinf(actual):
            return expected == actual
        return abs(actual - expected) <= self.atol + self.rtol * abs(expected)

    def describe(self) -> str:
        return f"rtol {self.rtol:g}, atol {self.atol:g}"


# Fitted numbers (GP hyperparameters, NB parameters, features): 1e-4 relative.
# Measured by rebuilding sample_logs/model with every OpenBLAS kernel family
# (OPENBLAS_CORETYPE Prescott, Nehalem, Sandybridge, Haswell/Zen, SkylakeX) and numpy's
# SIMD loops off: the features differ by up to 1.6e-6 relative, NB parameters by 5e-7
# (the AMD EPYC of issue 10: 7.4e-7), the demo's GP hyperparameters by 3e-13. But the
# GP likelihood is flat near its optimum: where L-BFGS-B stops moves with the last bits,
# and one training run's hyperparameters moved by 1.3e-5 relative (its likelihood by
# 1e-11). 1e-4 leaves room for that on the demo's GPs too; a change to the method moves
# these numbers by far more.
FITTED_RTOL = 1e-4
# p(success) is compared absolutely (a relative bound means nothing at p = 1e-60, where
# the same log-odds error is a large relative one): measured up to 7.8e-8 (EPYC: 3e-7).
P_ATOL = 1e-5
# Ingest output (resampling, slerp: no optimiser): last bits only, 1.7e-15 relative
# measured on positions; an absolute floor for values at the goal, near 0.
INGEST_TOL = 1e-12

P_KEYS = ("p_success", "loo_p_success")


def _is_float(value: Any) -> bool:
    return isinstance(value, float | np.floating)


def _is_int(value: Any) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)


def differences(expected: Any, actual: Any, tol: Tolerance, path: str = "") -> list[str]:
    """Every difference between two payloads (dicts, lists, tuples, arrays, scalars).

    Dict keys, list lengths, array shapes and dtypes, strings, ints, bools and None
    must match exactly; floats (and float arrays) within ``tol``.
    """
    where = path or "<root>"
    if isinstance(expected, Mapping) and isinstance(actual, Mapping):
        out = []
        missing, extra = set(expected) - set(actual), set(actual) - set(expected)
        if missing or extra:
            out.append(f"{where}: keys missing {sorted(missing)}, extra {sorted(extra)}")
        for key in sorted(set(expected) & set(actual), key=str):
            sub = tol.by_key.get(key, tol) if isinstance(key, str) else tol
            out += differences(expected[key], actual[key], sub,
                               f"{path}.{key}" if path else str(key))
        return out
    if isinstance(expected, list | tuple) and isinstance(actual, list | tuple):
        if type(expected) is not type(actual) or len(expected) != len(actual):
            return [f"{where}: {type(expected).__name__} of {len(expected)} != "
                    f"{type(actual).__name__} of {len(actual)}"]
        return [d for i, (e, a) in enumerate(zip(expected, actual, strict=True))
                for d in differences(e, a, tol, f"{path}[{i}]")]
    if isinstance(expected, np.ndarray) and isinstance(actual, np.ndarray):
        return _array_differences(expected, actual, tol, where)
    if _is_float(expected) and _is_float(actual):
        e, a = float(expected), float(actual)
        if tol.close(e, a):
            return []
        rel = abs(a - e) / abs(e) if e else math.inf
        return [f"{where}: {e!r} != {a!r} (abs {abs(a - e):.2g}, rel {rel:.2g}; "
                f"allowed {tol.describe()})"]
    if _is_int(expected) and _is_int(actual):
        return [] if int(expected) == int(actual) else [f"{where}: {expected!r} != {actual!r}"]
    if type(expected) is not type(actual):
        return [f"{where}: {type(expected).__name__} {expected!r:.60} != "
                f"{type(actual).__name__} {actual!r:.60}"]
    return [] if expected == actual else [f"{where}: {expected!r:.80} != {actual!r:.80}"]


def _array_differences(expected: np.ndarray, actual: np.ndarray, tol: Tolerance,
                       where: str) -> list[str]:
    if expected.shape != actual.shape or expected.dtype != actual.dtype:
        return [f"{where}: array {expected.dtype}{list(expected.shape)} != "
                f"{actual.dtype}{list(actual.shape)}"]
    if expected.dtype.kind not in "fc":
        if np.array_equal(expected, actual):
            return []
        first = tuple(int(i) for i in np.argwhere(expected != actual)[0])
        return [f"{where}{list(first)}: {expected[first]!r:.80} != {actual[first]!r:.80}"]
    close = np.isclose(actual, expected, rtol=tol.rtol, atol=tol.atol, equal_nan=True)
    if close.all():
        return []
    first = tuple(int(i) for i in np.argwhere(~close)[0])
    e, a = expected[first], actual[first]
    return [f"{where}{list(first)}: {e!r} != {a!r} ({int((~close).sum())} of {close.size} "
            f"elements differ beyond {tol.describe()})"]


FITTED = Tolerance(rtol=FITTED_RTOL, atol=1e-12,
                   by_key={key: Tolerance(rtol=0.0, atol=P_ATOL) for key in P_KEYS})
INGEST = Tolerance(rtol=INGEST_TOL, atol=INGEST_TOL)


def npz_payload(data: bytes) -> dict[str, np.ndarray]:
    """An npz file's arrays by name."""
    with np.load(io.BytesIO(data), allow_pickle=False) as npz:
        return {name: npz[name] for name in npz.files}


def file_payload(name: str, data: bytes) -> Any:
    """A model file's content as values: joblib and npz payloads, JSON; else its bytes."""
    if name.endswith(".joblib"):
        return load_joblib(data)
    if name.endswith(".npz"):
        return npz_payload(data)
    if name.endswith(".json"):
        return json.loads(data)
    return data


def model_differences(expected: Path, actual: Path,
                      ignore_keys: frozenset[str] = frozenset()) -> list[str]:
    """Differences between two model directories, file by file, by value.

    The same file names; npz files (ingest output) within :data:`INGEST`, joblib and
    JSON payloads within :data:`FITTED`. ``ignore_keys``: dict keys left out wherever
    they occur in a payload (time stamps; hashes of files whose bytes differ by machine).
    """
    def files(root: Path) -> dict[str, Any]:
        return {str(p.relative_to(root)): _without(file_payload(p.name, p.read_bytes()),
                                                   ignore_keys)
                for p in sorted(root.rglob("*")) if p.is_file()}

    want, got = files(expected), files(actual)
    if set(want) != set(got):
        return [f"files: {sorted(want)} != {sorted(got)}"]
    return [f"{name}: {d}" for name in sorted(want)
            for d in differences(want[name], got[name],
                                 INGEST if name.endswith(".npz") else FITTED)]


def _without(value: Any, keys: frozenset[str]) -> Any:
    if isinstance(value, Mapping):
        return {k: _without(v, keys) for k, v in value.items() if k not in keys}
    if isinstance(value, list):
        return [_without(v, keys) for v in value]
    return value
