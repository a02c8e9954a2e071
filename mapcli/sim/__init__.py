"""Synthetic ROS 2 MCAP logs of the seed's five use cases (seed Section IV, Table I).

A seeded, deterministic simulator behind ``mapcli simulate``; the logs are
synthetic (see ``docs/sample_logs.md``). Demos are kinesthetic (a human arm with
tremor, speed variation and its own push force, one style per demonstrator);
reproductions are the robot running two DMPs learned from the recorded demo
(approach, then insertion) under Cartesian impedance, from random start poses to
random fixture poses.

Modules, in the order a run flows through them:

* :mod:`.physics`: contact models (snaps, screws), the controllers' base, the
  1 kHz integrator.
* :mod:`.tasks`: the five tasks' parts, failure modes and start poses.
* :mod:`.human`: the demonstrator (kinesthetic demos).
* :mod:`.robot`: the DMPs a reproduction replays.
* :mod:`.sensor`: the F/T sensor, robot driver and recorder (:class:`SimulatedRun`).
* :mod:`.writer`: the ROS 2 MCAP file (:func:`write_run_mcap`).
* :mod:`.generator`: layout, seeding, :func:`simulate_run` and the
  ``sample_logs/`` tree (:func:`generate_dataset_tree`).
"""

from __future__ import annotations

from mapcli.sim.generator import (
    LAYOUT,
    TASKS,
    dataset_plan,
    generate_dataset,
    generate_dataset_tree,
    run_rng,
    simulate_run,
)
from mapcli.sim.sensor import SimulatedRun
from mapcli.sim.writer import GOAL_TOPIC, POSE_TOPIC, WRENCH_TOPIC, write_run_mcap

__all__ = [
    "GOAL_TOPIC",
    "LAYOUT",
    "POSE_TOPIC",
    "TASKS",
    "WRENCH_TOPIC",
    "SimulatedRun",
    "dataset_plan",
    "generate_dataset",
    "generate_dataset_tree",
    "run_rng",
    "simulate_run",
    "write_run_mcap",
]
