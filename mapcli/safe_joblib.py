"""joblib files that hold model data only: a checked writer and a restricted loader.

A joblib file is a pickle, and unpickling runs whatever callables the pickle
names. The model's joblib files hold *model data* only:

* ``dict`` (``str`` keys), ``list``, ``tuple``, ``str``, ``int``, ``float``,
  ``bool``, ``None``;
* numpy arrays (exactly ``numpy.ndarray``) and numpy scalars of a boolean,
  integer or floating dtype (kinds ``b i u f``; no object, string or
  structured dtypes).

:func:`dump` refuses anything else (a programming error), and :func:`load`
reads exactly what :func:`dump` writes: joblib's uncompressed format, whose
arrays are ``NumpyArrayWrapper`` records followed by the raw array bytes. The
loader is joblib's own ``NumpyUnpickler`` held to a grammar:

* a name may be looked up only if it is in :data:`ALLOWED_GLOBALS` (the four
  names a dump of model data refers to, see ``tests/test_model_safety.py``);
* only ``numpy.dtype`` and ``numpy._core.multiarray.scalar`` may be called
  (``REDUCE``), only ``NumpyArrayWrapper`` may be instantiated (``NEWOBJ``,
  which runs no ``__init__``), and state may be set (``BUILD``) only on a dtype
  or on a wrapper, and on a wrapper only its own six attributes;
* a wrapper must describe a ``b/i/u/f`` array no larger than the bytes left in
  the file before its bytes are read (so joblib's nested pickle for object
  arrays is never reached);
* opcodes our files never hold (``INST``, ``OBJ``, ``NEWOBJ_EX``, ``EXT*``,
  persistent ids, out-of-band buffers) are refused, and so is a file that does
  not start with a pickle protocol header (compressed joblib files, old joblib
  formats);
* the loaded value must again be model data.

Any breach raises :class:`NotModelData` before the offending callable runs.
"""

from __future__ import annotations

import io
import pickle
from collections.abc import Callable
from typing import Any, cast

import joblib
import numpy as np
from joblib.numpy_pickle import NumpyArrayWrapper, NumpyUnpickler
from numpy._core.multiarray import scalar as _SCALAR

#: (module, name) -> object: every global a dump of model data refers to.
ALLOWED_GLOBALS: dict[tuple[str, str], Any] = {
    ("joblib.numpy_pickle", "NumpyArrayWrapper"): NumpyArrayWrapper,  # an array's record
    ("numpy", "ndarray"): np.ndarray,  # the record's ``subclass``; never called
    ("numpy", "dtype"): np.dtype,  # the record's dtype, a scalar's dtype
    ("numpy._core.multiarray", "scalar"): _SCALAR,  # a numpy scalar from dtype and bytes
}
_CALLABLE = (np.dtype, _SCALAR)  # REDUCE may call these, nothing else
_WRAPPER_STATE = frozenset({"subclass", "shape", "order", "dtype", "allow_mmap",
                            "numpy_array_alignment_bytes"})
_KINDS = "biuf"  # bool, int, unsigned, float
_PLAIN = (str, int, float, bool, type(None))
_REFUSED_OPCODES = ("INST", "OBJ", "NEWOBJ_EX", "EXT1", "EXT2", "EXT4", "PERSID",
                    "BINPERSID", "NEXT_BUFFER", "READONLY_BUFFER")


class NotModelData(ValueError):
    """A joblib file (or payload) holds something other than model data."""


def _short(text: str) -> str:
    return text if len(text) <= 60 else text[:57] + "..."


def _describe(value: object) -> str:
    return _short(repr(value))


def _numeric_dtype(dtype: object) -> bool:
    return (isinstance(dtype, np.dtype) and dtype.kind in _KINDS and not dtype.hasobject
            and dtype.fields is None and dtype.subdtype is None)


def problem(value: Any) -> str | None:
    """What in ``value`` is not model data (``None`` if all of it is).

    Walks iteratively (a deeply nested or self-referencing value cannot
    exhaust the stack).
    """
    todo = [value]
    seen: set[int] = set()
    while todo:
        item = todo.pop()
        kind = type(item)
        if kind in _PLAIN:
            continue
        if kind is np.ndarray or isinstance(item, np.generic):
            if kind is not np.ndarray and kind is not item.dtype.type:
                return f"a value of type {kind.__module__}.{kind.__qualname__}"
            if not _numeric_dtype(item.dtype):
                return f"an array or scalar of dtype {_describe(item.dtype)}"
            continue
        if kind not in (dict, list, tuple):
            return f"a value of type {kind.__module__}.{kind.__qualname__}"
        if id(item) in seen:
            continue
        seen.add(id(item))
        if kind is dict:
            for key in item:
                if type(key) is not str:
                    return f"a dict key {_describe(key)}"
            todo.extend(item.values())
        else:
            todo.extend(item)
    return None


