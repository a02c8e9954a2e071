"""The model directory under real processes: readers racing writers, killed writers,
two writers at once, and byte-for-byte determinism (issue 6).

Every ``mapcli`` here is a real ``python -m mapcli`` subprocess (``run_mapcli(...,
process=True)``); nothing is mocked.
Two distinguishable models are trained from one demo: **A** (all eight toy runs,
``predictive`` features) and **B** (four of them, ``paper`` features); they give the
assessed logs other features and p(success), and one of them another verdict.
"Equal models" means equal files, byte for byte, and equal manifests apart from their time stamps
(``created``, ``updated``, ``fitted``, ``trained``): a promise on one machine only, and every
model compared here is built in this session on this machine (across machines fitted numbers
differ in their last bits; tests/test_regression.py compares those by value).
"Equal assess output" means equal ``--json`` lines apart from ``elapsed_s`` (and
``model``, the path given, when two model directories are compared).

* readers racing writers: ``train`` and ``fit-demo`` replace the model again and
  again while ``assess`` processes (and a process reading the model in a tight
  loop) read it: every read is model A or model B whole, never an error or a mix;
* killed writers: ``train`` and ``fit-demo`` SIGKILLed at seeded delays, and
  frozen (SIGSTOP) the moment their staging directory appears: the model is the
  old one or the new one whole, readers ignore the staging directory, a second
  writer is refused while the frozen one holds the lock, and the next writer
  cleans up and succeeds;
* two ``train`` runs started together: one wins whole, the other is refused with
  one line and exit 2;
* determinism on one machine: ingest npz, model files and assess output are the
  same bytes across runs and across ``--jobs 1`` / ``--jobs 2``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers.cli import assert_trouble, mapcli_argv, run_mapcli, station_env, tree

from mapcli.model_store import _TMP_PREFIX, sha256_bytes

SAMPLES = "40"
TIME_KEYS = frozenset({"created", "updated", "fitted", "trained"})
LOCKED = "another mapcli fit-demo or train is writing this model; wait for it to finish and retry"
READ_SECONDS = 12.0  # readers racing writers
KILLS = 3  # seeded SIGKILL delays per writer command, across its run time...
KILLS_IN_WRITE = 2  # ...and after its staging directory appeared


# --------------------------------------------------------------------------- helpers


def start(*args: Any, cwd: Path) -> subprocess.Popen[str]:
    """``python -m mapcli ARGS`` started in the background (env as ``run_mapcli()`` sets it)."""
    return subprocess.Popen(mapcli_argv(*args), cwd=cwd, env=station_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def ok(result: subprocess.CompletedProcess[str], *codes: int) -> subprocess.CompletedProcess[str]:
    assert result.returncode in (codes or (0,)), (result.args, result.returncode, result.stderr)
    return result


def strip_times(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: strip_times(v) for k, v in value.items() if k not in TIME_KEYS}
    if isinstance(value, list):
        return [strip_times(v) for v in value]
    return value


def model_state(model: Path) -> dict[str, Any]:
    """A model directory's content: every file's bytes, the manifest without time stamps."""
    files = tree(model)
    manifest = json.loads(files.pop("manifest.json"))
    return {"manifest": strip_times(manifest), "files": files}


def records(stdout: str, *, keep_model: bool = True) -> list[dict[str, Any]]:
    """The ``--json`` lines without ``elapsed_s`` (and without ``model`` unless kept)."""
    out = []
    for line in stdout.splitlines():
        record = json.loads(line)
        record.pop("elapsed_s", None)
        if not keep_model:
            record.pop("model", None)
        out.append(record)
    return out


def siblings(model: Path) -> list[str]:
    return sorted(p.name for p in model.parent.iterdir())


def leftovers(model: Path) -> set[str]:
    return {name for name in siblings(model) if name.startswith(f"{_TMP_PREFIX}{model.name}-")}


def assert_only_model_and_leftovers(model: Path) -> None:
    """Beside the model: its lock file and a killed writer's staging directories, nothing else."""
    rest = set(siblings(model)) - leftovers(model) - {model.name}
    assert rest <= {f"{model.name}.lock"}, siblings(model)


def copy_model(source: Path, target: Path) -> Path:
    if target.exists():
        shutil.rmtree(target)
    shutil.copytree(source, target)
    return target


# --------------------------------------------------------------------------- the models


