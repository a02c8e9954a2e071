"""The F/T sensor, the robot driver and the recorder: a trajectory becomes a log's streams.

Times are integer nanoseconds on two clocks: the receive time (MCAP log time)
and the header stamp of the sender (the robot controller, which stamps both
streams).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from mapcli.sim.physics import DT, Trajectory

FT_DECIMATION = 4  # 1 kHz simulation -> 250 Hz F/T
POSE_DECIMATION = 10  # -> 100 Hz pose
SENSOR_CLOCK_OFFSET_S = 0.8  # header clock (robot controller, stamps both streams) minus log clock
FORCE_LSB, TORQUE_LSB, POSITION_LSB, QUAT_LSB = 2.0**-6, 2.0**-10, 2.0**-17, 2.0**-20
SENSOR_TO_TCP_M = 0.12  # the wrench is about the sensor origin, 12 cm behind the TCP
TOOL_MASS_KG = 0.2  # tool and part beyond the sensor, centre of mass half-way to the TCP
RECORD_TAIL_S = 0.3


@dataclass(frozen=True, eq=False)
class SimulatedRun:
    """One simulated log, as it will be written.

    Times are integer nanoseconds: ``*_log_ns`` the receive time (MCAP log time),
    ``*_stamp_ns`` the header stamp on the sender's clock.

    Attributes:
        wrench: ndarray of shape (n_ft, 6): force (N), torque (N m) the tool exerts
            on the part, sensor frame (z along the tool, into the part).
        position_m: ndarray of shape (n_pose, 3), tool centre point in ``base_link``.
        orientation_xyzw: ndarray of shape (n_pose, 4), with random sign flips.
        goal_position_m: ndarray of shape (3,), commanded goal.
        goal_orientation_xyzw: ndarray of shape (n_goal, 4), the goal per message.
        seat_error_m: ndarray of shape (3,), where the part truly seats in the goal
            frame (ground truth, not in the log).
        approach_end_s: simulation time where the approach ends and the insertion
            primitive starts (ground truth, not in the log).
    """

    task: str
    kind: str
    success: bool
    demo_style: int
    failure_mode: str
    wrench_log_ns: np.ndarray
    wrench_stamp_ns: np.ndarray
    wrench: np.ndarray
    pose_log_ns: np.ndarray
    pose_stamp_ns: np.ndarray
    position_m: np.ndarray
    orientation_xyzw: np.ndarray
    goal_log_ns: np.ndarray
    goal_stamp_ns: np.ndarray
    goal_position_m: np.ndarray
    goal_orientation_xyzw: np.ndarray
    seat_error_m: np.ndarray
    approach_end_s: float


def sense(traj: Trajectory, *, task: str, kind: str, mode: str, demo_style: int,
           goal_p: np.ndarray, goal_r: Rotation, seat: np.ndarray,
           rng: np.random.Generator) -> SimulatedRun:
    """Sensor and recorder model: F/T in the sensor frame (block-averaged to 250 Hz,
    tare bias, gravity residual, noise, 1/64 N and 1/1024 N m steps), the pose at
    100 Hz, clocks with offsets, receive jitter, quaternion signs."""
    n = len(traj.t_s) - len(traj.t_s) % FT_DECIMATION
    rel = Rotation.from_rotvec(traj.rotvec[:n])
    contact = rel.inv().apply(traj.wrench[:n, :3])
    inertia = TOOL_MASS_KG * rel.inv().apply(traj.accel[:n])  # the sensor also accelerates the tool
    force = contact + inertia
    torque = rel.inv().apply(traj.wrench[:n, 3:])
    torque += np.cross([0.0, 0.0, SENSOR_TO_TCP_M], contact)
    torque += np.cross([0.0, 0.0, SENSOR_TO_TCP_M / 2], inertia)
    world = goal_r * rel
    g = world.inv().apply([0.0, 0.0, -9.81])
    force += rng.normal(0.0, 0.01) * (g - g[0])  # tare at the start, tool mass slightly off
    w = np.hstack([force, torque]).reshape(-1, FT_DECIMATION, 6).mean(axis=1)
    w += np.concatenate([rng.normal(0, 0.15, 2), rng.normal(0, 0.25, 1), rng.normal(0, 4e-3, 3)])
    w += rng.normal(size=w.shape) * np.array([0.06, 0.06, 0.1, 3e-3, 3e-3, 2e-3])
    w[:, :3] = np.round(w[:, :3] / FORCE_LSB) * FORCE_LSB
    w[:, 3:] = np.round(w[:, 3:] / TORQUE_LSB) * TORQUE_LSB
    t_ft = (np.arange(len(w)) + 1) * FT_DECIMATION * DT

    idx = np.arange(0, len(traj.t_s), POSE_DECIMATION)
    t_pose = traj.t_s[idx]
    p = goal_p + goal_r.apply(traj.position_m[idx] + rng.normal(0, 5e-6, (len(idx), 3)))
    p = np.round(p / POSITION_LSB) * POSITION_LSB
    noise = Rotation.from_rotvec(rng.normal(0, 3e-5, (len(idx), 3)))
    q = _quantize_quat((goal_r * Rotation.from_rotvec(traj.rotvec[idx]) * noise).as_quat())
    flips = rng.uniform(size=len(q)) < 0.08
    flips[int(rng.integers(len(q)))] = True
    q[flips] *= -1.0

    t_end = traj.t_s[-1] + RECORD_TAIL_S
    t_goal = np.arange(0.02, t_end, 1.0)
    gq = np.repeat(_quantize_quat(goal_r.as_quat())[None], len(t_goal), axis=0)
    gq[rng.uniform(size=len(gq)) < 0.5] *= -1.0

    t0 = int(1_718_000_000 + rng.integers(0, 90 * 86400)) * 10**9
    ft_off = SENSOR_CLOCK_OFFSET_S + rng.uniform(-0.02, 0.02)
    robot_off = ft_off  # one sensor clock stamps both streams

    def stamps(t: np.ndarray, offset: float) -> np.ndarray:
        return t0 + np.round((t + offset) * 1e9).astype(np.int64)

    def received(t: np.ndarray, base_s: float, jitter_s: float) -> np.ndarray:
        lat = base_s + rng.gamma(2.0, jitter_s / 2.0, len(t))
        return np.maximum.accumulate(t0 + np.round((t + lat) * 1e9).astype(np.int64))

    return SimulatedRun(
        task=task, kind=kind, success=traj.success, demo_style=demo_style,
        failure_mode="" if mode == "ok" else mode,
        wrench_log_ns=received(t_ft, 0.4e-3, 0.6e-3), wrench_stamp_ns=stamps(t_ft, ft_off),
        wrench=w,
        pose_log_ns=received(t_pose, 1.0e-3, 1.6e-3), pose_stamp_ns=stamps(t_pose, robot_off),
        position_m=p, orientation_xyzw=q,
        goal_log_ns=received(t_goal, 1.0e-3, 1.6e-3),
        goal_stamp_ns=np.full(len(t_goal), stamps(np.zeros(1), robot_off)[0]),
        goal_position_m=np.round(goal_p / POSITION_LSB) * POSITION_LSB,
        goal_orientation_xyzw=gq, seat_error_m=seat, approach_end_s=traj.approach_end_s)


def _quantize_quat(q: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(q) / QUAT_LSB) * QUAT_LSB
