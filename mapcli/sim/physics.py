"""Contact models and the 1 kHz integrator of the simulator (seed Section IV).

Everything here lives in the *commanded goal frame*: ``s = R_goal^T (p - p_goal)``
with z along the tool axis pointing into the part, so an approach has ``s_z < 0``
and the fully inserted (or seated) pose is ``s = 0``. Orientations are rotation
vectors of ``R_goal^T R_tool`` (small near the goal).

A run is a 1 kHz simulation of a translational impedance (robot) or a human arm
(kinesthetic demo) driving the tool against a contact model:

* :class:`SnapEnv`: cantilever snaps (force grows linearly with deflection, drops
  when the hook passes), an end stop, optional guide walls that capture up to a
  lateral error and jam beyond it (square, round, tweeter).
* :class:`ScrewEnv`: a push-to-start screwdriver with a shut-off clutch turning a
  thread-forming screw (toy) or machine bolts (speaker): running torque, seating
  spike, cross-threading, stripping, a screw on a flat surface or lost from the bit.

The wrench returned is the one the tool exerts on the environment at the tool
centre point (plus the tool's inertia), in the goal frame; :mod:`mapcli.sim.sensor`
turns it into a sensor reading. The five tasks' parameters are in :mod:`mapcli.sim.tasks`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

DT = 1e-3  # simulation step (s)

Array = NDArray[np.float64]


def smoothstep(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


@dataclass(frozen=True)
class Gains:
    """Translational impedance of whoever drives the tool (robot or human)."""

    mass: float  # apparent mass (kg)
    k_lat: float  # N/m
    k_z: float  # N/m
    zeta: float  # damping ratio
    k_rot: float  # rotational stiffness (N m/rad)


# =========================================================================== contact models
class SnapEnv:
    """Cantilever snaps on a part pushed along z onto its seat.

    Each snap i sits at ``(x_i, y_i)`` on the part and starts to deflect when its
    height above the catch is ``d0_i``: force ``k_i * pen`` for a deflection
    ``pen < L_i``, then the hook passes (a click) and the force drops to zero.
    ``blocked`` snaps (hook on the rim or on a misaligned catch) act as a stiff
    stop and never click. With ``guides``, the part enters walls at height
    ``h_guide``: a lateral error above ``capture`` lands it on top of them (jam),
    a smaller one is centred by a chamfer and the walls fix the orientation.
    """

    def __init__(self, *, snap_xy: Array, d0: Array, length: Array, stiffness: Array,
                 blocked: Array, seat: Array, fixture_rot: Array, guides: dict | None,
                 part_radius: float, k_stop: float = 6e4, radial_ratio: float = 0.2,
                 jam_drop: float = 0.0, jam_slip: float = 0.05, latched: bool = True) -> None:
        self.snaps = [(float(x), float(y)) for x, y in snap_xy]
        r = np.hypot(snap_xy[:, 0], snap_xy[:, 1])
        self.radial = [(float(x / ri), float(y / ri))
                       for (x, y), ri in zip(snap_xy, r, strict=True)]
        self.d0 = [float(v) for v in d0]
        self.length = [float(v) for v in length]
        self.k = [float(v) for v in stiffness]
        self.blocked = [bool(b) for b in blocked]
        self.clicked = [False] * len(self.snaps)
        self.click_times: list[float] = []
        self.seat = [float(v) for v in seat]
        self.fix = [float(v) for v in fixture_rot]
        self.guides = guides
        self.part_radius = part_radius
        self.k_stop = k_stop / len(self.snaps)
        self.c_stop = 2 * 0.6 * math.sqrt(self.k_stop * 2.5)
        self.latched = latched  # False: hooks caught on their edges (weak retention)
        self.radial_ratio = radial_ratio
        self.entered = False
        self.jammed = False
        self.jam_h = 0.0
        self.jam_dir = (0.0, 0.0)
        self.jam_drop = jam_drop
        self.jam_slip = jam_slip
        self.k_rot = 40.0
        # highest point of contact, allowing for a tilt of the part of up to 8 degrees
        self.h_reach = max(self.d0) + 0.14 * float(r.max()) + 0.5e-3
        if guides is not None:
            self.h_reach = max(self.h_reach, guides["h"] + 0.5e-3)
        self._prev_t = (0.0, 0.0)
        self._comp = [0.0, 0.0]  # tilt of the tool under the contact torque (rad)

    @property
    def count(self) -> int:
        return len(self.click_times)

    def succeeded(self, final_height: float) -> bool:
        return self.outcome(final_height) == "ok"

    def outcome(self, final_height: float) -> str:
        """What physically happened: ``"ok"`` or the failure mode it amounts to."""
        if self.jammed:
            return "jam"
        if all(self.blocked):
            return "yaw_misaligned"
        if any(self.blocked) or 0.0 in self.k:
            return "snap_missed"
        if not all(self.clicked):
            return "partial_snap"
        if final_height > 0.3e-3:
            return "not_seated"
        return "ok" if self.latched else "edge_latch"

    def contact(self, x: float, y: float, z: float, vx: float, vy: float, vz: float,
                rx: float, ry: float, rz: float, t: float) -> tuple[float, ...]:
        ux, uy = x - self.seat[0], y - self.seat[1]
        h = self.seat[2] - z  # height above the seat
        if h > self.h_reach:
            self._comp[0] *= 0.95
            self._comp[1] *= 0.95
            return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, rx + self._comp[0], ry + self._comp[1], rz)
        fx = fy = fz = tx = ty = tz = 0.0
        qx, qy, qz = rx, ry, rz
        g = self.guides
        guided = False
        if g is not None:
            if not self.entered and h <= g["h"]:
                self.entered = True
                lat = math.hypot(ux, uy)
                if lat > g["capture"]:
                    self.jammed = True
                    self.jam_h = g["h"] - self.jam_drop
                    self.jam_dir = (ux / lat, uy / lat)
            if self.jammed:
                pen = self.jam_h - h
                if pen > 0.0:
                    f = max(1e5 * pen + 600.0 * vz, 0.0)
                    dx, dy = self.jam_dir
                    fz -= f
                    fx -= self.jam_slip * f * dx
                    fy -= self.jam_slip * f * dy
                    ex, ey = dx * self.part_radius, dy * self.part_radius
                    tx -= ey * f
                    ty += ex * f
                return (fx, fy, fz, tx, ty, tz, qx, qy, qz)
            if self.entered:
                guided = True
                eng = min(max((g["h"] - h) / g["chamfer"], 0.0), 1.0)
                band = g["capture"] + (g["clearance"] - g["capture"]) * eng
                lat = math.hypot(ux, uy)
                if lat > band:
                    fw = 1.5e4 * (lat - band)
                    fx -= fw * ux / lat
                    fy -= fw * uy / lat
                    fz -= 0.2 * fw * math.tanh(vz / 2e-3)
                # the walls impose the fixture's orientation; the controller's
                # rotational spring then pushes against them
                qx, qy, qz = (rx + eng * (self.fix[0] - rx), ry + eng * (self.fix[1] - ry),
                              rz + eng * (self.fix[2] - rz))
                tx -= self.k_rot * eng * (rx - self.fix[0])
                ty -= self.k_rot * eng * (ry - self.fix[1])
                tz -= self.k_rot * eng * (rz - self.fix[2])
        if not guided:  # rotational compliance of the controller under the contact torque
            c = self._comp
            lim = math.radians(3.0)
            c[0] += 0.05 * (min(max(self._prev_t[0] / self.k_rot, -lim), lim) - c[0])
            c[1] += 0.05 * (min(max(self._prev_t[1] / self.k_rot, -lim), lim) - c[1])
            qx += c[0]
            qy += c[1]
        thx, thy = qx - self.fix[0], qy - self.fix[1]
        for i, (sx, sy) in enumerate(self.snaps):
            hi = h - (thx * sy - thy * sx)
            pen = self.d0[i] - hi
            f = 0.0
            if self.blocked[i]:
                if pen > 0.0:
                    f = 4e4 * pen + 400.0 * vz
            elif not self.clicked[i] and self.k[i] > 0.0:
                if pen >= self.length[i]:
                    self.clicked[i] = True
                    self.click_times.append(t)
                elif pen > 0.0:
                    f = self.k[i] * pen
            if hi < 0.0:
                f += self.k_stop * (-hi) + self.c_stop * vz
            if f <= 0.0:
                continue
            ra, rb = self.radial[i]
            fz -= f
            fx -= self.radial_ratio * f * ra
            fy -= self.radial_ratio * f * rb
            tx -= sy * f
            ty += sx * f
        self._prev_t = (tx, ty)
        return (fx, fy, fz, tx, ty, tz, qx, qy, qz)


@dataclass
class ScrewSite:
    """One threaded hole (toy) or one pre-placed bolt (speaker) in the goal frame.

    ``z_contact``: tool height (goal-frame z) at which the screw tip / bolt head is
    first met; the thread then carries it ``travel`` further to the seat.
    """

    xy: tuple[float, float]
    z_contact: float
    travel: float
    mode: str = "ok"  # ok | cross_thread | stripped | flat | detached
    t_form0: float = 0.01  # N m, running torque at the start
    t_form_slope: float = 0.0  # N m per metre of engagement
    t_clutch: float = 0.5  # N m, shut-off torque
    k_seat: float = 1.0  # N m/rad once the head is down
    bind_at: float = 1.0  # cross-thread: engagement (m) where the thread binds
    strip_at: float = 1.0  # stripped: engagement (m) or, at the seat, torque (N m)
    t_spin: float = 0.04  # torque while spinning freely (stripped, flat)
    cam_angle: float = 0.0  # rotation before the bit drops into the head recess (rad)
    adv: float = 0.0
    state: str = "free"  # free|threading|seating|tightened|stalled|stripped|flat|lost
    seat_angle: float = 0.0
    peak: float = 0.0
    t_off: float = 0.0
    engaged: bool = False
    cam_left: float = 0.0
    extra: dict = field(default_factory=dict)


class ScrewEnv:
    """A push-to-start screwdriver with a shut-off clutch on one or more sites.

    The driver turns at ``omega0`` while the axial force exceeds ``f_act`` (push to
    start) and stops for good at the clutch torque until the bit is lifted. The
    thread advances the screw by ``pitch`` per turn; the tool rests on the head.
    The reading's Tz is the torque the bit applies to the screw (tightening > 0).
    """

    def __init__(self, *, sites: list[ScrewSite], pitch: float, omega0: float,
                 f_act: float, carried: bool, tip_offset: tuple[float, float] = (0.0, 0.0),
                 tilt: float = 0.0, tilt_dir: float = 0.0, capture: float = 1.1e-3,
                 screw_len: float = 8e-3, k_contact: float = 3e4) -> None:
        self.sites = sites
        self.pitch = pitch
        self.omega0 = omega0
        self.f_act = f_act
        self.carried = carried  # toy: the screw rides on the magnetic bit
        self.tip_offset = tip_offset
        self.tilt = tilt
        self.tilt_dir = tilt_dir
        self.capture = capture
        self.screw_len = screw_len
        self.k_contact = k_contact
        self.c_contact = 2 * 0.6 * math.sqrt(k_contact * 2.5)
        self.omega = 0.0
        self.phi = 0.0
        self.on = False
        self.armed = True
        self.torque = 0.0
        self.k_rot = 40.0
        self.reach = max(s.z_contact for s in sites) - 4e-3

    @property
    def count(self) -> int:
        return sum(s.state == "tightened" for s in self.sites)

    def succeeded(self, final_height: float) -> bool:
        return self.outcome(final_height) == "ok"

    def outcome(self, final_height: float) -> str:
        """What physically happened: ``"ok"`` or the failure mode it amounts to."""
        states = {s.state for s in self.sites}
        for state, mode in (("lost", "detached"), ("flat", "flat_surface"),
                            ("stalled", "cross_thread" if self.carried else "not_seated"),
                            ("stripped", "stripped")):
            if state in states:
                return mode
        return "ok" if states == {"tightened"} else "not_tightened"

    def _site(self, x: float, y: float) -> ScrewSite | None:
        for s in self.sites:
            if math.hypot(x - s.xy[0], y - s.xy[1]) < 8e-3:
                return s
        return None

    def contact(self, x: float, y: float, z: float, vx: float, vy: float, vz: float,
                rx: float, ry: float, rz: float, t: float) -> tuple[float, ...]:
        site = self._site(x, y) if z > self.reach else None
        f_ax = 0.0
        fx = fy = fz = tx = ty = 0.0
        load = 0.0
        omega_prev = self.omega
        if site is not None:
            fx, fy, fz, f_ax, load = self._site_contact(site, x, y, z, vz, t)
        # push-to-start drive with a shut-off clutch
        if f_ax < 0.3 * self.f_act:
            self.armed = True
        if f_ax > self.f_act and self.armed:
            self.on = True
        if f_ax < 0.5 * self.f_act or not self.armed:
            self.on = False
        target = self.omega0 if self.on else 0.0
        self.omega += (target - self.omega) * DT / 0.03
        self.phi += self.omega * DT
        spin_up = 3e-5 * (self.omega - omega_prev) / DT
        tz = -(load + spin_up)
        return (fx, fy, fz, tx, ty, tz, rx, ry, rz)

    def _shut_off(self, site: ScrewSite, torque: float, t: float, state: str) -> None:
        site.state = state
        site.peak = torque
        site.t_off = t
        self.on = False
        self.armed = False

    def _site_contact(self, s: ScrewSite, x: float, y: float, z: float, vz: float,
                      t: float) -> tuple[float, float, float, float, float]:
        dphi = self.omega * DT
        turning = self.omega / self.omega0
        fx = fy = 0.0
        if s.state == "free":
            if z < s.z_contact:
                return (0.0, 0.0, 0.0, 0.0, 0.0)
            # first touch: does the tip find the hole?
            ox, oy = self._offset()
            miss = math.hypot(x + ox - s.xy[0], y + oy - s.xy[1]) > self.capture
            if s.mode == "detached":
                s.state = "lost"
                s.extra["t_lost"] = t
            elif self.carried and miss:
                s.state = "flat"
            else:
                s.state = "threading"
                s.cam_left = s.cam_angle
        z_ob = s.z_contact + s.adv
        if s.state == "lost":  # the screw was knocked off; the bit goes on to the surface
            if t - s.extra["t_lost"] < 0.04:
                z_ob = s.z_contact + 2e3 * (t - s.extra["t_lost"]) ** 2
            else:
                z_ob = s.z_contact + s.travel + 2.5e-3
        elif s.state == "threading" and s.cam_left > 0.0:
            z_ob -= 0.5e-3  # the bit rides on the head until it drops into the recess
        pen = z - z_ob
        v_ob = 0.0
        load = 0.0
        if s.state == "threading" and s.cam_left <= 0.0:
            v_ob = self.pitch * self.omega / (2 * math.pi)
        f_ax = max(self.k_contact * pen + self.c_contact * (vz - v_ob), 0.0) if pen > 0.0 else 0.0
        st = s.state
        if st == "lost":
            load = 0.004 * turning
        elif st == "flat":
            load = (s.t_spin * (1 + 0.3 * math.sin(2 * self.phi)) + 0.002 * f_ax) * turning
            s.adv = min(s.adv + 0.05e-3 * dphi / (2 * math.pi), 0.3e-3)
            skate = 0.15 * f_ax * turning
            fx = -skate * math.cos(self.phi + 0.7)
            fy = -skate * math.sin(self.phi + 0.7)
        elif st == "threading":
            if s.cam_left > 0.0:
                s.cam_left -= dphi
                load = (0.02 + 0.01 * math.sin(6 * self.phi)) * turning
            else:
                load = s.t_form0 + s.t_form_slope * s.adv + 0.002 * f_ax
                step = self.pitch * dphi / (2 * math.pi)
                if s.mode == "cross_thread" and s.adv > s.bind_at:
                    load += 900.0 * (s.adv - s.bind_at)
                    step *= 0.5
                load *= turning
                if s.mode == "stripped" and self.carried and s.adv >= s.strip_at:
                    s.state = "stripped"
                elif load >= s.t_clutch:
                    self._shut_off(s, load, t, "stalled")
                else:
                    s.adv += step
                    if s.adv >= s.travel:
                        s.adv = s.travel
                        s.state = "seating"
                        s.extra["t_run"] = load
        elif st == "seating":
            s.seat_angle += dphi
            load = (s.extra["t_run"] + s.k_seat * s.seat_angle) * max(turning, 0.2)
            if s.mode == "stripped" and load >= s.strip_at:
                s.state = "stripped"
            elif load >= s.t_clutch:
                self._shut_off(s, load, t, "tightened")
        elif st == "stripped":
            load = s.t_spin * (1 + 0.25 * math.sin(self.phi)) * turning
            if s.adv < s.travel - 0.2e-3:
                s.adv = min(s.adv + 1.5e-5 * f_ax * DT, s.travel - 0.2e-3)
        if st in ("tightened", "stalled"):
            # motor off: the twist in the gear train relaxes to a residual
            dt_off = t - s.t_off
            load = s.peak * (0.3 + 0.7 * math.exp(-dt_off / 0.06))
        if st in ("threading", "seating", "tightened", "stalled", "stripped") and s.cam_left <= 0:
            # the tip sits in the hole (the bit in the head's recess) while pushed: it
            # centres the (eccentric, tilted) screw
            ox, oy = self._offset()
            k_hole = (1.5e4 if self.carried else 2e3) * min(f_ax / 4.0, 1.0)
            fx += -k_hole * (x + ox - s.xy[0])
            fy += -k_hole * (y + oy - s.xy[1])
            if self.tilt > 0.0:
                fx += -f_ax * math.tan(self.tilt) * math.cos(self.tilt_dir + self.phi)
                fy += -f_ax * math.tan(self.tilt) * math.sin(self.tilt_dir + self.phi)
        return (fx, fy, -f_ax, f_ax, load)

    def _offset(self) -> tuple[float, float]:
        """Lateral offset of the screw tip from the bit axis; it turns with the bit."""
        if not self.carried:
            return (0.0, 0.0)
        c, s = math.cos(self.phi), math.sin(self.phi)
        ox, oy = self.tip_offset
        ox += self.screw_len * math.tan(self.tilt) * math.cos(self.tilt_dir)
        oy += self.screw_len * math.tan(self.tilt) * math.sin(self.tilt_dir)
        return (c * ox - s * oy, s * ox + c * oy)


Env = SnapEnv | ScrewEnv


# =========================================================================== integration
@dataclass(frozen=True)
class Trajectory:
    """A simulated run at 1 kHz in the goal frame.

    Attributes:
        t_s: ndarray of shape (n,), simulation time.
        position_m: ndarray of shape (n, 3), tool centre point.
        rotvec: ndarray of shape (n, 3), tool orientation relative to the goal.
        wrench: ndarray of shape (n, 6), force (N) and torque about the tool centre
            point (N m) the tool exerts on the environment, goal frame.
        accel: ndarray of shape (n, 3), acceleration of the tool (m/s^2), goal frame.
        outcome: what physically happened, ``"ok"`` or a failure mode.
        approach_end_s: end of the free approach (start of the insertion primitive).
    """

    t_s: Array
    position_m: Array
    rotvec: Array
    wrench: Array
    accel: Array
    outcome: str
    approach_end_s: float

    @property
    def success(self) -> bool:
        return self.outcome == "ok"


def integrate(controller: Controller, env: Env, gains: Gains, *, s0: Array,
              n_max: int) -> Trajectory:
    """Integrate ``m a = K (sp - s) - D v + f_env`` (semi-implicit Euler, 1 kHz)."""
    m = gains.mass
    kl, kz = gains.k_lat, gains.k_z
    dl, dz = 2 * gains.zeta * math.sqrt(kl * m), 2 * gains.zeta * math.sqrt(kz * m)
    env.k_rot = gains.k_rot
    x, y, z = (float(v) for v in s0)
    vx = vy = vz = 0.0
    rec: list[tuple[float, ...]] = []
    for i in range(n_max):
        t = i * DT
        sp = controller.setpoint(i, t, x, y, z, env)
        if sp is None:
            break
        fx, fy, fz, tx, ty, tz, qx, qy, qz = env.contact(x, y, z, vx, vy, vz, sp[3], sp[4],
                                                         sp[5], t)
        ax = (kl * (sp[0] - x) - dl * vx + fx) / m
        ay = (kl * (sp[1] - y) - dl * vy + fy) / m
        az = (kz * (sp[2] - z) - dz * vz + fz + controller.push) / m
        rec.append((t, x, y, z, qx, qy, qz, -fx, -fy, -fz, -tx, -ty, -tz, ax, ay, az))
        vx += ax * DT
        vy += ay * DT
        vz += az * DT
        x += vx * DT
        y += vy * DT
        z += vz * DT
    a = np.array(rec)
    height = float(env.seat[2] - a[-1, 3]) if isinstance(env, SnapEnv) else 0.0
    return Trajectory(t_s=a[:, 0], position_m=a[:, 1:4], rotvec=a[:, 4:7], wrench=a[:, 7:13],
                      accel=a[:, 13:16], outcome=env.outcome(height),
                      approach_end_s=controller.approach_end_s)


class Controller:
    """Base of the two drivers: ``setpoint`` gives (x, y, z, rx, ry, rz) or None to stop."""

    push = 0.0  # feed-forward force along z (N), the human's push
    approach_end_s = 0.0

    def setpoint(self, i: int, t: float, x: float, y: float, z: float,
                 env: Env) -> tuple[float, ...] | None:
        raise NotImplementedError


class Replay(Controller):
    """A precomputed setpoint trajectory (the robot running its DMPs)."""

    def __init__(self, setpoints: Array, approach_end_s: float) -> None:
        self.rows = [tuple(r) for r in setpoints.tolist()]
        self.approach_end_s = approach_end_s

    def setpoint(self, i: int, t: float, x: float, y: float, z: float,
                 env: Env) -> tuple[float, ...] | None:
        return self.rows[i] if i < len(self.rows) else None
