"""Synthetic ROS 2 MCAP logs of the seed's five use cases (seed Section IV, Table I).

A seeded, deterministic generator: :func:`generate_dataset_tree` writes the
``sample_logs/`` layout (one demo and its reproductions per dataset, plus
``labels.csv``); :func:`simulate_run` simulates one run (physics in
:mod:`mapcli.sim_tasks`) and :func:`write_run_mcap` writes it as
``ros2 bag record -s mcap`` would: cdr messages with full ros2msg schemas,
``geometry_msgs/msg/WrenchStamped`` on ``/ft_sensor/wrench`` (250 Hz, sensor
frame), ``geometry_msgs/msg/PoseStamped`` on ``/robot/ee_pose`` (100 Hz) and the
commanded goal on ``/robot/goal_pose`` (republished every second).

Demos are kinesthetic (:class:`HumanDemo`: a human arm with tremor, speed
variation and its own push force, one style per demonstrator); reproductions are
the robot running two DMPs learned from the recorded demo (approach, then
insertion) under Cartesian impedance, from random start poses to random fixture
poses; :func:`_sense` is the F/T sensor, the robot driver and the recorder.
Every run draws from its own generator seeded by (seed, task, dataset, index),
so regenerating a subset gives the same bytes. The logs are synthetic; see
``docs/sample_logs.md``.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter1d
from scipy.signal import butter, sosfiltfilt
from scipy.spatial.transform import Rotation

from mapcli import sim_tasks as st
from mapcli.errors import UsageError

TASKS = ("square_snap_fit", "round_snap_fit", "screwing", "tweeter_snap_fit", "speaker_screwing")
Kind = Literal["demo", "reproduction"]
Array = NDArray[np.float64]

#: task -> (datasets, successes per dataset, failures per dataset by mode)
LAYOUT: dict[str, tuple[int, int, dict[str, int]]] = {
    "square_snap_fit": (3, 10, {"jam": 6, "partial_snap": 4}),
    "round_snap_fit": (3, 10, {"snap_missed": 5, "yaw_misaligned": 2, "edge_latch": 3}),
    "screwing": (3, 10, {"flat_surface": 3, "detached": 2, "cross_thread": 2, "stripped": 3}),
    "tweeter_snap_fit": (1, 13, {"jam": 1, "partial_snap": 1}),
    "speaker_screwing": (1, 7, {"not_seated": 4, "stripped": 4}),
}
WRENCH_TOPIC, POSE_TOPIC, GOAL_TOPIC = "/ft_sensor/wrench", "/robot/ee_pose", "/robot/goal_pose"
WRENCH_FRAME, POSE_FRAME = "ft_sensor", "base_link"
FT_DECIMATION = 4  # 1 kHz simulation -> 250 Hz F/T
POSE_DECIMATION = 10  # -> 100 Hz pose
SENSOR_CLOCK_OFFSET_S = 0.8  # header clock (robot controller, stamps both streams) minus log clock
FORCE_LSB, TORQUE_LSB, POSITION_LSB, QUAT_LSB = 2.0**-6, 2.0**-10, 2.0**-17, 2.0**-20
SENSOR_TO_TCP_M = 0.12  # the wrench is about the sensor origin, 12 cm behind the TCP
TOOL_MASS_KG = 0.2  # tool and part beyond the sensor, centre of mass half-way to the TCP
RECORD_TAIL_S = 0.3
MCAP_CHUNK_SIZE = 4 * 1024 * 1024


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


# =========================================================================== simulation
def run_rng(seed: int, task: str, dataset: int, index: int) -> np.random.Generator:
    """The generator of run ``index`` (0 = demo) of ``dataset`` of ``task``."""
    return np.random.default_rng([seed, zlib.crc32(task.encode()), dataset, index])


def simulate_run(task: str, *, kind: Kind, success: bool, demo_style: int,
                 rng: np.random.Generator, demo: SimulatedRun | None = None,
                 failure_mode: str | None = None) -> SimulatedRun:
    """Simulate one demo or reproduction of ``task``.

    A reproduction replays DMPs learned from ``demo`` (a demo of ``demo_style`` is
    simulated from ``rng`` if none is given). Failures use ``failure_mode`` (one of
    ``sim_tasks.FAILURE_MODES[task]``) or one drawn from ``rng``. Parameters are
    redrawn until the physical outcome matches ``success``.
    """
    _check_task(task)
    if kind not in ("demo", "reproduction"):
        raise UsageError(f"unknown run kind {kind!r}; use 'demo' or 'reproduction'")
    if kind == "demo" and not success:
        raise UsageError("demos are successes; pass success=True for kind='demo'")
    modes = st.FAILURE_MODES[task]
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
        start = st.random_start(rng)
        env, seat = st.make_env(task, rng, kind=kind, mode=mode)
        if kind == "demo":
            ctrl: st.Controller = demo_controller(task, demo_style, rng, start, n_max=16000)
            gains = HUMAN
        else:
            assert demo is not None
            ctrl = st.Replay(*_robot_setpoints(task, demo, start, rng))
            gains = st.robot_gains(task)
        traj = st.integrate(ctrl, env, gains, s0=start[:3], n_max=16000)
        end = np.linalg.norm(traj.position_m[-1])
        if traj.outcome != mode or (success and end > 0.9e-3) or (mode == "jam" and end < 2e-3):
            continue
        return _sense(traj, task=task, kind=kind, mode=mode, demo_style=demo_style,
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


# =========================================================================== the demonstrator
HUMAN = st.Gains(mass=3.0, k_lat=1200.0, k_z=1200.0, zeta=0.7, k_rot=8.0)  # arm on the robot
DEMO_REST_S = 0.3  # a demo starts at rest


@dataclass(frozen=True)
class Push:
    """A force-controlled phase of a demo: the human pushes along z.

    The push ramps at ``ramp`` N/s towards ``force`` until ``env.count`` reaches
    ``until`` (a click or a seated screw), holds for ``react + hold`` and eases
    off to ``relax`` over ``relax_s``. With ``level_after`` the human levels a
    tilted part ``react`` after that many clicks.
    """

    xy: tuple[float, float]
    rot: tuple[float, float, float]
    force: float
    ramp: float
    until: int
    react: float = 0.2
    hold: float = 0.3
    relax: float = 0.3
    relax_s: float = 0.3
    level_after: int = 0
    timeout: float = 6.0


@dataclass(frozen=True)
class Reach:
    """A free motion: a superposition of minimum-jerk sub-movements (human reaching).

    ``moves``: (delta of shape (6,), start offset s, duration s) tuples.
    """

    moves: tuple[tuple[Array, float, float], ...]

    @property
    def duration(self) -> float:
        return max(t0 + d for _, t0, d in self.moves)


class HumanDemo(st.Controller):
    """Kinesthetic teaching: the human's hand intention drives the gravity-compensated
    robot through the arm's impedance; tremor and wander are added to it."""

    def __init__(self, plan: list[Reach | Push | float], start: Array, gains: st.Gains,
                 rng: np.random.Generator, *, tremor_m: float, wander_m: float,
                 force_wobble: float, approach_phases: int, n_max: int) -> None:
        self.plan = plan
        self.gains = gains
        self.cur = np.array(start, float)  # intention at the start of the phase
        self.k = -1
        self.t_phase = 0.0
        self.done_t: float | None = None
        self.approach_phases = approach_phases
        n = n_max
        tt = np.arange(n) * st.DT
        trem = np.zeros((n, 3))
        for _ in range(3):
            f = rng.uniform(7.0, 11.0)
            amp = tremor_m * rng.uniform(0.3, 0.6)
            trem += amp * np.sin(2 * np.pi * f * tt[:, None] + rng.uniform(0, 2 * np.pi, 3))
        wander = _smooth_noise(rng, n, 0.35, 3) * wander_m
        self.noise = (trem + wander).tolist()
        self.rot_noise = (_smooth_noise(rng, n, 0.5, 3) * math.radians(0.6)).tolist()
        self.force_noise = (1 + force_wobble * _smooth_noise(rng, n, 0.25, 1)[:, 0]).tolist()
        self.zh = 0.0
        self._level_t: float | None = None

    def _next(self, t: float) -> None:
        if 0 <= self.k < len(self.plan):
            self.cur = self._target_end(self.plan[self.k])
        self.k += 1
        self.t_phase = t
        self.done_t = None
        self._level_t = None
        self.push = 0.0
        if self.k == self.approach_phases:
            self.approach_end_s = t

    def _target_end(self, p: Reach | Push | float) -> Array:
        if isinstance(p, Reach):
            return self.cur + sum(d for d, _, _ in p.moves)
        if isinstance(p, Push):
            return np.array([p.xy[0], p.xy[1], self.zh, 0.0, 0.0, 0.0]) if p.level_after \
                else np.array([p.xy[0], p.xy[1], self.zh, *p.rot])
        return self.cur

    def setpoint(self, i: int, t: float, x: float, y: float, z: float,
                 env: st.Env) -> tuple[float, ...] | None:
        if self.k < 0:
            self._next(t)
        while True:
            if self.k >= len(self.plan):
                return None
            p = self.plan[self.k]
            tau = t - self.t_phase
            if isinstance(p, float):
                if tau < p:
                    sp: Array = self.cur
                    break
            elif isinstance(p, Reach):
                if tau < p.duration:
                    sp = self.cur.copy()
                    for d, t0, dur in p.moves:
                        u = min(max((tau - t0) / dur, 0.0), 1.0)
                        sp += d * (u**3 * (10.0 - 15.0 * u + 6.0 * u * u))
                    break
            else:
                pushed = self._push(p, tau, t, z, env)
                if pushed is not None:
                    sp = pushed
                    break
            self._next(t)
        n = self.noise[i]
        rn = self.rot_noise[i]
        return (sp[0] + n[0], sp[1] + n[1], sp[2] + 0.3 * n[2], sp[3] + rn[0], sp[4] + rn[1],
                sp[5] + rn[2])

    def _push(self, p: Push, tau: float, t: float, z: float, env: st.Env) -> Array | None:
        if self.done_t is None and (env.count >= p.until or tau > p.timeout):
            self.done_t = t
        if p.level_after and self._level_t is None and env.count >= p.level_after:
            self._level_t = t + p.react
        f = min(p.force, p.ramp * tau)
        if self.done_t is not None:
            after = t - self.done_t - p.react - p.hold
            if after > p.relax_s:
                return None
            if after > 0:
                f = p.force + (p.relax * p.force - p.force) * st.smoothstep(after / p.relax_s)
        i = int(round(t / st.DT))
        self.push = f * self.force_noise[min(i, len(self.force_noise) - 1)]
        self.zh = z
        rot = np.array(p.rot)
        if self._level_t is not None:
            rot = rot * (1 - st.smoothstep((t - self._level_t) / 0.3))
        return np.array([p.xy[0], p.xy[1], z, *rot])


