"""Real HIRO snap-fit logs (HIRO_SA_DATA) as ROS 2 MCAP datasets for ``mapcli evaluate``.

Source and credit
-----------------
github:HongminWu/HIRO_SA_DATA, folders ``REAL_HIRO_ONE_SA_SUCCESS`` (AIST Tsukuba,
recorded 2012) and ``REAL_HIRO_ONE_SA_ERROR_CHARAC`` (recorded 2016): HIRO's right
arm snaps a male camera part (4 snaps) into a female part fixed to the table. Data by
the HIRO_SA_DATA authors (Hongmin Wu, Juan Rojas and colleagues), made available
under the Open Database License (ODbL 1.0, http://opendatacommons.org/licenses/odbl/1.0/;
contents under the DbCL 1.0), see ``REAL_HIRO_ONE_SA_ERROR_CHARAC/license.txt``.
The converted logs are a derived database: share them only under ODbL, crediting
HIRO_SA_DATA. Neither the data nor the converted logs are committed to mapcli;
this script is a benchmark tool, not a dependency of mapcli.

    git clone https://github.com/HongminWu/HIRO_SA_DATA /work/hiro_data
    python benchmarks/hiro_to_mcap.py /work/hiro_data /work/hiro_mcap
    mapcli evaluate /work/hiro_mcap/hiro_snap_fit/dataset* --baselines

What is read (each run folder; whitespace-separated text, times in seconds from the
run's start, 200 Hz):

* ``R_Torques.dat``: ``t Fx Fy Fz Mx My Mz``, the wrench in the end-effector frame
  (N, N m) -> ``/hiro/rarm/wrench`` (geometry_msgs/msg/WrenchStamped);
* ``R_CartPos.dat``: ``t x y z r p y``, the end-effector pose in the robot frame
  (m, rad; R = Rz(y) Ry(p) Rx(r), the only reading under which the orientation is
  continuous through the pitch = -90 deg singularity the task passes) ->
  ``/hiro/rarm/tool_pose`` (geometry_msgs/msg/PoseStamped), quaternions kept in one
  hemisphere from sample to sample.

Header stamps and log times: the folder's recording date (00:00 UTC; the time of
day is not recorded) plus the data's time column.

Choices (see the report in ``README.txt`` written beside the datasets):

* Pose jump. Every run's position jumps by about 5.5 cm within one 5 ms sample at
  its first state transition (a change of reference point in the controller; the
  wrench shows nothing). The data's authors removed it in ``CartPosCorrected.dat``
  (successes only) by subtracting that one-sample step from every later sample.
  This script applies that same rule to every run (``--raw-pose`` keeps the raw
  pose) and checks it against ``CartPosCorrected.dat`` wherever that file exists.
* Two success conditions. ``S-02``..``S-21`` (state transitions at 7.1, 15.4,
  16.3 s; the arm retracts after mating) and ``S-22``..``S-46`` (transitions at
  about 5.1, 5.1, 11.8 s; the runs end mated and at rest) are two controller
  variants: one dataset each (``dataset1``, ``dataset2``). The demonstration is
  each condition's first run (``S-02``, ``S-22``), the rest are reproductions.
* Failures. The 2016 folders ``HIRO_ERROR-06``..``17`` have a pose; ``02``..``05``
  have no ``R_CartPos.dat`` and are skipped. The failures alternate between the
  datasets (06, 08, .. -> dataset1; 07, 09, .. -> dataset2) so that the ``demos``
  protocol never tests a run it trained on.
* Goal. The data has no commanded end pose. The goal is the mean final pose of the
  ``S-22``..``S-46`` successes (which end mated; the ``S-02``..``S-21`` runs pass
  the same pose within 4 mm before retracting), written as one
  ``/hiro/rarm/goal_pose`` message at the start of every log, so that a failure is
  measured against where the part should go, not where it stopped.
* Confound. Successes (2012) and failures (2016) were recorded four years apart:
  the failures start elsewhere, touch the part about 5 cm higher, and every
  recording stops at 10 s while successes last 22 to 84 s. Trivial features
  (duration, final distance to the goal, peak force) separate them; the script
  prints their leave-one-out accuracy so mapcli's numbers can be read beside it.

Output (deterministic: the same input gives byte-identical files)::

    OUT_DIR/hiro_snap_fit/dataset{1,2}/demo.mcap, rep_NN.mcap, labels.csv, sources.csv
    OUT_DIR/hiro_snap_fit/README.txt   (sources, goal, counts, trivial baseline)

Each ``.mcap`` is the storage file of a rosbag2 bag written by the independent
``rosbags`` writer (``pip install rosbags``; in mapcli's ``test`` extra).

Measured once (mapcli 0.1.0, ``evaluate --baselines``; dataset1 25 reps, 19 of them
successes, dataset2 30 reps, 24 successes, so always-pass scores 76% / 80%):
leave-one-out paper 72.0% / 90.0%, bhattacharyya 96.0% / 86.7%, predictive 92.0% /
96.7%, envelope 100% / 100%, DTW 1-NN 100% / 96.7%; the trivial features score 100%
on both, from the duration or the peak force alone. On this data the failures are
told apart by the 2012/2016 differences, so it shows that mapcli runs on real logs,
not how well it detects failed snaps.
"""