@dataclass
class Pipeline:
    """ingest, fit-demo, train and assess run in one working directory with one --jobs."""

    cwd: Path
    jobs: int
    npz: bytes
    assess_stdout: str
    seconds: dict[str, float]

    @property
    def model(self) -> Path:
        return self.cwd / "model"

    @property
    def base(self) -> Path:
        """The model after fit-demo alone (no classifier yet)."""
        return self.cwd / "base"


@dataclass
class Models:
    dataset: Path
    labels_a: Path            # all eight runs -> model A with --features predictive
    labels_b: Path            # four runs -> model B with --features paper
    logs: tuple[Path, ...]    # what the tests assess
    runs: list[Pipeline]      # --jobs 1, --jobs 2, --jobs 1 again
    model_b: Path
    assess_b_stdout: str

    def train_a(self, model: str | Path = "model") -> tuple[Any, ...]:
        return ("train", self.labels_a, "-m", model, "--features", "predictive", "-j", 1)

    def train_b(self, model: str | Path = "model") -> tuple[Any, ...]:
        return ("train", self.labels_b, "-m", model, "--features", "paper", "-j", 1)

    def assess(self, model: str | Path = "model") -> tuple[Any, ...]:
        return ("assess", "-m", model, "--json", "-j", 1, *self.logs)

    @property
    def model_a(self) -> Path:
        return self.runs[0].model

    @property
    def base(self) -> Path:
        return self.runs[0].base

    @property
    def expected(self) -> dict[str, list[dict[str, Any]]]:
        """Model -> its assess records of ``logs`` (without elapsed_s and model)."""
        return {"A": records(self.runs[0].assess_stdout, keep_model=False),
                "B": records(self.assess_b_stdout, keep_model=False)}


def run_pipeline(cwd: Path, jobs: int, models: Models) -> Pipeline:
    cwd.mkdir(parents=True)
    seconds = {}

    def timed(name: str, *args: Any, codes: tuple[int, ...] = (0,)) -> Any:
        begun = time.perf_counter()
        result = ok(run_mapcli(*args, cwd=cwd, process=True), *codes)
        seconds[name] = time.perf_counter() - begun
        return result

    timed("ingest", "ingest", models.logs[0], "-o", "run.npz", "--samples", SAMPLES)
    timed("fit-demo", "fit-demo", models.dataset / "demo.mcap", "-m", "model",
          "--samples", SAMPLES, "-j", jobs)
    shutil.copytree(cwd / "model", cwd / "base")
    timed("train", "train", models.labels_a, "-m", "model", "--features", "predictive",
          "-j", jobs)
    assess = timed("assess", "assess", "-m", "model", "--json", "-j", jobs, *models.logs,
                   codes=(0, 1))
    return Pipeline(cwd, jobs, (cwd / "run.npz").read_bytes(), assess.stdout, seconds)


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory, toy_dataset: Path) -> Models:
    root = tmp_path_factory.mktemp("concurrency")
    labels_b = root / "labels_b.csv"
    rows = [(1, "success"), (2, "success"), (5, "failure"), (6, "failure")]
    labels_b.write_text("log,label\n" + "".join(f"{toy_dataset}/rep_0{i}.mcap,{label}\n"
                                                for i, label in rows))
    found = Models(toy_dataset, toy_dataset / "labels.csv", labels_b,
                   (toy_dataset / "rep_07.mcap", toy_dataset / "rep_05.mcap"), [],
                   root / "run1" / "model_b", "")
    cwd = root / "run1"

    def train_b() -> None:
        copy_model(found.base, found.model_b)
        ok(run_mapcli(*found.train_b("model_b"), cwd=cwd, process=True))
        found.assess_b_stdout = ok(run_mapcli(*found.assess("model_b"), cwd=cwd, process=True),
                                   0, 1).stdout

    with ThreadPoolExecutor(2) as pool:  # run 3 starts seconds later: time stamps would show
        found.runs = list(pool.map(lambda jobs: run_pipeline(root / f"run{jobs}", jobs, found),
                                   (1, 2)))
        later = pool.submit(run_pipeline, root / "run3", 1, found)
        pool.submit(train_b).result()
        found.runs.append(later.result())
    expected = found.expected
    assert expected["A"] != expected["B"]
    for a, b in zip(expected["A"], expected["B"], strict=True):
        assert (a["feature_kind"], b["feature_kind"]) == ("predictive", "paper")
        assert a["p_success"] != b["p_success"] and a["features"] != b["features"]
    assert (expected["A"][0]["verdict"], expected["B"][0]["verdict"]) == ("fail", "pass")
    return found


def states(models: Models) -> dict[str, dict[str, Any]]:
    return {"A": model_state(models.model_a), "B": model_state(models.model_b)}


