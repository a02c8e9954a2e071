"""Per-log work on a Dask distributed cluster (``--cluster tcp://HOST:PORT``).

``assess`` (a batch of logs) and ``evaluate`` (each dataset's reproductions) send
their per-log work here when given a scheduler address; everything else stays on
the client. The engine is ``distributed`` (the optional extra ``mapcli[cluster]``);
this module is the one place that talks to it.

* Workers run mapcli's own functions (pickled by reference), so every worker needs
  mapcli installed, the same version as the client: :func:`connect` checks.
* A log is read by the worker from its absolute path: storage the workers share with
  the client (NFS, the same machine). With ``ship_logs`` the client reads the log and
  sends its bytes; the worker writes them to a temporary file of the same name.
* Results come back in the order of the logs, named as the user gave them, equal to
  a local run's (each log is fitted with one thread, as :mod:`mapcli.pool` does).
  At most a few tasks per worker thread are in flight, so shipping an archive holds
  only those logs' bytes in memory.
"""

from __future__ import annotations

import os
import tempfile
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from mapcli import __version__
from mapcli.errors import ClusterError, MapcliError, UsageError

T = TypeVar("T")
R = TypeVar("R")

CONNECT_TIMEOUT_S = 10.0
"""How long to try the scheduler (and wait for a first worker); dask's own setting
``distributed.comm.timeouts.connect`` (e.g. ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=3s``)
overrides it when set in the environment."""
_TIMEOUT_ENV = "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT"
IN_FLIGHT_PER_THREAD = 2
INSTALL_HINT = "install it with `pip install 'mapcli[cluster]'`"


@dataclass(frozen=True)
class LogRef:
    """What a worker needs to read one log."""

    given: str   # the path as the user gave it: what results and errors name
    path: str    # absolute, for workers sharing the client's storage
    files: tuple[tuple[str, bytes], ...] | None = None
    """Shipped: (name relative to the log, content) per file; "" names a single-file log."""


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise ClusterError("--cluster needs the Dask `distributed` package, which is not "
                           "installed", hint=INSTALL_HINT) from None
    return distributed


def _timeout() -> float | str:
    if os.environ.get(_TIMEOUT_ENV):
        import dask

        return str(dask.config.get("distributed.comm.timeouts.connect"))
    return CONNECT_TIMEOUT_S


def worker_version() -> str:
    """Runs on each worker at connect time: unpickling it imports mapcli there."""
    return __version__


class Cluster:
    """A connection to a Dask scheduler whose workers run mapcli; close it when done."""

    def __init__(self, client: Any, address: str, ship_logs: bool) -> None:
        self.client = client
        self.address = address
        self.ship_logs = ship_logs

    def close(self) -> None:
        self.client.close()

    def __enter__(self) -> Cluster:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def threads(self) -> int:
        return max(1, sum(self.client.nthreads().values()))

    def map_logs(self, task: Callable[[T, Path, str], R], shared: T,
                 logs: Iterable[str | Path]) -> Iterator[R]:
        """``task(shared, path, given)`` for each log on the workers, results in order.

        ``shared`` (e.g. a loaded model) is sent to every worker once; ``path`` is where
        the worker reads the log, ``given`` what to call it. A :class:`MapcliError`
        raised by the task is raised here, naming the log as given.
        """
        distributed = _distributed()
        held = self.client.scatter(shared, broadcast=True, hash=False)
        window = self.threads() * IN_FLIGHT_PER_THREAD
        pending: deque[tuple[str, Any]] = deque()
        todo = iter(logs)
        try:
            while True:
                while len(pending) < window:
                    log = next(todo, None)
                    if log is None:
                        break
                    ref = self._ref(log)
                    pending.append((ref.given, self.client.submit(
                        _run_task, task, held, ref, pure=False)))
                if not pending:
                    return
                given, future = pending.popleft()
                yield self._result(distributed, future, given)
        finally:
            for _, future in pending:
                future.cancel()

    def _ref(self, log: str | Path) -> LogRef:
        given = str(log)
        path = Path(log).absolute()
        if not self.ship_logs or not path.exists():
            return LogRef(given, str(path))  # a missing log fails on the worker as locally
        if path.is_dir():  # a rosbag2 directory: its files
            files = tuple((str(f.relative_to(path)), f.read_bytes())
                          for f in sorted(path.rglob("*")) if f.is_file())
        else:
            files = (("", path.read_bytes()),)
        return LogRef(given, str(path), files)

    def _result(self, distributed: Any, future: Any, given: str) -> Any:
        try:
            return future.result()
        except MapcliError:
            raise
        except ImportError as exc:
            if "mapcli" in str(exc):
                raise ClusterError(f"a Dask worker cannot import mapcli ({exc})",
                                   hint=_WORKERS_NEED) from None
            raise
        except distributed.KilledWorker:
            raise ClusterError(f"{given}: the Dask workers running it died",
                               hint="see the workers' logs (memory?)") from None
        except (OSError, distributed.comm.CommClosedError, distributed.TimeoutError) as exc:
            raise ClusterError(f"lost the Dask scheduler at {self.address} ({exc})",
                               hint="check the scheduler and run again") from None


