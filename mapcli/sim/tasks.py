"""The five seed use cases (seed Section IV, Table I): parts, failure modes, start poses.

:func:`make_env` builds a task's contact model (:mod:`.physics`) for one run,
with the seat error and the failure mode drawn; :func:`geometry` says where the
interaction happens and :func:`robot_gains` how stiff the robot holds the tool.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mapcli.sim.physics import Env, Gains, ScrewEnv, ScrewSite, SnapEnv

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SnapTask:
    angles_deg: tuple[float, ...]
    radius: float  # snap radius on the part (m)
    d0: float  # height above the seat where a snap starts to deflect (m)
    length: float  # deflection until the hook passes (m)
    peak: float  # force at the click (N)
    guides: dict | None
    part_radius: float
    k_z: float
    press: float  # impedance set-point offset beyond the goal (m)
    pre_h: float  # height of the pre-insertion pose above the goal (m)


@dataclass(frozen=True)
class ScrewTask:
    sites_xy: tuple[tuple[float, float], ...]
    travel: float  # tool travel from first contact to seated (m)
    pitch: float
    omega0: float  # driver speed (rad/s)
    carried: bool
    k_z: float
    press: float
    pre_h: float


SNAP_TASKS = {
    "square_snap_fit": SnapTask(
        angles_deg=(0.0, 90.0, 180.0, 270.0), radius=20e-3, d0=2.2e-3, length=1.4e-3, peak=3.0,
        guides={"h": 8e-3, "capture": 3e-3, "clearance": 0.25e-3, "chamfer": 2e-3},
        part_radius=20e-3, k_z=3000.0, press=5e-3, pre_h=40e-3),
    "round_snap_fit": SnapTask(
        angles_deg=(90.0, 210.0, 330.0), radius=22e-3, d0=2.0e-3, length=1.4e-3, peak=3.5,
        guides=None, part_radius=25e-3, k_z=3000.0, press=5e-3, pre_h=40e-3),
    "tweeter_snap_fit": SnapTask(
        angles_deg=(0.0, 120.0, 240.0), radius=18e-3, d0=1.8e-3, length=1.2e-3, peak=4.0,
        guides={"h": 6e-3, "capture": 2e-3, "clearance": 0.2e-3, "chamfer": 1.5e-3},
        part_radius=20e-3, k_z=3500.0, press=4e-3, pre_h=30e-3),
}
SCREW_TASKS = {
    "screwing": ScrewTask(sites_xy=((0.0, 0.0),), travel=7.2e-3, pitch=0.6e-3,
                          omega0=2 * math.pi * 8, carried=True, k_z=1500.0, press=5e-3,
                          pre_h=35e-3),
    "speaker_screwing": ScrewTask(sites_xy=((-0.085, -0.045), (-0.085, 0.045), (0.0, 0.0)),
                                  travel=4e-3, pitch=0.7e-3, omega0=2 * math.pi * 12,
                                  carried=False, k_z=2000.0, press=6e-3, pre_h=14e-3),
}
FAILURE_MODES = {
    "square_snap_fit": ("jam", "partial_snap"),
    "round_snap_fit": ("snap_missed", "yaw_misaligned", "edge_latch"),
    "screwing": ("flat_surface", "detached", "cross_thread", "stripped"),
    "tweeter_snap_fit": ("jam", "partial_snap"),
    "speaker_screwing": ("not_seated", "stripped"),
}
ROBOT_ZETA, ROBOT_K_LAT, ROBOT_MASS, ROBOT_K_ROT = 0.9, 3000.0, 2.5, 40.0


@dataclass(frozen=True)
class Geometry:
    """Where a task's interaction happens, in the goal frame."""

    z_contact: float  # tool z at the first contact (m)
    pre_h: float  # height of the pre-insertion pose above that contact (m)
    press: float  # the robot's impedance set point leads the DMP by this (m)
    sites: tuple[tuple[float, float], ...]  # lateral positions to work at, in order
    done_count: int  # ``env.count`` when the task is complete (clicks or tightened screws)