def _smooth_noise(rng: np.random.Generator, n: int, corner_hz: float, dims: int) -> Array:
    """Unit-RMS low-pass noise (a second-order filter of white noise), shape (n, dims)."""
    w = rng.standard_normal((n + 2000, dims))
    sos = butter(2, corner_hz, fs=1 / st.DT, output="sos")
    y = sosfiltfilt(sos, w, axis=0)[1000:-1000]
    return y / (np.sqrt(np.mean(y**2, axis=0)) + 1e-12)


# per task and style: main reach time (s), descent time (s), push force (N), ramp (N/s),
# tremor (m), round-snap tilt about x (deg) and how many clicks before levelling
STYLES = {
    "square_snap_fit": {1: (1.1, 0.8, 22.0, 35.0, 0.15e-3, 0.0, 0),
                        2: (0.8, 0.5, 32.0, 70.0, 0.12e-3, 0.0, 0),
                        3: (1.6, 1.1, 15.0, 20.0, 0.25e-3, 0.0, 0)},
    "round_snap_fit": {1: (1.2, 0.9, 20.0, 30.0, 0.15e-3, 5.0, 1),
                       2: (1.0, 0.8, 24.0, 40.0, 0.15e-3, -5.0, 2),
                       3: (1.4, 1.0, 18.0, 30.0, 0.18e-3, 0.0, 0)},
    "screwing": {1: (1.2, 0.9, 14.0, 30.0, 0.15e-3, 0.0, 0),
                 2: (0.85, 0.6, 24.0, 60.0, 0.15e-3, 0.0, 0),
                 3: (1.6, 1.2, 9.0, 15.0, 0.22e-3, 0.0, 0)},
    "tweeter_snap_fit": {1: (0.85, 0.5, 25.0, 50.0, 0.12e-3, 0.0, 0)},
    "speaker_screwing": {1: (0.95, 0.3, 22.0, 60.0, 0.12e-3, 0.0, 0)},
}


