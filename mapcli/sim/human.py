"""The demonstrator: kinesthetic teaching by a human arm, one style per demonstrator.

:class:`HumanDemo` is a human hand's intention (rest, minimum-jerk reaches,
force-controlled pushes) driving the gravity-compensated robot through the arm's
impedance, with tremor, wander, speed variation and the human's own push force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, sosfiltfilt

from mapcli.sim.physics import DT, Controller, Env, Gains, smoothstep
from mapcli.sim.tasks import geometry

Array = NDArray[np.float64]

HUMAN = Gains(mass=3.0, k_lat=1200.0, k_z=1200.0, zeta=0.7, k_rot=8.0)  # arm on the robot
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


class HumanDemo(Controller):
    """Kinesthetic teaching: the human's hand intention drives the gravity-compensated
    robot through the arm's impedance; tremor and wander are added to it."""

    def __init__(self, plan: list[Reach | Push | float], start: Array, gains: Gains,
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
        tt = np.arange(n) * DT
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
                 env: Env) -> tuple[float, ...] | None:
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

    def _push(self, p: Push, tau: float, t: float, z: float, env: Env) -> Array | None:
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
                f = p.force + (p.relax * p.force - p.force) * smoothstep(after / p.relax_s)
        i = int(round(t / DT))
        self.push = f * self.force_noise[min(i, len(self.force_noise) - 1)]
        self.zh = z
        rot = np.array(p.rot)
        if self._level_t is not None:
            rot = rot * (1 - smoothstep((t - self._level_t) / 0.3))
        return np.array([p.xy[0], p.xy[1], z, *rot])


def _smooth_noise(rng: np.random.Generator, n: int, corner_hz: float, dims: int) -> Array:
    """Unit-RMS low-pass noise (a second-order filter of white noise), shape (n, dims)."""
    w = rng.standard_normal((n + 2000, dims))
    sos = butter(2, corner_hz, fs=1 / DT, output="sos")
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
    geo = geometry(task)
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