_WORKERS_NEED = (f"every worker needs mapcli {__version__} installed (the client's version): "
                 "pip install 'mapcli[cluster]' in the workers' environment")


def connect(address: str, *, ship_logs: bool = False) -> Cluster:
    """Connect to the scheduler at ``address`` and check its workers run this mapcli.

    Raises:
        ClusterError: ``distributed`` not installed, the scheduler unreachable within the
            connect timeout, no worker, or a worker without mapcli or with another version.
    """
    distributed = _distributed()
    from distributed.comm.addressing import parse_address, parse_host_port

    try:  # before Client: a malformed address would leave a half-made client behind
        parse_host_port(parse_address(address)[1])
    except ValueError as exc:
        raise UsageError(f"--cluster {address!r} is not a scheduler address ({exc})",
                         hint="give tcp://HOST:PORT, as `dask scheduler` prints it") from None
    timeout = _timeout()
    try:
        client = distributed.Client(address, timeout=timeout, set_as_default=False)
    except (OSError, ValueError, TypeError, distributed.TimeoutError) as exc:
        detail = " ".join(str(exc).split()) or type(exc).__name__
        raise ClusterError(f"cannot reach the Dask scheduler at {address} ({detail})",
                           hint="check the address and that `dask scheduler` runs there")\
            from None
    try:
        try:
            client.wait_for_workers(1, timeout=timeout)
        except (TimeoutError, distributed.TimeoutError):
            raise ClusterError(f"the Dask scheduler at {address} has no workers",
                               hint=f"start some: `dask worker {address}`") from None
        versions = client.run(worker_version, on_error="return")
        for worker, version in sorted(versions.items()):
            if isinstance(version, BaseException):
                detail = " ".join(str(version).split()) or type(version).__name__
                raise ClusterError(f"Dask worker {worker} cannot run mapcli ({detail})",
                                   hint=_WORKERS_NEED)
            if version != __version__:
                raise ClusterError(f"Dask worker {worker} runs mapcli {version}, this client "
                                   f"{__version__}", hint=_WORKERS_NEED)
    except BaseException:
        client.close()
        raise
    return Cluster(client, address, ship_logs)


def _run_task(task: Callable[[T, Path, str], R], shared: T, ref: LogRef) -> R:
    """On a worker: the task on the log where it can be read, errors naming it as given."""
    if ref.files is None:
        return _named(task, shared, Path(ref.path), ref)
    name = Path(ref.path).name
    with tempfile.TemporaryDirectory(prefix="mapcli-") as folder:
        target = Path(folder) / name
        for rel, content in ref.files:
            file = target / rel if rel else target
            file.parent.mkdir(parents=True, exist_ok=True)
            file.write_bytes(content)
        return _named(task, shared, target, ref)


def _named(task: Callable[[T, Path, str], R], shared: T, path: Path, ref: LogRef) -> R:
    try:
        return task(shared, path, ref.given)
    except MapcliError as exc:
        # A plain MapcliError of the same text: every subclass pickles back this way.
        raise MapcliError(as_given(str(exc), path, ref.given)) from None


def as_given(text: str, used: str | Path, given: str) -> str:
    """``text`` naming the log as the user gave it, not where a worker read it."""
    return text.replace(str(used), given) if str(used) != given else text