def demo_controller(task: str, style: int, rng: np.random.Generator, start: Array,
                    n_max: int) -> HumanDemo:
    """The human's plan: rest, reach the pre-insertion pose in sub-movements, pause,
    descend, push until the snaps click / the screw is seated, hold, ease off."""
    t_main, t_down, force, ramp, tremor, tilt_deg, level_after = STYLES[task][style]
    t_main *= rng.uniform(0.9, 1.1)
    geo = st.geometry(task)
    pre_h, sites, z_contact = geo.pre_h, geo.sites, geo.z_contact
    aim = rng.normal(0.0, 0.2e-3, 2)
    rot_pre = np.array([math.radians(tilt_deg), 0.0, 0.0]) + rng.normal(0, math.radians(0.4), 3)
    x1, y1 = sites[0]
    pre = np.array([x1 + aim[0], y1 + aim[1], z_contact - pre_h, *rot_pre])
    via = 0.5 * (start + pre)
    via[2] = min(start[2], pre[2]) - rng.uniform(0.0, 0.06) * (style == 1)
    if style == 3:
        via[:2] = start[:2] + 0.7 * (pre[:2] - start[:2])
    miss = np.concatenate([rng.normal(0.0, 4e-3, 3), np.zeros(3)])
    t2 = 0.6 * t_main
    reach = Reach(moves=((via - start, 0.0, t_main),
                         (pre + miss - via, 0.55 * t_main, t2),
                         (-miss, 0.55 * t_main + 0.8 * t2, 0.4)))
    plan: list[Reach | Push | float] = [DEMO_REST_S, reach, float(rng.uniform(0.15, 0.45))]
    down = np.array([0.0, 0.0, pre_h - 1.5e-3, 0.0, 0.0, 0.0])
    for k, (sx, sy) in enumerate(sites):
        xy = (sx + aim[0], sy + aim[1])
        plan.append(Reach(moves=((down, 0.0, t_down * rng.uniform(0.9, 1.1)),)))
        last = k == len(sites) - 1
        plan.append(Push(xy=xy, rot=tuple(rot_pre), force=force * rng.uniform(0.9, 1.1),
                         ramp=ramp, until=geo.done_count if len(sites) == 1 else k + 1,
                         react=rng.uniform(0.15, 0.25), hold=0.3 if last else 0.05,
                         relax=0.3 if last else 0.0, relax_s=0.3 if last else 0.1,
                         level_after=level_after))
        if not last:
            nx, ny = sites[k + 1]
            up = np.array([0.0, 0.0, z_contact - pre_h, 0.0, 0.0, 0.0])
            move = np.array([nx - sx, ny - sy, 0.0, 0.0, 0.0, 0.0])
            plan.append(Reach(moves=((up, 0.0, 0.25), (move, 0.2, 0.45))))
            plan.append(float(rng.uniform(0.08, 0.15)))
    return HumanDemo(plan, start, HUMAN, rng, tremor_m=tremor, wander_m=0.4e-3,
                     force_wobble=0.1, approach_phases=3, n_max=n_max)