from __future__ import annotations

import argparse
import calendar
import re
import shutil
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

SUCCESS_DIR = "REAL_HIRO_ONE_SA_SUCCESS"
FAILURE_DIR = "REAL_HIRO_ONE_SA_ERROR_CHARAC"
TASK = "hiro_snap_fit"
WRENCH_TOPIC = "/hiro/rarm/wrench"
POSE_TOPIC = "/hiro/rarm/tool_pose"
GOAL_TOPIC = "/hiro/rarm/goal_pose"
WRENCH_FRAME, POSE_FRAME = "rarm_end_effector", "hiro_base"
JUMP_M = 0.01  # a 1 cm step in 5 ms (2 m/s) is not a motion of HIRO's arm in this task
SECOND_CONDITION = 22  # S-22 onwards: the second controller variant


@dataclass(frozen=True)
class HiroRun:
    """One run folder: wrench (n, 6) at ``wrench_t`` s, pose (m, 7) xyz + xyzw at ``pose_t`` s."""

    name: str
    success: bool
    stamp0_ns: int       # the recording date, 00:00 UTC
    wrench_t: np.ndarray
    wrench: np.ndarray
    pose_t: np.ndarray
    pose: np.ndarray
    jumps: tuple[float, ...]  # times (s) of the removed one-sample position steps

    @property
    def number(self) -> int:
        return int(self.name.rsplit("-", 1)[1])

    @property
    def duration(self) -> float:
        return float(self.pose_t[-1] - self.pose_t[0])


def _table(path: Path, columns: int) -> np.ndarray:
    """A whitespace-separated numeric table with ``columns`` columns; (n, columns)."""
    data = np.loadtxt(path, ndmin=2)
    if data.shape[1] != columns or len(data) < 2:
        raise ValueError(f"{path}: expected {columns} columns, got shape {data.shape}")
    if np.any(np.diff(data[:, 0]) <= 0):
        raise ValueError(f"{path}: time column not strictly increasing")
    return data