def geometry(task: str) -> Geometry:
    snap = SNAP_TASKS.get(task)
    if snap is not None:
        z_c = -(snap.guides["h"] if snap.guides else snap.d0)
        return Geometry(z_contact=z_c, pre_h=snap.pre_h, press=snap.press, sites=((0.0, 0.0),),
                        done_count=len(snap.angles_deg))
    screw = SCREW_TASKS[task]
    return Geometry(z_contact=-screw.travel, pre_h=screw.pre_h, press=screw.press,
                    sites=screw.sites_xy, done_count=len(screw.sites_xy))


def robot_gains(task: str) -> Gains:
    spec = SNAP_TASKS.get(task) or SCREW_TASKS[task]
    return Gains(mass=ROBOT_MASS, k_lat=ROBOT_K_LAT, k_z=spec.k_z, zeta=ROBOT_ZETA,
                 k_rot=ROBOT_K_ROT)


def _disc(rng: np.random.Generator, r_max: float) -> Array:
    r, a = r_max * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
    return np.array([r * math.cos(a), r * math.sin(a)])


def _ring(rng: np.random.Generator, r_min: float, r_max: float) -> Array:
    r, a = rng.uniform(r_min, r_max), rng.uniform(0, 2 * math.pi)
    return np.array([r * math.cos(a), r * math.sin(a)])


def make_env(task: str, rng: np.random.Generator, *, kind: str, mode: str) -> tuple[Env, Array]:
    """Build the contact model of one run; returns it and the seat error (3,) in the
    goal frame (where the part really seats relative to the commanded goal).

    ``mode`` is ``"ok"`` or one of :data:`FAILURE_MODES` [task].
    """
    if task in SNAP_TASKS:
        return _snap_env(SNAP_TASKS[task], rng, kind=kind, mode=mode)
    return _screw_env(SCREW_TASKS[task], rng, kind=kind, mode=mode)


def _seat_error(rng: np.random.Generator, kind: str, lateral_max: float = 0.6e-3,
                height_max: float = 0.25e-3) -> Array:
    if kind == "demo":  # the taught goal is measured on the demo's own fixture
        return rng.normal(0.0, 0.08e-3, 3)
    return np.array([*_disc(rng, lateral_max), rng.uniform(-height_max, height_max)])


def _snap_env(spec: SnapTask, rng: np.random.Generator, *, kind: str,
              mode: str) -> tuple[Env, Array]:
    n = len(spec.angles_deg)
    ang = np.radians(spec.angles_deg)
    xy = spec.radius * np.column_stack([np.cos(ang), np.sin(ang)])
    d0 = spec.d0 + rng.normal(0.0, 0.08e-3, n)
    length = spec.length * (1 + rng.uniform(-0.07, 0.07, n))
    peak = spec.peak * rng.uniform(0.85, 1.15) * (1 + rng.normal(0.0, 0.05, n))
    k = peak / length
    blocked = np.zeros(n, bool)
    seat = _seat_error(rng, kind, lateral_max=0.5e-3, height_max=0.45e-3)
    fix_rot = rng.normal(0.0, math.radians(0.25), 3)
    jam_drop = 0.0
    if mode == "jam":
        cap = spec.guides["capture"] if spec.guides else 3e-3
        seat[:2] = _ring(rng, cap + 0.3e-3, cap + 3e-3)
        jam_drop = rng.uniform(0.0, 1.5e-3)
    elif mode == "partial_snap":  # misaligned hooks: engage late and far stiffer
        for i in rng.choice(n, size=int(rng.integers(1, 3)) if n > 3 else 1, replace=False):
            d0[i] = rng.uniform(0.6e-3, 1.1e-3)
            k[i] = rng.uniform(15e3, 30e3)
    elif mode == "snap_missed":  # no guides: a lateral error puts hooks on the rim
        seat[:2] = _ring(rng, 1.8e-3, 3.0e-3)
    elif mode == "yaw_misaligned":
        fix_rot[2] = math.radians(rng.uniform(6.0, 12.0)) * rng.choice([-1.0, 1.0])
    elif mode == "edge_latch":  # a smaller yaw error: hooks catch only their edges
        fix_rot[2] = math.radians(rng.uniform(2.5, 4.0)) * rng.choice([-1.0, 1.0])
        k *= rng.uniform(0.25, 0.45)
    if spec.guides is None:
        # a hook more than 1.2 mm outwards or 2 mm sideways of its catch lands on the
        # rim; more than 2 mm inwards it misses the ledge and never engages
        for i in range(n):
            ux, uy = xy[i] / spec.radius
            radial = -(seat[0] * ux + seat[1] * uy)  # the part sits at -seat from the base
            side = seat[0] * uy - seat[1] * ux + spec.radius * fix_rot[2]
            blocked[i] = radial > 1.2e-3 or abs(side) > 2.0e-3
            if radial < -2.0e-3 and not blocked[i]:
                k[i] = 0.0
    env = SnapEnv(snap_xy=xy, d0=d0, length=length, stiffness=k, blocked=blocked, seat=seat,
                  fixture_rot=fix_rot, guides=spec.guides, part_radius=spec.part_radius,
                  jam_drop=jam_drop, jam_slip=rng.uniform(0.03, 0.1),
                  latched=mode != "edge_latch")
    return env, seat