# =========================================================================== the robot's skill
# K = alpha_z beta_z, D = alpha_z: stiffer than the customary 25, 25/4 so that a start far
# from the demo's still converges on the pre-insertion pose (within ~0.5 mm)
ALPHA_Z, BETA_Z, ALPHA_X = 40.0, 10.0, 6.0


@dataclass(frozen=True)
class Dmp:
    """A discrete DMP with the goal-offset forcing of Pastor et al. (2009)::

        tau v' = K (g - y) - D v - K (g - y0) x + K f(x),   tau y' = v,   tau x' = -alpha_x x

    Attributes:
        weights: ndarray of shape (n_basis, n_dims).
        centers, widths: ndarray of shape (n_basis,).
        duration_s: the demo's duration (tau).
    """

    weights: Array
    centers: Array
    widths: Array
    duration_s: float

    def forcing(self, x: Array) -> Array:
        psi = np.exp(-self.widths * (x[:, None] - self.centers) ** 2)
        return (psi @ self.weights) / (psi.sum(axis=1, keepdims=True) + 1e-10) * x[:, None]


def fit_dmp(t: Array, y: Array, *, basis_per_s: float = 12.0) -> Dmp:
    """Fit a DMP by locally weighted regression to ``y`` of shape (n, d) sampled at ``t``."""
    tau = float(t[-1] - t[0])
    tt = np.arange(0.0, tau, st.DT)
    yy = np.column_stack([np.interp(tt, t - t[0], y[:, j]) for j in range(y.shape[1])])
    yy = gaussian_filter1d(yy, 25, axis=0, mode="nearest")
    yd = np.gradient(yy, st.DT, axis=0) * tau
    ydd = np.gradient(yd, st.DT, axis=0) * tau
    k, d = ALPHA_Z * BETA_Z, ALPHA_Z
    g, y0 = yy[-1], yy[0]
    x = np.exp(-ALPHA_X * tt / tau)
    f_target = (ydd + d * yd) / k - (g - yy) + (g - y0) * x[:, None]
    n_basis = max(10, int(basis_per_s * tau))
    centers = np.exp(-ALPHA_X * np.linspace(0, 1, n_basis))
    widths = n_basis**1.5 / centers / ALPHA_X
    psi = np.exp(-widths * (x[:, None] - centers) ** 2)
    num = (psi * x[:, None]).T @ f_target
    den = (psi * x[:, None] ** 2).sum(axis=0)[:, None] + 1e-10
    return Dmp(weights=num / den, centers=centers, widths=widths, duration_s=tau)