def remove_jumps(position: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Subtract every one-sample step larger than :data:`JUMP_M` from the samples after it.

    The rule of the data's own ``CartPosCorrected.dat``. ``position``: (m, 3).
    Returns the corrected (m, 3) positions and the indices (k,) of the removed steps.
    """
    fixed = position.copy()
    steps = np.flatnonzero(np.linalg.norm(np.diff(position, axis=0), axis=1) > JUMP_M) + 1
    for k in steps:
        fixed[k:] -= fixed[k] - fixed[k - 1]
    return fixed, steps


def continuous_quaternions(rpy: np.ndarray) -> np.ndarray:
    """(m, 3) roll pitch yaw (R = Rz Ry Rx) -> (m, 4) x y z w, kept in one hemisphere."""
    q = Rotation.from_euler("xyz", rpy).as_quat()
    flips = np.concatenate([[False], np.einsum("ij,ij->i", q[1:], q[:-1]) < 0])
    return q * np.where(np.logical_xor.accumulate(flips), -1.0, 1.0)[:, None]


def read_run(folder: Path, *, success: bool, raw_pose: bool = False) -> HiroRun:
    """Read one run folder (see the module docstring)."""
    date = re.match(r"(\d{4})(\d{2})(\d{2})-", folder.name)
    if date is None:
        raise ValueError(f"{folder}: folder name does not start with a date YYYYMMDD-")
    year, month, day = (int(g) for g in date.groups())
    stamp0 = calendar.timegm((year, month, day, 0, 0, 0)) * 1_000_000_000
    wrench = _table(folder / "R_Torques.dat", 7)
    pose = _table(folder / "R_CartPos.dat", 7)
    position, steps = remove_jumps(pose[:, 1:4])
    corrected = folder / "CartPosCorrected.dat"
    if corrected.exists():  # the authors' own correction: ours must reproduce it
        theirs = np.loadtxt(corrected, ndmin=2)[: len(pose)]
        if not np.allclose(theirs[:, 1:4], position[: len(theirs)], atol=1e-9, rtol=0):
            raise ValueError(f"{folder}: jump removal does not reproduce CartPosCorrected.dat")
    if raw_pose:
        position = pose[:, 1:4]
    return HiroRun(folder.name, success, stamp0, wrench[:, 0], wrench[:, 1:], pose[:, 0],
                   np.hstack([position, continuous_quaternions(pose[:, 4:7])]),
                   tuple(float(pose[k, 0]) for k in steps))


def mean_pose(poses: np.ndarray) -> np.ndarray:
    """Mean of (n, 7) poses: mean position, principal eigenvector quaternion (w >= 0); (7,)."""
    q = poses[:, 3:]
    _, vectors = np.linalg.eigh(q.T @ q)
    mean_q = vectors[:, -1] * (1.0 if vectors[3, -1] >= 0 else -1.0)
    return np.concatenate([poses[:, :3].mean(axis=0), mean_q / np.linalg.norm(mean_q)])


def write_mcap(path: Path, run: HiroRun, goal: np.ndarray) -> None:
    """Write ``run`` and ``goal`` (7,) as one ROS 2 MCAP file with the rosbags writer."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    time_t, header_t = types["builtin_interfaces/msg/Time"], types["std_msgs/msg/Header"]
    vector3, point = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Point"]
    quaternion, pose_t = types["geometry_msgs/msg/Quaternion"], types["geometry_msgs/msg/Pose"]
    wrench_t, wrench_stamped = types["geometry_msgs/msg/Wrench"], types[
        "geometry_msgs/msg/WrenchStamped"]
    pose_stamped = types["geometry_msgs/msg/PoseStamped"]

    def header(t_ns: int, frame: str) -> Any:
        sec, nsec = divmod(t_ns, 1_000_000_000)
        return header_t(stamp=time_t(sec=sec, nanosec=nsec), frame_id=frame)

    def pose_msg(t_ns: int, v: Sequence[float]) -> Any:
        return pose_stamped(header=header(t_ns, POSE_FRAME), pose=pose_t(
            position=point(x=v[0], y=v[1], z=v[2]),
            orientation=quaternion(x=v[3], y=v[4], z=v[5], w=v[6])))

    def wrench_msg(t_ns: int, v: Sequence[float]) -> Any:
        return wrench_stamped(header=header(t_ns, WRENCH_FRAME), wrench=wrench_t(
            force=vector3(x=v[0], y=v[1], z=v[2]), torque=vector3(x=v[3], y=v[4], z=v[5])))

    def ns(t: np.ndarray) -> list[int]:
        return (run.stamp0_ns + np.round(t * 1e9).astype(np.int64)).tolist()

    # (log time, stream, index): messages in time order, goal first (it is commanded).
    wrench_ns, pose_ns = ns(run.wrench_t), ns(run.pose_t)
    events = [(pose_ns[0], 0, 0)]
    events += [(t, 1, i) for i, t in enumerate(wrench_ns)]
    events += [(t, 2, i) for i, t in enumerate(pose_ns)]
    events.sort()
    wrench, pose, goal_v = run.wrench.tolist(), run.pose.tolist(), goal.tolist()
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / path.stem
        with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            connections = [
                writer.add_connection(GOAL_TOPIC, "geometry_msgs/msg/PoseStamped", typestore=store),
                writer.add_connection(WRENCH_TOPIC, "geometry_msgs/msg/WrenchStamped",
                                      typestore=store),
                writer.add_connection(POSE_TOPIC, "geometry_msgs/msg/PoseStamped", typestore=store)]
            for t, stream, i in events:
                if stream == 0:
                    msg, kind = pose_msg(t, goal_v), "geometry_msgs/msg/PoseStamped"
                elif stream == 1:
                    msg, kind = wrench_msg(t, wrench[i]), "geometry_msgs/msg/WrenchStamped"
                else:
                    msg, kind = pose_msg(t, pose[i]), "geometry_msgs/msg/PoseStamped"
                writer.write(connections[stream], t, store.serialize_cdr(msg, kind))
        (storage,) = bag.glob("*.mcap")
        path.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(storage), path)