def dump(payload: Any) -> bytes:
    """Serialise model data with joblib (uncompressed).

    Raises:
        TypeError: ``payload`` holds something else (a bug in the caller).
    """
    found = problem(payload)
    if found is not None:
        raise TypeError(f"not model data, refusing to write it: {found}")
    buffer = io.BytesIO()
    joblib.dump(payload, buffer)  # uncompressed: a file object gets no compression by name
    return buffer.getvalue()


def load(data: bytes) -> Any:
    """Load what :func:`dump` wrote, executing nothing from the file.

    Raises:
        NotModelData: the file names, calls or builds anything else, or is not
            an uncompressed joblib pickle.
        Exception: a damaged pickle (``UnpicklingError``, ``EOFError``,
            ``ValueError``...), as from joblib.
    """
    if data[:1] != pickle.PROTO:
        raise NotModelData("it is not an uncompressed joblib pickle")
    handle = io.BytesIO(data)
    value = _ModelUnpickler(handle, len(data)).load()
    found = problem(value)
    if found is not None:
        raise NotModelData(f"it holds {found}")
    return value


class _ModelUnpickler(NumpyUnpickler):
    dispatch = NumpyUnpickler.dispatch.copy()

    def __init__(self, handle: io.BytesIO, size: int) -> None:
        super().__init__("", handle, ensure_native_byte_order=True)
        self._size = size

    def find_class(self, module: str, name: str) -> Any:
        try:
            return ALLOWED_GLOBALS[(module, name)]
        except (KeyError, TypeError):
            raise NotModelData(f"it names {_short(f'{module}.{name}')}") from None

    def persistent_load(self, pid: Any) -> Any:
        raise NotModelData("it holds a persistent id")

    def load_reduce(self) -> None:
        func = self.stack[-2] if len(self.stack) >= 2 else None
        if not any(func is allowed for allowed in _CALLABLE):
            raise NotModelData(f"it calls {_describe(func)}")
        pickle._Unpickler.load_reduce(self)  # type: ignore[attr-defined]

    def load_newobj(self) -> None:
        cls = self.stack[-2] if len(self.stack) >= 2 else None
        args = self.stack[-1] if self.stack else None
        if cls is not NumpyArrayWrapper or type(args) is not tuple or args:
            raise NotModelData(f"it instantiates {_describe(cls)}")
        pickle._Unpickler.load_newobj(self)  # type: ignore[attr-defined]

    def load_build(self) -> None:
        state = self.stack[-1] if self.stack else None
        inst = self.stack[-2] if len(self.stack) >= 2 else None
        if isinstance(inst, np.dtype):
            pickle._Unpickler.load_build(self)  # type: ignore[attr-defined]
            return
        if type(inst) is not NumpyArrayWrapper or type(state) is not dict or not (
                set(state) <= _WRAPPER_STATE):
            raise NotModelData(f"it sets the state of {_describe(inst)}")
        pickle._Unpickler.load_build(self)  # type: ignore[attr-defined]
        self._check_wrapper(inst)
        # The class's method, not an attribute the file could have set.
        self.stack[-1] = cast(Any, NumpyArrayWrapper).read_array(inst, self, True)

    def _check_wrapper(self, wrapper: NumpyArrayWrapper) -> None:
        shape = getattr(wrapper, "shape", None)
        dtype = getattr(wrapper, "dtype", None)
        if getattr(wrapper, "subclass", None) is not np.ndarray or getattr(
                wrapper, "order", None) not in ("C", "F"):
            raise NotModelData("it holds an array record that is not a plain ndarray")
        if not _numeric_dtype(dtype):
            raise NotModelData(f"it holds an array of dtype {_describe(dtype)}")
        if type(shape) is not tuple or not all(type(n) is int and n >= 0 for n in shape):
            raise NotModelData(f"it holds an array of shape {_describe(shape)}")
        count = 1
        for n in shape:
            count *= n
        assert isinstance(dtype, np.dtype)
        if count * dtype.itemsize > self._size - self.file_handle.tell():
            raise NotModelData(f"it holds an array of shape {_describe(shape)} larger "
                               "than the file")

    dispatch[pickle.REDUCE[0]] = load_reduce
    dispatch[pickle.NEWOBJ[0]] = load_newobj
    dispatch[pickle.BUILD[0]] = load_build


def _refuse(opcode: str) -> Callable[[_ModelUnpickler], None]:
    def refuse(self: _ModelUnpickler) -> None:
        raise NotModelData(f"it uses the pickle opcode {opcode}")
    return refuse


for _name in _REFUSED_OPCODES:
    _ModelUnpickler.dispatch[getattr(pickle, _name)[0]] = _refuse(_name)