def rollout_dmp(dmp: Dmp, y0: Array, goal: Array, *, tau: float, n_steps: int) -> Array:
    """Integrate the DMP from ``y0`` to ``goal``; returns shape (n_steps, d)."""
    k, d = ALPHA_Z * BETA_Z, ALPHA_Z
    t = np.arange(n_steps) * st.DT
    x = np.exp(-ALPHA_X * t / tau)
    f = dmp.forcing(x)
    y = np.array(y0, float)
    v = np.zeros_like(y)
    out = np.empty((n_steps, y.size))
    a_off = k * (goal - y0)
    for i in range(n_steps):
        out[i] = y
        vdot = (k * (goal - y) - d * v - a_off * x[i] + k * f[i]) / tau
        v = v + vdot * st.DT
        y = y + v / tau * st.DT
    return out


def press_offset(task: str, setpoints: Array) -> Array:
    """Impedance set-point offset along z (n,) near the contact: the robot pushes by
    aiming ``press`` beyond the DMP's position, ramped in over the last 25 mm."""
    geo = st.geometry(task)
    z_c, press, sites = geo.z_contact, geo.press, geo.sites
    u = np.clip((setpoints[:, 2] - (z_c - 25e-3)) / 20e-3, 0.0, 1.0)
    depth = u * u * (3 - 2 * u)
    d = np.min([np.hypot(setpoints[:, 0] - x, setpoints[:, 1] - y) for x, y in sites], axis=0)
    w = np.clip((10e-3 - d) / 5e-3, 0.0, 1.0)
    return press * depth * w * w * (3 - 2 * w)


