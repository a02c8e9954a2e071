"""``--cluster``: assess and evaluate on a real Dask cluster (scheduler and worker
processes on 127.0.0.1) give what a local run gives, in order, computed on the workers.

Every ``--cluster`` run is a real ``python -m mapcli`` process (``process=True``): dask reads
its ``DASK_*`` environment once, at import, and a client leaves threads and loggers behind;
the local runs they are compared with run in this process."""

from __future__ import annotations

import json
import math
import shutil
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import distributed
import pytest
from distributed import get_task_stream
from helpers.cli import TIMEOUT_S, run_mapcli, station_env
from helpers.toy import write_dataset

from mapcli import __version__
from mapcli.cluster import LogRef, _run_task


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  host="127.0.0.1", dashboard_address=":0") as local:
        yield local


@pytest.fixture(scope="module")
def client(cluster: Any) -> Iterator[Any]:
    with distributed.Client(cluster.scheduler_address, set_as_default=False) as c:
        yield c


def _records(stdout: str) -> list[dict[str, Any]]:
    return [json.loads(line) for line in stdout.splitlines()]


def assert_same_records(local: list[dict[str, Any]], remote: list[dict[str, Any]]) -> None:
    """Same records in the same order: text and verdicts exact, numbers within 1e-9."""
    assert len(local) == len(remote)
    for a, b in zip(local, remote, strict=True):
        a.pop("elapsed_s", None)
        b.pop("elapsed_s", None)
        _assert_close(a, b)


def _assert_close(a: Any, b: Any) -> None:
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys()
        for key in a:
            _assert_close(a[key], b[key])
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _assert_close(x, y)
    elif isinstance(a, float) and not isinstance(b, str):
        assert math.isclose(a, b, rel_tol=0, abs_tol=1e-9), (a, b)
    else:
        assert a == b


def _logs(toy_dataset: Path, tmp_path: Path) -> list[Path]:
    """Three good logs and a junk one, so that an error line is compared too."""
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x00" * 64)
    return [toy_dataset / "rep_01.mcap", toy_dataset / "rep_06.mcap", junk,
            toy_dataset / "rep_03.mcap"]


def test_assess_on_the_cluster_equals_local_and_runs_on_the_workers(
        toy_model, toy_dataset, tmp_path, cluster, client):
    logs = _logs(toy_dataset, tmp_path)
    local = run_mapcli("assess", "-m", toy_model, "--json", *logs)
    assert local.returncode == 2, local.stderr  # the junk log
    with get_task_stream(client) as stream:
        remote = run_mapcli("assess", "-m", toy_model, "--json",
                            "--cluster", cluster.scheduler_address, *logs, process=True)
    assert remote.returncode == local.returncode, remote.stderr
    assert remote.stderr == local.stderr  # the junk log's error line, named as given
    records = _records(remote.stdout)
    assert [r["log"] for r in records] == [str(p) for p in logs]
    assert [r.get("verdict") for r in records] == ["pass", "fail", None, "pass"]
    assert_same_records(_records(local.stdout), records)
    tasks = [t for t in stream.data if t["key"].startswith("_run_task-")]
    assert len(tasks) == len(logs)
    assert {t["worker"] for t in tasks} <= set(cluster.scheduler_info["workers"])


def test_ship_logs_equals_local(toy_model, toy_dataset, tmp_path, cluster, monkeypatch):
    logs = _logs(toy_dataset, tmp_path)
    here = tmp_path / "station"  # relative paths: named as given, read by the client
    here.mkdir()
    for log in logs:
        shutil.copy(log, here / log.name)
    names = [log.name for log in logs]
    local = run_mapcli("assess", "-m", toy_model, "--json", *names, cwd=here)
    shipped = run_mapcli("assess", "-m", toy_model, "--json", "--ship-logs",
                         "--cluster", cluster.scheduler_address, *names, cwd=here, process=True)
    assert shipped.returncode == local.returncode == 2, shipped.stderr
    assert shipped.stderr == local.stderr
    assert [r["log"] for r in _records(shipped.stdout)] == names
    assert_same_records(_records(local.stdout), _records(shipped.stdout))


