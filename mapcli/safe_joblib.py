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
loader is Python's own pickle machine (``pickle._Unpickler``) with joblib's array
records read here (:class:`NumpyArrayWrapper`, :func:`_read_array`: the same bytes
joblib's ``NumpyUnpickler`` reads, without importing joblib: its package import costs
a fresh ``assess`` 0.1-0.15 s, docs/performance.md), held to a grammar:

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
from typing import Any

import numpy as np
from numpy._core.multiarray import scalar as _SCALAR


class NumpyArrayWrapper:
    """What a joblib file's ``joblib.numpy_pickle.NumpyArrayWrapper`` record loads as
    here: its state only (``subclass``, ``shape``, ``order``, ``dtype``, ``allow_mmap``,
    ``numpy_array_alignment_bytes``); the array's bytes follow it in the file."""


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
    import joblib  # the writer's only: loading needs none of it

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


def _read_array(wrapper: NumpyArrayWrapper, handle: io.BytesIO) -> np.ndarray:
    """The array a checked record describes, from the bytes after it: joblib's
    ``NumpyArrayWrapper.read_array`` for a numeric dtype (alignment padding, then the
    raw bytes in C or F order), in native byte order as joblib loads it. ``shape`` (any)"""
    state = vars(wrapper)
    if state.get("numpy_array_alignment_bytes") is not None:
        padding = handle.read(1)
        if len(padding) != 1:
            raise ValueError("EOF: reading array data")
        if padding[0]:
            handle.read(padding[0])
    dtype: np.dtype = state["dtype"]
    shape: tuple[int, ...] = state["shape"]
    count = 1
    for n in shape:
        count *= n
    data = handle.read(count * dtype.itemsize)
    if len(data) != count * dtype.itemsize:
        raise ValueError("EOF: reading array data, expected "
                         f"{count * dtype.itemsize} bytes got {len(data)}")
    array = np.frombuffer(data, dtype=dtype, count=count).copy()
    array = (array.reshape(shape[::-1]).transpose() if state["order"] == "F"
             else array.reshape(shape))
    if not dtype.isnative:
        array = array.byteswap().view(dtype.newbyteorder("="))
    return array


# The pure-Python pickle machine: its dispatch table can be copied and extended.
_PythonUnpickler: Any = pickle._Unpickler


class _ModelUnpickler(_PythonUnpickler):
    dispatch: dict[int, Any] = _PythonUnpickler.dispatch.copy()

    def __init__(self, handle: io.BytesIO, size: int) -> None:
        super().__init__(handle)
        self.file_handle = handle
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
        self.stack[-1] = _read_array(inst, self.file_handle)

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
