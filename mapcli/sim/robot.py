"""The robot's skill: two DMPs (approach, insertion) learned from the recorded demo.

A reproduction replays them under Cartesian impedance from a random start pose
to a random fixture pose; the impedance set point leads the DMP by the task's
press depth near the part.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from mapcli.sim.human import DEMO_REST_S
from mapcli.sim.physics import DT
from mapcli.sim.sensor import SimulatedRun
from mapcli.sim.tasks import geometry

Array = NDArray[np.float64]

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
    tt = np.arange(0.0, tau, DT)
    yy = np.column_stack([np.interp(tt, t - t[0], y[:, j]) for j in range(y.shape[1])])
    yy = gaussian_filter1d(yy, 25, axis=0, mode="nearest")
    yd = np.gradient(yy, DT, axis=0) * tau
    ydd = np.gradient(yd, DT, axis=0) * tau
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
    t = np.arange(n_steps) * DT
    x = np.exp(-ALPHA_X * t / tau)
    f = dmp.forcing(x)
    y = np.array(y0, float)
    v = np.zeros_like(y)
    out = np.empty((n_steps, y.size))
    a_off = k * (goal - y0)
    for i in range(n_steps):
        out[i] = y
        vdot = (k * (goal - y) - d * v - a_off * x[i] + k * f[i]) / tau
        v = v + vdot * DT
        y = y + v / tau * DT
    return out


def press_offset(task: str, setpoints: Array) -> Array:
    """Impedance set-point offset along z (n,) near the contact: the robot pushes by
    aiming ``press`` beyond the DMP's position, ramped in over the last 25 mm."""
    geo = geometry(task)
    z_c, press, sites = geo.z_contact, geo.press, geo.sites
    u = np.clip((setpoints[:, 2] - (z_c - 25e-3)) / 20e-3, 0.0, 1.0)
    depth = u * u * (3 - 2 * u)
    d = np.min([np.hypot(setpoints[:, 0] - x, setpoints[:, 1] - y) for x, y in sites], axis=0)
    w = np.clip((10e-3 - d) / 5e-3, 0.0, 1.0)
    return press * depth * w * w * (3 - 2 * w)


def robot_setpoints(task: str, demo: SimulatedRun, start: np.ndarray,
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
    rest = np.repeat(start[None], int(rng.uniform(0.1, 0.25) / DT), axis=0)
    seg1 = rollout_dmp(dmp1, start, y[m1][-1], tau=tau1, n_steps=int(1.15 * tau1 / DT))
    seg2 = rollout_dmp(dmp2, seg1[-1], np.zeros(6), tau=tau2,
                       n_steps=int((tau2 + rng.uniform(0.25, 0.35)) / DT))
    sp = np.vstack([rest, seg1, seg2])
    sp[:, 2] += press_offset(task, sp)
    return sp, (len(rest) + len(seg1)) * DT