def _robot_setpoints(task: str, demo: SimulatedRun, start: np.ndarray,
                     rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """Set points (n, 6) of a reproduction (rest, approach DMP, insertion DMP, hold)
    and the time the insertion starts.

    Both DMPs are fitted to the demo's recorded pose in its goal frame, split at
    the end of its approach; the insertion DMP ends on the commanded goal and the
    impedance set point leads it by the task's press depth near the part.
    """
    goal = Rotation.from_quat(demo.goal_orientation_xyzw[-1])
    t = (demo.pose_stamp_ns - demo.pose_stamp_ns[0]) * 1e-9
    pos = goal.inv().apply(demo.position_m - demo.goal_position_m)
    rot = (goal.inv() * Rotation.from_quat(demo.orientation_xyzw)).as_rotvec()
    y = np.hstack([pos, rot])
    t_a = demo.approach_end_s
    m1 = (t >= DEMO_REST_S) & (t <= t_a)
    m2 = t >= t_a
    dmp1 = fit_dmp(t[m1], y[m1])
    dmp2 = fit_dmp(t[m2], y[m2], basis_per_s=25.0)
    tau1 = dmp1.duration_s * rng.uniform(0.6, 0.75)  # the robot approaches faster
    tau2 = dmp2.duration_s * rng.uniform(0.75, 0.9)
    rest = np.repeat(start[None], int(rng.uniform(0.1, 0.25) / st.DT), axis=0)
    seg1 = rollout_dmp(dmp1, start, y[m1][-1], tau=tau1, n_steps=int(1.15 * tau1 / st.DT))
    seg2 = rollout_dmp(dmp2, seg1[-1], np.zeros(6), tau=tau2,
                       n_steps=int((tau2 + rng.uniform(0.25, 0.35)) / st.DT))
    sp = np.vstack([rest, seg1, seg2])
    sp[:, 2] += press_offset(task, sp)
    return sp, (len(rest) + len(seg1)) * st.DT


# =========================================================================== sensor and recorder
def _sense(traj: st.Trajectory, *, task: str, kind: str, mode: str, demo_style: int,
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
    t_ft = (np.arange(len(w)) + 1) * FT_DECIMATION * st.DT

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


# =========================================================================== MCAP
_SEP = "=" * 80
_DEFS = {
    "builtin_interfaces/Time": (
        "# This message communicates ROS Time defined here:\n"
        "# https://design.ros2.org/articles/clock_and_time.html\n\n"
        "# The seconds component, valid over all int32 values.\nint32 sec\n\n"
        "# The nanoseconds component, valid in the range [0, 1e9).\nuint32 nanosec\n"),
    "std_msgs/Header": (
        "# Standard metadata for higher-level stamped data types.\n"
        "# This is generally used to communicate timestamped data\n"
        "# in a particular coordinate frame.\n\n"
        "# Two-integer timestamp that is expressed as seconds and nanoseconds.\n"
        "builtin_interfaces/Time stamp\n\n"
        "# Transform frame with which this data is associated.\nstring frame_id\n"),
    "geometry_msgs/Vector3": (
        "# This represents a vector in free space.\n\n"
        "# This is semantically different than a point.\n"
        "# A vector is always anchored at the origin.\n"
        "# When a transform is applied to a vector, only the rotational component is applied.\n\n"
        "float64 x\nfloat64 y\nfloat64 z\n"),
    "geometry_msgs/Wrench": (
        "# This represents force in free space, separated into its linear and angular parts.\n\n"
        "Vector3  force\nVector3  torque\n"),
    "geometry_msgs/Point": (
        "# This contains the position of a point in free space\n"
        "float64 x\nfloat64 y\nfloat64 z\n"),
    "geometry_msgs/Quaternion": (
        "# This represents an orientation in free space in quaternion form.\n\n"
        "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"),
    "geometry_msgs/Pose": (
        "# A representation of pose in free space, composed of position and orientation.\n\n"
        "Point position\nQuaternion orientation\n"),
}
WRENCH_STAMPED_DEF = "\n".join(
    ["# A wrench with reference coordinate frame and timestamp\n\n"
     "std_msgs/Header header\nWrench wrench\n"]
    + [f"{_SEP}\nMSG: {name}\n{_DEFS[name]}" for name in
       ("geometry_msgs/Wrench", "geometry_msgs/Vector3", "std_msgs/Header",
        "builtin_interfaces/Time")])
POSE_STAMPED_DEF = "\n".join(
    ["# A Pose with reference coordinate frame and timestamp\n\nstd_msgs/Header header\n"
     "Pose pose\n"]
    + [f"{_SEP}\nMSG: {name}\n{_DEFS[name]}" for name in
       ("geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion",
        "std_msgs/Header", "builtin_interfaces/Time")])


def _header(stamp_ns: int, frame: str) -> dict:
    return {"stamp": {"sec": stamp_ns // 10**9, "nanosec": stamp_ns % 10**9}, "frame_id": frame}


def _pose(stamp_ns: int, p: Sequence[float], q: Sequence[float]) -> dict:
    return {"header": _header(stamp_ns, POSE_FRAME),
            "pose": {"position": {"x": p[0], "y": p[1], "z": p[2]},
                     "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}}}


def write_run_mcap(path: Path, run: SimulatedRun) -> None:
    """Write ``run`` as a ROS 2 MCAP file (zstd chunks, deterministic bytes).

    Log and publish times come from the simulation clock; the writer adds no
    wall-clock or random content, so equal runs give byte-identical files.
    """
    events: list[tuple[int, int, int]] = []  # (log time, stream, index)
    for stream, log in enumerate((run.wrench_log_ns, run.pose_log_ns, run.goal_log_ns)):
        events += [(int(t), stream, i) for i, t in enumerate(log)]
    events.sort()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as f:
        writer = Writer(f, chunk_size=MCAP_CHUNK_SIZE, compression=CompressionType.ZSTD)
        wrench_schema = writer.register_msgdef("geometry_msgs/msg/WrenchStamped",
                                               WRENCH_STAMPED_DEF)
        pose_schema = writer.register_msgdef("geometry_msgs/msg/PoseStamped", POSE_STAMPED_DEF)
        wr, ws = run.wrench.tolist(), run.wrench_stamp_ns.tolist()
        pp, pq, ps = run.position_m.tolist(), run.orientation_xyzw.tolist(), run.pose_stamp_ns
        gp, gq = run.goal_position_m.tolist(), run.goal_orientation_xyzw.tolist()
        for log_ns, stream, i in events:
            if stream == 0:
                v = wr[i]
                msg = {"header": _header(int(ws[i]), WRENCH_FRAME),
                       "wrench": {"force": {"x": v[0], "y": v[1], "z": v[2]},
                                  "torque": {"x": v[3], "y": v[4], "z": v[5]}}}
                writer.write_message(WRENCH_TOPIC, wrench_schema, msg, log_time=log_ns,
                                     publish_time=log_ns)
            elif stream == 1:
                writer.write_message(POSE_TOPIC, pose_schema, _pose(int(ps[i]), pp[i], pq[i]),
                                     log_time=log_ns, publish_time=log_ns)
            else:
                msg = _pose(int(run.goal_stamp_ns[i]), gp, gq[i])
                writer.write_message(GOAL_TOPIC, pose_schema, msg, log_time=log_ns,
                                     publish_time=log_ns)
        writer.finish()


# =========================================================================== the tree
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