def which(state: dict[str, Any], known: dict[str, dict[str, Any]]) -> str:
    """The name of the known model ``state`` is, whole; fails on anything else."""
    names = [name for name, other in known.items() if state == other]
    assert names, f"the model is none of {sorted(known)}: a mix or damaged"
    return names[0]


# --------------------------------------------------------------------------- readers vs writers

HAMMER = """
import json, os, sys, time
from mapcli import model_store
from mapcli.errors import MapcliError
path, stop, allowed = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
attempts = [0]
read_once = model_store._read_once
def counting(directory):
    attempts[0] += 1
    return read_once(directory)
model_store._read_once = counting
end = time.monotonic() + 600  # a cap; the test creates `stop` when its writers are done
reads, seen, bad = 0, {}, []
while time.monotonic() < end and not os.path.exists(stop):
    try:
        snapshot = model_store.read_model(path)
    except MapcliError as error:
        bad.append(str(error))
        continue
    reads += 1
    digest = model_store.sha256_bytes(snapshot.files["classifier.joblib"])
    name = allowed.get(digest)
    kind = snapshot.manifest.classifier.feature_kind
    if name is None or kind != ("predictive" if name == "A" else "paper"):
        bad.append(f"classifier {digest[:12]} with kind {kind}")
    seen[name] = seen.get(name, 0) + 1
    time.sleep(0.001)  # leave the writers some CPU
print(json.dumps({"reads": reads, "retries": attempts[0] - reads - len(bad), "seen": seen,
                  "bad": bad[:5]}))
"""


