"""The shared ROS message definitions (mapcli/logs/definitions.py)."""

from __future__ import annotations

import pytest

from mapcli.logs.definitions import ROS2_TEXT, msg_definition, parse_definitions
from mapcli.sim import writer as sim_writer


def test_the_simulator_records_the_shared_definitions() -> None:
    # The committed sample logs carry these exact texts (test_simulate regenerates them
    # byte for byte); spelled out here so a change to the shared texts shows up by name.
    wrench = sim_writer.WRENCH_STAMPED_DEF
    assert wrench.startswith("# A wrench with reference coordinate frame and timestamp\n\n"
                             "std_msgs/Header header\nWrench wrench\n")
    assert [line for line in wrench.splitlines() if line.startswith("MSG: ")] == [
        "MSG: geometry_msgs/Wrench", "MSG: geometry_msgs/Vector3", "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time"]
    pose = sim_writer.POSE_STAMPED_DEF
    assert [line for line in pose.splitlines() if line.startswith("MSG: ")] == [
        "MSG: geometry_msgs/Pose", "MSG: geometry_msgs/Point", "MSG: geometry_msgs/Quaternion",
        "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]


@pytest.mark.parametrize("ros", [1, 2])
@pytest.mark.parametrize("type_name", sorted(set(ROS2_TEXT) - {"builtin_interfaces/Time"}))
def test_leaving_out_comments_keeps_every_field(type_name: str, ros: int) -> None:
    full = parse_definitions(type_name, msg_definition(type_name, ros=ros))
    bare = msg_definition(type_name, ros=ros, comments=False)
    assert "#" not in bare
    assert parse_definitions(type_name, bare) == full
    assert full[type_name]  # the main message has fields
