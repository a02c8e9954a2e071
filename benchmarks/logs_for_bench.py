"""Write the synthetic ROS 2 logs the ingest benchmarks read (not a benchmark itself).

``write_log(path, seconds)`` writes ``seconds`` of F/T (WrenchStamped) at
1 kHz and pose (PoseStamped) at 100 Hz, plus a goal, with the test suite's
real writer (``tests/helpers/writers.py`` ``write_ros2_log``, i.e. ``mcap_ros2.writer``),
zstd chunks of 1 MiB as a recorder writes them. Logs are cached by name in
the work folder, so a rerun does not rewrite them.

    python benchmarks/logs_for_bench.py /tmp/mapcli-bench 10 60 600
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
FT_HZ = 1000
POSE_HZ = 100
CHUNK_SIZE = 1 << 20


def log_path(workdir: Path, seconds: int) -> Path:
    return workdir / f"ft{FT_HZ}hz_pose{POSE_HZ}hz_{seconds}s.mcap"


def write_log(workdir: Path, seconds: int) -> Path:
    """The cached log of ``seconds`` s (written on first use)."""
    path = log_path(workdir, seconds)
    if path.exists():
        return path
    sys.path.insert(0, str(REPO / "tests"))
    from helpers.writers import T0_NS, write_ros2_log

    workdir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seconds)
    n_w, n_p = seconds * FT_HZ, seconds * POSE_HZ
    wrench_t = T0_NS + np.arange(n_w, dtype=np.int64) * (1_000_000_000 // FT_HZ)
    pose_t = T0_NS + np.arange(n_p, dtype=np.int64) * (1_000_000_000 // POSE_HZ)
    wrench = rng.normal(0.0, [5, 5, 10, 0.5, 0.5, 0.2], size=(n_w, 6))
    q = rng.normal(size=(n_p, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    position = np.cumsum(rng.normal(0, 1e-4, size=(n_p, 3)), axis=0) + [0.4, 0.0, 0.3]
    pose = np.hstack([position, q])
    goal = pose[-1].copy()
    tmp = path.with_suffix(".part")
    write_ros2_log(tmp, wrench_t_ns=wrench_t, wrench=wrench, pose_t_ns=pose_t, pose=pose,
                   goal=goal, header_offset_ns=1_000_000, log_time_jitter_ns=200_000,
                   seed=seconds, chunk_size=CHUNK_SIZE)
    tmp.rename(path)
    return path


if __name__ == "__main__":
    folder = Path(sys.argv[1])
    for arg in sys.argv[2:]:
        print(write_log(folder, int(arg)))