def _screw_env(spec: ScrewTask, rng: np.random.Generator, *, kind: str,
               mode: str) -> tuple[Env, Array]:
    if spec.carried:
        seat = _seat_error(rng, kind, lateral_max=0.5e-3, height_max=0.4e-3)  # printed base
        if mode == "flat_surface":
            seat[:2] = _ring(rng, 1.8e-3, 3.0e-3)
        site = ScrewSite(xy=(seat[0], seat[1]), z_contact=seat[2] - spec.travel,
                         travel=spec.travel, t_form0=0.015,
                         t_form_slope=rng.uniform(22.0, 32.0), t_clutch=rng.uniform(0.42, 0.55),
                         k_seat=1.0, t_spin=rng.uniform(0.03, 0.06))
        tilt = math.radians(rng.uniform(0.0, 2.0))
        if mode == "cross_thread":
            site.mode = "cross_thread"
            site.bind_at = rng.uniform(0.4e-3, 1.5e-3)
            tilt = math.radians(rng.uniform(4.0, 6.0))
        elif mode == "stripped":
            site.mode = "stripped"
            site.strip_at = rng.uniform(0.8, 0.95) * spec.travel
        elif mode == "detached":
            site.mode = "detached"
        env = ScrewEnv(sites=[site], pitch=spec.pitch, omega0=spec.omega0, f_act=5.0,
                       carried=True, tip_offset=tuple(_disc(rng, 0.25e-3)), tilt=tilt,
                       tilt_dir=rng.uniform(0, 2 * math.pi), screw_len=8e-3, k_contact=3e4)
        return env, seat
    seat = _seat_error(rng, kind, lateral_max=0.3e-3)
    sites = []
    for sx, sy in spec.sites_xy:
        sites.append(ScrewSite(
            xy=(sx + seat[0], sy + seat[1]), z_contact=seat[2] - spec.travel, travel=spec.travel,
            t_form0=rng.uniform(0.03, 0.06), t_form_slope=5.0, t_clutch=rng.uniform(1.0, 1.25),
            k_seat=2.0, t_spin=rng.uniform(0.08, 0.15), cam_angle=rng.uniform(0.2, 1.5)))
    if mode != "ok":
        bad = sites[int(rng.integers(len(sites)))]
        if mode == "not_seated":
            bad.mode = "cross_thread"
            bad.bind_at = rng.uniform(0.5e-3, 1.8e-3)
        else:
            bad.mode = "stripped"
            bad.strip_at = rng.uniform(0.45, 0.8)
    env = ScrewEnv(sites=sites, pitch=spec.pitch, omega0=spec.omega0, f_act=6.0, carried=False,
                   k_contact=3e4)
    return env, seat


def random_start(rng: np.random.Generator) -> Array:
    """A start pose (6,) tens of centimetres from the goal, tilted by 5-25 degrees."""
    lat = rng.uniform(-0.2, 0.2, 2)
    z = -rng.uniform(0.14, 0.30)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return np.array([*lat, z, *(axis * math.radians(rng.uniform(5.0, 25.0)))])