# --------------------------------------------------------------------------- trivial baseline

TRIVIAL = ("duration_s", "final_goal_distance_m", "peak_force_n")


def trivial_features(run: HiroRun, goal: np.ndarray) -> np.ndarray:
    """(3,) duration, final distance to the goal, peak force magnitude."""
    return np.array([run.duration, float(np.linalg.norm(run.pose[-1, :3] - goal[:3])),
                     float(np.linalg.norm(run.wrench[:, :3], axis=1).max())])


def _gnb_predict(x: np.ndarray, y: np.ndarray, test: np.ndarray) -> np.ndarray:
    """Gaussian Naive Bayes (equal priors as observed, variance floor): p(success); (m,)."""
    if y.all() or not y.any():
        return np.full(len(test), float(y[0]))
    log_p = []
    for cls in (False, True):
        xc = x[y == cls]
        var = xc.var(axis=0) + 1e-9 * x.var(axis=0).max() + 1e-12
        log_p.append(np.log(len(xc) / len(x)) - 0.5 * np.sum(
            np.log(2 * np.pi * var) + (test - xc.mean(axis=0)) ** 2 / var, axis=1))
    return 1.0 / (1.0 + np.exp(np.clip(log_p[0] - log_p[1], -700, 700)))


def _stump_predict(x: np.ndarray, y: np.ndarray, test: np.ndarray) -> np.ndarray:
    """One threshold on one feature, direction and cut maximising training accuracy; (m,)."""
    cuts = np.unique(x)
    cuts = np.concatenate([[cuts[0] - 1], 0.5 * (cuts[1:] + cuts[:-1]), [cuts[-1] + 1]])
    best = max(((np.mean((s * x <= s * c) == y), s, c) for c in cuts for s in (1, -1)),
               key=lambda r: r[0])
    return (best[1] * test <= best[1] * best[2]).astype(float)


def trivial_report(datasets: Sequence[tuple[str, np.ndarray, np.ndarray]]) -> list[str]:
    """Leave-one-out (per dataset) and train-on-one/test-other accuracies, as text lines."""
    lines = ["method,protocol,dataset,accuracy,n"]
    methods = [("gnb(" + "+".join(TRIVIAL) + ")", slice(None), _gnb_predict)]
    methods += [(f"stump({name})", slice(j, j + 1), _stump_predict)
                for j, name in enumerate(TRIVIAL)]
    for label, cols, predict in methods:
        for name, x, y in datasets:
            xs = x[:, cols]
            p = np.array([predict(np.delete(xs, i, 0), np.delete(y, i), xs[i:i + 1])[0]
                          if xs.shape[1] > 1 else
                          predict(np.delete(xs[:, 0], i), np.delete(y, i), xs[i:i + 1, 0])[0]
                          for i in range(len(y))])
            lines.append(f"{label},loo,{name},{np.mean((p >= 0.5) == y):.3f},{len(y)}")
        for name, x, y in datasets:
            others = [(ox, oy) for oname, ox, oy in datasets if oname != name]
            if not others:
                continue
            tx = np.vstack([ox for ox, _ in others])[:, cols]
            ty = np.concatenate([oy for _, oy in others])
            xs = x[:, cols]
            p = predict(xs, y, tx) if xs.shape[1] > 1 else predict(xs[:, 0], y, tx[:, 0])
            lines.append(f"{label},demos,{name},{np.mean((p >= 0.5) == ty):.3f},{len(ty)}")
    return lines


