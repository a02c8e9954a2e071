"""The seeded generator: the sample-log layout, one run from physics to sensor, the tree.

:func:`generate_dataset_tree` writes the ``sample_logs/`` layout (one demo and its
reproductions per dataset, plus ``labels.csv`` and ``truth.csv``);
:func:`simulate_run` simulates one run: the demonstrator (:mod:`.human`) or the
robot's DMPs (:mod:`.robot`) drive the tool against a task's contact model
(:mod:`.tasks`, :mod:`.physics`), then :mod:`.sensor` records it and
:mod:`.writer` writes it. Every run draws from its own generator seeded by
(seed, task, dataset, index), so regenerating a subset gives the same bytes.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Iterable
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation

from mapcli.errors import UsageError
from mapcli.sim.human import HUMAN, demo_controller
from mapcli.sim.physics import Controller, Replay, integrate
from mapcli.sim.robot import robot_setpoints
from mapcli.sim.sensor import SimulatedRun, sense
from mapcli.sim.tasks import FAILURE_MODES, make_env, random_start, robot_gains
from mapcli.sim.writer import write_run_mcap

TASKS = ("square_snap_fit", "round_snap_fit", "screwing", "tweeter_snap_fit", "speaker_screwing")
Kind = Literal["demo", "reproduction"]

#: task -> (datasets, successes per dataset, failures per dataset by mode)
LAYOUT: dict[str, tuple[int, int, dict[str, int]]] = {
    "square_snap_fit": (3, 10, {"jam": 6, "partial_snap": 4}),
    "round_snap_fit": (3, 10, {"snap_missed": 5, "yaw_misaligned": 2, "edge_latch": 3}),
    "screwing": (3, 10, {"flat_surface": 3, "detached": 2, "cross_thread": 2, "stripped": 3}),
    "tweeter_snap_fit": (1, 13, {"jam": 1, "partial_snap": 1}),
    "speaker_screwing": (1, 7, {"not_seated": 4, "stripped": 4}),
}


def run_rng(seed: int, task: str, dataset: int, index: int) -> np.random.Generator:
    """The generator of run ``index`` (0 = demo) of ``dataset`` of ``task``."""
    return np.random.default_rng([seed, zlib.crc32(task.encode()), dataset, index])


def simulate_run(task: str, *, kind: Kind, success: bool, demo_style: int,
                 rng: np.random.Generator, demo: SimulatedRun | None = None,
                 failure_mode: str | None = None) -> SimulatedRun:
    """Simulate one demo or reproduction of ``task``.

    A reproduction replays DMPs learned from ``demo`` (a demo of ``demo_style`` is
    simulated from ``rng`` if none is given). Failures use ``failure_mode`` (one of
    ``tasks.FAILURE_MODES[task]``) or one drawn from ``rng``. Parameters are
    redrawn until the physical outcome matches ``success``.
    """
    _check_task(task)
    if kind not in ("demo", "reproduction"):
        raise UsageError(f"unknown run kind {kind!r}; use 'demo' or 'reproduction'")
    if kind == "demo" and not success:
        raise UsageError("demos are successes; pass success=True for kind='demo'")
    modes = FAILURE_MODES[task]
    if success:
        mode = "ok"
    else:
        mode = failure_mode or str(rng.choice(modes))
        if mode not in modes:
            raise UsageError(f"unknown failure mode {mode!r} for {task}; "
                             f"available: {', '.join(modes)}")
    if kind == "reproduction" and demo is None:
        demo = simulate_run(task, kind="demo", success=True, demo_style=demo_style, rng=rng)
    for _ in range(40):
        goal_p, goal_r = _random_goal(rng)
        start = random_start(rng)
        env, seat = make_env(task, rng, kind=kind, mode=mode)
        if kind == "demo":
            ctrl: Controller = demo_controller(task, demo_style, rng, start, n_max=16000)
            gains = HUMAN
        else:
            assert demo is not None
            ctrl = Replay(*robot_setpoints(task, demo, start, rng))
            gains = robot_gains(task)
        traj = integrate(ctrl, env, gains, s0=start[:3], n_max=16000)
        end = np.linalg.norm(traj.position_m[-1])
        if traj.outcome != mode or (success and end > 0.9e-3) or (mode == "jam" and end < 2e-3):
            continue
        return sense(traj, task=task, kind=kind, mode=mode, demo_style=demo_style,
                      goal_p=goal_p, goal_r=goal_r, seat=seat, rng=rng)
    raise RuntimeError(f"simulation of {task} {kind} {mode} did not reach its outcome")  # a bug


def _random_goal(rng: np.random.Generator) -> tuple[np.ndarray, Rotation]:
    """Fixture pose in ``base_link``: tool pointing down (180 deg about x), per-run yaw,
    a small tilt."""
    p = np.array([rng.uniform(0.45, 0.65), rng.uniform(-0.2, 0.2), rng.uniform(0.05, 0.2)])
    tilt = rng.normal(0.0, math.radians(0.7), 3) * np.array([1.0, 1.0, 0.0])
    r = (Rotation.from_euler("z", rng.uniform(-math.pi / 6, math.pi / 6))
         * Rotation.from_euler("x", math.pi) * Rotation.from_rotvec(tilt))
    return p, r


def _check_task(task: str) -> None:
    if task not in TASKS:
        raise UsageError(f"unknown task {task!r}; available: {', '.join(TASKS)}")


def dataset_plan(task: str, dataset: int, *, seed: int = 0) -> list[str]:
    """The outcome of each reproduction of a dataset, in log order: ``"ok"`` or a
    failure mode; a seeded shuffle of the counts in :data:`LAYOUT`."""
    _, n_ok, failures = LAYOUT[task]
    plan = ["ok"] * n_ok + [m for m, c in failures.items() for _ in range(c)]
    order = run_rng(seed, task, dataset, 10_000).permutation(len(plan))
    return [plan[i] for i in order]


def generate_dataset(out_dir: Path, task: str, dataset: int, *, seed: int = 0) -> list[Path]:
    """Write ``demo.mcap``, ``rep_NN.mcap``, ``labels.csv`` and ``truth.csv`` of one
    dataset into ``out_dir``; returns the paths written."""
    _check_task(task)
    n_datasets = LAYOUT[task][0]
    if not 1 <= dataset <= n_datasets:
        raise UsageError(f"{task} has datasets 1..{n_datasets}, not {dataset}")
    style = dataset if n_datasets > 1 else 1
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    demo = simulate_run(task, kind="demo", success=True, demo_style=style,
                        rng=run_rng(seed, task, dataset, 0))
    written = [out_dir / "demo.mcap"]
    write_run_mcap(written[0], demo)
    labels = ["log,label"]
    truth = ["log,label,failure_mode,lateral_seat_error_mm,height_seat_error_mm"]
    for i, mode in enumerate(dataset_plan(task, dataset, seed=seed), start=1):
        run = simulate_run(task, kind="reproduction", success=mode == "ok", demo_style=style,
                           rng=run_rng(seed, task, dataset, i), demo=demo,
                           failure_mode=None if mode == "ok" else mode)
        name = f"rep_{i:02d}.mcap"
        write_run_mcap(out_dir / name, run)
        written.append(out_dir / name)
        label = "success" if run.success else "failure"
        labels.append(f"{name},{label}")
        e = run.seat_error_m * 1e3
        truth.append(f"{name},{label},{run.failure_mode},{math.hypot(e[0], e[1]):.2f},{e[2]:.2f}")
    for name, lines in (("labels.csv", labels), ("truth.csv", truth)):
        (out_dir / name).write_text("\n".join(lines) + "\n", encoding="utf-8", newline="\n")
        written.append(out_dir / name)
    return written


def generate_dataset_tree(out_dir: Path, *, seed: int = 0, tasks: Iterable[str] = TASKS,
                          datasets: Iterable[int] | None = None) -> list[Path]:
    """Write the ``sample_logs`` layout under ``out_dir``: ``<task>/dataset<k>/...``.

    ``tasks`` and ``datasets`` (1-based; those a task lacks are skipped) select a
    subset; each dataset's files are identical to those of the full tree.
    """
    tasks = list(tasks)
    for task in tasks:
        _check_task(task)
    wanted = None if datasets is None else set(datasets)
    written: list[Path] = []
    for task in tasks:
        for k in range(1, LAYOUT[task][0] + 1):
            if wanted is None or k in wanted:
                written += generate_dataset(Path(out_dir) / task / f"dataset{k}", task, k,
                                            seed=seed)
    return written