def test_assess_reads_the_old_or_the_new_model_while_writers_replace_it(
        models: Models, tmp_path: Path) -> None:
    """train B / fit-demo aux / train A / fit-demo aux... in a loop while two assess loops
    and a tight read loop read the model: every assess prints model A's lines or model
    B's, exactly; every read is one of the two classifiers, whole."""
    model = copy_model(models.model_a, tmp_path / "model")
    expected = models.expected
    # Bytes identify A and B: the writers below refit them on this machine, in this test.
    classifiers = {sha256_bytes((m / "classifier.joblib").read_bytes()): name
                   for name, m in (("A", models.model_a), ("B", models.model_b))}
    writers = [models.train_b(),
               ("fit-demo", models.dataset / "rep_01.mcap", "--name", "aux", "-m", "model",
                "--samples", SAMPLES, "-j", 1),
               models.train_a(),
               ("fit-demo", models.dataset / "rep_04.mcap", "--name", "aux", "-m", "model",
                "--samples", SAMPLES, "-j", 1)]
    # Writers run for READ_SECONDS and at least one whole cycle (however slow the machine);
    # the readers run as long as the writers do.
    deadline = time.monotonic() + READ_SECONDS
    stop = tmp_path.parent / f"{tmp_path.name}.stop"
    hammer = subprocess.Popen([sys.executable, "-c", HAMMER, str(model), str(stop),
                               json.dumps(classifiers)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    seen: Counter[str] = Counter()
    writes: list[str] = []
    failures: list[str] = []

    def write_loop() -> None:
        i = 0
        while (time.monotonic() < deadline or i < len(writers)) and not failures:
            result = run_mapcli(*writers[i % len(writers)], cwd=tmp_path, process=True)
            if result.returncode != 0:
                failures.append(f"writer {writers[i % len(writers)][:2]}: {result.stderr}")
            writes.append(str(writers[i % len(writers)][0]))
            i += 1

    def read_loop() -> None:
        while writer.is_alive() and not failures:
            result = run_mapcli(*models.assess(), cwd=tmp_path, process=True)
            got = records(result.stdout, keep_model=False) if result.stdout else []
            names = [name for name, lines in expected.items() if got == lines]
            code = 1 if any(r["verdict"] == "fail" for r in got) else 0
            if result.returncode != code or result.stderr or not names:
                failures.append(f"assess exit {result.returncode}: {result.stderr}"
                                f"{result.stdout[:300]}")
                return
            seen[names[0]] += 1

    writer = threading.Thread(target=write_loop)
    threads = [writer] + [threading.Thread(target=read_loop) for _ in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    stop.touch()
    out, err = hammer.communicate(timeout=60)
    assert not failures, failures
    assert hammer.returncode == 0, err
    hammered = json.loads(out)
    assert hammered["bad"] == [], hammered
    print(f"\n{len(writes)} writes; assess saw {dict(seen)}; the read loop: {hammered}")
    assert {"train", "fit-demo"} <= set(writes), writes
    assert set(seen) == {"A", "B"}, seen  # the assess loops did see the model change
    assert set(hammered["seen"]) == {"A", "B"} and hammered["reads"] > 100, hammered
    assert_only_model_and_leftovers(model)
    assert leftovers(model) == set()


# --------------------------------------------------------------------------- killed writers


def wait_for_staging(model: Path, before: set[str], proc: subprocess.Popen[str]) -> Path | None:
    """Spin until a new staging directory of ``model`` appears; None if ``proc`` ends first."""
    while proc.poll() is None:
        new = leftovers(model) - before
        if new:
            return model.parent / new.pop()
    return None


def assessed(models: Models, model: Path) -> list[dict[str, Any]]:
    """In-process assess of the logs, as ``--json`` records (without elapsed_s and model)."""
    from mapcli.station import load_assessor

    assessor = load_assessor(model)
    out = []
    for log in models.logs:
        record = assessor.assess(log, jobs=1).to_json()
        record.pop("elapsed_s")
        record.pop("model")
        out.append(record)
    return out


@pytest.mark.parametrize("command", ["train", "fit-demo"])
def test_a_killed_writer_leaves_the_old_model_or_the_new_one_whole(
        models: Models, tmp_path: Path, command: str) -> None:
    """SIGKILL at seeded delays across the command's run time and just after its staging
    directory appeared (mid-write); then SIGSTOP the moment it appears (the writer holds
    the lock, its files half written): readers get the old or the new model whole, a
    second writer is refused, and after the kill the next writer removes the leftovers
    and succeeds."""
    model_a = models.model_a
    if command == "train":
        args = models.train_b()
        verdicts = {"old": models.expected["A"], "new": models.expected["B"]}
    else:
        args = ("fit-demo", models.dataset / "rep_01.mcap", "--name", "aux", "-m", "model",
                "--samples", SAMPLES, "-j", 1)
        verdicts = {"old": models.expected["A"], "new": models.expected["A"]}  # aux: unused
    reference = tmp_path / "reference"  # the command run whole: the new model, its run time
    reference.mkdir()
    new_model = copy_model(model_a, reference / "model")
    begun = time.perf_counter()
    ok(run_mapcli(*args, cwd=reference, process=True))
    seconds = time.perf_counter() - begun
    known = {"old": model_state(model_a), "new": model_state(new_model)}
    if command == "train":
        assert known["new"] == model_state(models.model_b)
    assert known["old"] != known["new"]
    work = tmp_path / "work"
    work.mkdir()
    model = copy_model(model_a, work / "model")
    rng = np.random.default_rng(6 if command == "train" else 7)
    kills = [("run", float(d)) for d in sorted(rng.uniform(0.3, 1.05, KILLS) * seconds)]
    kills += [("write", float(d)) for d in rng.uniform(0.0, 0.005, KILLS_IN_WRITE)]
    outcomes: list[tuple[Any, ...]] = []
    for after, delay in kills:
        proc = start(*args, cwd=work)
        if after == "write":  # delay counts from the staging directory's appearance
            wait_for_staging(model, leftovers(model), proc)
        time.sleep(delay)
        proc.kill()
        proc.communicate()
        state = which(model_state(model), known)
        outcomes.append((after, round(delay, 4), state, len(leftovers(model))))
        assert_only_model_and_leftovers(model)
        assert assessed(models, model) == verdicts[state]  # staging dirs are not read
        if state == "new":
            copy_model(model_a, model)

    for _ in range(3):  # freeze the writer inside write_model (retried if it was too quick)
        proc = start(*args, cwd=work)
        staging = wait_for_staging(model, leftovers(model), proc)
        if staging is not None:
            break
        proc.communicate()
        copy_model(model_a, model)
    assert staging is not None, "the writer never showed a staging directory"
    os.kill(proc.pid, signal.SIGSTOP)
    try:
        with ThreadPoolExecutor(3) as pool:
            frozen_assess = pool.submit(run_mapcli, *models.assess(), cwd=work, process=True)
            frozen_info = pool.submit(run_mapcli, "info", "model", cwd=work, process=True)
            second_writer = pool.submit(run_mapcli, *models.train_a(), cwd=work, process=True)
        result = ok(frozen_assess.result(), 0, 1)
        assert result.stderr == ""
        assert records(result.stdout, keep_model=False) in (verdicts["old"], verdicts["new"])
        ok(frozen_info.result())
        assert_trouble(second_writer.result(), f"model: {LOCKED}")
    finally:
        proc.kill()
        proc.communicate()
    state = which(model_state(model), known)
    outcomes.append(("stopped", 0, state, len(leftovers(model))))
    assert staging.exists() or state == "new"
    assert_only_model_and_leftovers(model)
    assert assessed(models, model) == verdicts[state]
    print(f"\n{command}: (kill after, delay s, model then, staging dirs): {outcomes}")

    # the next writer removes every leftover and succeeds (train A: the classifier A again)
    before = model_state(model)
    ok(run_mapcli(*models.train_a(), cwd=work, process=True))
    assert siblings(model) == ["model", "model.lock"]
    assert model_state(model) == (known["old"] if command == "train" else before)
    assert assessed(models, model) == models.expected["A"]


# --------------------------------------------------------------------------- two writers


def test_two_trains_at_once_one_wins_whole_the_other_is_refused(models: Models,
                                                                 tmp_path: Path) -> None:
    """Two ``train`` processes started together on a demo-only model: one trains, the other
    exits 2 with one line naming the lock; the model is the winner's, whole."""
    known = states(models)
    commands = {"A": models.train_a(), "B": models.train_b()}
    refused: list[str] = []
    for round_ in range(4):  # two rounds, more until the trains have overlapped once
        if round_ >= 2 and refused:
            break
        work = tmp_path / f"round{round_}"
        work.mkdir()
        model = copy_model(models.base, work / "model")
        order = ["A", "B"] if round_ % 2 == 0 else ["B", "A"]
        procs = {name: start(*commands[name], cwd=work) for name in order}
        results = {}
        for name, proc in procs.items():
            out, err = proc.communicate(timeout=120)
            results[name] = subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
        codes = {name: r.returncode for name, r in results.items()}
        final = which(model_state(model), known)
        assert siblings(model) == ["model", "model.lock"]
        if sorted(codes.values()) == [0, 2]:
            loser = next(name for name, code in codes.items() if code == 2)
            assert final != loser
            assert_trouble(results[loser], f"model: {LOCKED}")
            assert results[loser].stdout == ""
            refused.append(loser)
        else:  # the second one reached the lock after the first had finished
            assert codes == {"A": 0, "B": 0}, results
    assert refused, "the trains never overlapped: no refusal to check"


# --------------------------------------------------------------------------- determinism


def test_same_inputs_give_the_same_bytes_across_runs_and_jobs(models: Models) -> None:
    """ingest npz, the model's files (manifest without its time stamps) and assess --json
    (without elapsed_s) from three runs of the same commands: --jobs 1, 2 and 1 again.
    Same bytes is a same-machine promise: all three runs are made here, in this session."""
    first, *others = models.runs
    assert [run.jobs for run in models.runs] == [1, 2, 1]

    def masked(stdout: str) -> str:
        return re.sub(r'"elapsed_s": [0-9.e-]+', '"elapsed_s": _', stdout)

    for other in others:
        assert other.npz == first.npz
        assert model_state(other.base) == model_state(first.base)
        assert model_state(other.model) == model_state(first.model)
        assert masked(other.assess_stdout) == masked(first.assess_stdout)
    raw = json.loads((first.model / "manifest.json").read_text())
    assert raw != strip_times(raw) and raw["created"]  # the time stamps are all that differ


# --------------------------------------------------------------------------- batch workers


def children_of(pid: int) -> set[int]:
    """Pids whose parent is ``pid`` (from /proc)."""
    found = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.add(int(stat.parent.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_a_killed_batch_assess_leaves_no_worker_processes(models: Models,
                                                          tmp_path: Path) -> None:
    """A station's timeout may SIGKILL ``mapcli assess``: its batch workers die with it."""
    logs = [models.dataset / f"rep_0{i}.mcap" for i in range(1, 9)] * 60
    proc = start("assess", "-m", models.model_a, "-j", 2, *logs, cwd=tmp_path)
    deadline = time.monotonic() + 60
    workers: set[int] = set()
    while len(workers) < 2 and proc.poll() is None and time.monotonic() < deadline:
        workers = children_of(proc.pid)
        time.sleep(0.05)
    assert len(workers) == 2, "the batch did not start two worker processes"
    proc.kill()
    proc.wait()  # not communicate(): orphaned workers would hold its pipes open
    for pipe in (proc.stdout, proc.stderr):
        pipe.close()  # type: ignore[union-attr]
    deadline = time.monotonic() + 10
    while any(alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = [w for w in workers if alive(w)]
    for w in left:  # do not leave them to the rest of the suite
        os.kill(w, signal.SIGKILL)
    assert not left, "batch workers outlived a killed mapcli assess"