# --------------------------------------------------------------------------- main


def convert(src: Path, out: Path, *, raw_pose: bool = False) -> list[str]:
    """Write the datasets under ``out/hiro_snap_fit``; returns the README lines."""
    successes = [read_run(d, success=True, raw_pose=raw_pose)
                 for d in sorted((src / SUCCESS_DIR).iterdir()) if (d / "R_CartPos.dat").exists()]
    failure_dirs = sorted(d for d in (src / FAILURE_DIR).iterdir() if d.is_dir())
    skipped = [d.name for d in failure_dirs if not (d / "R_CartPos.dat").exists()]
    failures = [read_run(d, success=False, raw_pose=raw_pose)
                for d in failure_dirs if (d / "R_CartPos.dat").exists()]
    groups = [[r for r in successes if r.number < SECOND_CONDITION],
              [r for r in successes if r.number >= SECOND_CONDITION]]
    goal = mean_pose(np.array([r.pose[-1] for r in groups[1]]))
    task_dir = out / TASK
    if task_dir.exists():
        shutil.rmtree(task_dir)
    readme = [
        "HIRO snap-fit datasets converted from github:HongminWu/HIRO_SA_DATA (ODbL 1.0;",
        "data by the HIRO_SA_DATA authors). Written by benchmarks/hiro_to_mcap.py"
        + (" --raw-pose" if raw_pose else "") + ".",
        f"goal (mean final pose of {groups[1][0].name}..{groups[1][-1].name}): "
        + ",".join(f"{v:.6f}" for v in goal),
        f"failures skipped (no R_CartPos.dat): {', '.join(skipped) or 'none'}", ""]
    trivial = []
    for k, group in enumerate(groups, start=1):
        mine = failures[k - 1::2]
        demo, reps = group[0], group[1:] + mine
        folder = task_dir / f"dataset{k}"
        write_mcap(folder / "demo.mcap", demo, goal)
        labels, sources = ["log,label"], ["log,source,label,duration_s,jumps_s"]
        sources.append(f"demo.mcap,{demo.name},success,{demo.duration:.3f},"
                       + " ".join(f"{t:.3f}" for t in demo.jumps))
        for i, run in enumerate(reps, start=1):
            name = f"rep_{i:02d}.mcap"
            write_mcap(folder / name, run, goal)
            label = "success" if run.success else "failure"
            labels.append(f"{name},{label}")
            sources.append(f"{name},{run.name},{label},{run.duration:.3f},"
                           + " ".join(f"{t:.3f}" for t in run.jumps))
        for fname, lines in (("labels.csv", labels), ("sources.csv", sources)):
            (folder / fname).write_text("\n".join(lines) + "\n", encoding="utf-8")
        readme.append(f"dataset{k}: demo {demo.name}; {len(group) - 1} successes "
                      f"({group[1].name}..{group[-1].name}), {len(mine)} failures "
                      f"({', '.join(r.name for r in mine)})")
        trivial.append((f"dataset{k}", np.array([trivial_features(r, goal) for r in reps]),
                        np.array([r.success for r in reps])))
    readme += ["", "Trivial-features baseline (features: " + ", ".join(TRIVIAL) + "):"]
    readme += trivial_report(trivial)
    (task_dir / "README.txt").write_text("\n".join(readme) + "\n", encoding="utf-8")
    return readme


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("src", type=Path, help="HIRO_SA_DATA checkout")
    parser.add_argument("out", type=Path, help="output folder (outside the repository)")
    parser.add_argument("--raw-pose", action="store_true",
                        help="keep R_CartPos.dat's position jump (default: remove it)")
    args = parser.parse_args(argv)
    for sub in (SUCCESS_DIR, FAILURE_DIR):
        if not (args.src / sub).is_dir():
            print(f"Error: {args.src / sub} not found; give a HIRO_SA_DATA checkout",
                  file=sys.stderr)
            return 2
    try:
        print("\n".join(convert(args.src, args.out, raw_pose=args.raw_pose)))
    except (OSError, ValueError) as exc:
        print(f"Error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