def test_a_shipped_log_is_read_from_its_bytes_not_its_path(toy_dataset):
    """What a worker does with a shipped log: the path it names need not exist there."""
    content = (toy_dataset / "rep_01.mcap").read_bytes()
    ref = LogRef("rep_01.mcap", "/nowhere/on/this/worker/rep_01.mcap", (("", content),))
    seen = _run_task(lambda shared, path, given: (shared, path.name, path.read_bytes(), given),
                     "model", ref)
    assert seen == ("model", "rep_01.mcap", content, "rep_01.mcap")


def test_evaluate_on_the_cluster_equals_local(tmp_path, cluster):
    dataset = write_dataset(tmp_path / "task" / "dataset1", n_success=3, n_failure=3, seed=1)
    args = ("evaluate", dataset, "--protocol", "loo", "--features", "residual", "--json")
    local = run_mapcli(*args)
    remote = run_mapcli(*args, "--cluster", cluster.scheduler_address, process=True)
    assert local.returncode == remote.returncode == 0, remote.stderr
    assert_same_records(_records(local.stdout), _records(remote.stdout))


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _assert_one_error_line(result: subprocess.CompletedProcess[str], *fragments: str) -> None:
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: "), result.stderr
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


def test_an_unreachable_scheduler_is_one_line_naming_it(toy_model, toy_dataset):
    address = f"tcp://127.0.0.1:{_closed_port()}"
    env = {**station_env(), "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"}
    result = run_mapcli("assess", "-m", toy_model, "--cluster", address,
                        toy_dataset / "rep_01.mcap", env=env, process=True)
    _assert_one_error_line(result, f"cannot reach the Dask scheduler at {address}")
    bad = run_mapcli("assess", "-m", toy_model, "--cluster", "no-port-here",
                     toy_dataset / "rep_01.mcap")
    _assert_one_error_line(bad, "'no-port-here' is not a scheduler address", "tcp://HOST:PORT")


def test_ship_logs_without_cluster_is_a_usage_error(toy_model, toy_dataset):
    result = run_mapcli("assess", "-m", toy_model, "--ship-logs", toy_dataset / "rep_01.mcap")
    _assert_one_error_line(result, "--ship-logs needs --cluster")


def _mapcli_without(module: str, *args: Any, **kwargs: Any) -> subprocess.CompletedProcess[str]:
    """The CLI in a Python where ``module`` cannot be imported (as if not installed)."""
    code = (f"import sys; sys.modules[{module!r}] = None; sys.argv[0] = 'mapcli'; "
            "from mapcli.cli import main; main()")
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                          text=True, env=station_env(), timeout=TIMEOUT_S, **kwargs)


def test_without_distributed_cluster_is_one_line_naming_the_extra(toy_model, toy_dataset):
    result = _mapcli_without("distributed", "assess", "-m", toy_model, "--cluster",
                             "tcp://127.0.0.1:8786", toy_dataset / "rep_01.mcap")
    _assert_one_error_line(result, "distributed", "pip install 'mapcli[cluster]'")
    plain = _mapcli_without("distributed", "assess", "-m", toy_model, "--json",
                            toy_dataset / "rep_01.mcap")
    assert plain.returncode == 0, plain.stderr  # without --cluster nothing needs it


@pytest.mark.parametrize(("setup", "fragment"), [
    ("sys.modules['mapcli'] = None",
     "cannot run mapcli (ModuleNotFoundError(\"No module named 'mapcli"),
    ("import mapcli; mapcli.__version__ = '0.0.0'", "runs mapcli 0.0.0, this client"),
])
def test_a_worker_without_this_mapcli_is_refused(toy_model, toy_dataset, setup, fragment):
    with distributed.LocalCluster(n_workers=0, processes=True, host="127.0.0.1",
                                  dashboard_address=":0") as bare:
        address = bare.scheduler_address
        code = (f"import sys; {setup}; from distributed.cli.dask_worker import main; "
                f"sys.argv = ['dask-worker', {address!r}, '--no-nanny', '--nthreads', '1', "
                "'--no-dashboard']; main()")
        worker = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, env=station_env())
        # Time for the worker to join on a loaded box (connect also waits for a worker).
        env = {**station_env(), "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "120s"}
        try:
            result = run_mapcli("assess", "-m", toy_model, "--cluster", address,
                                toy_dataset / "rep_01.mcap", env=env, process=True)
        finally:
            worker.terminate()
            worker.wait(timeout=TIMEOUT_S)
    _assert_one_error_line(result, fragment, f"every worker needs mapcli {__version__}")
