"""The shared ROS message definitions (mapcli/logs/definitions.py)."""

from __future__ import annotations

import pytest

from mapcli import simulate
from mapcli.logs.definitions import ROS2_TEXT, msg_definition, parse_definitions


def test_the_simulator_records_the_shared_definitions() -> None:
    # the simulator can take its schemas from here without changing a byte of its logs
    assert msg_definition("geometry_msgs/msg/WrenchStamped") == simulate.WRENCH_STAMPED_DEF
    assert msg_definition("geometry_msgs/msg/PoseStamped") == simulate.POSE_STAMPED_DEF


@pytest.mark.parametrize("ros", [1, 2])
@pytest.mark.parametrize("type_name", sorted(set(ROS2_TEXT) - {"builtin_interfaces/Time"}))
def test_leaving_out_comments_keeps_every_field(type_name: str, ros: int) -> None:
    full = parse_definitions(type_name, msg_definition(type_name, ros=ros))
    bare = msg_definition(type_name, ros=ros, comments=False)
    assert "#" not in bare
    assert parse_definitions(type_name, bare) == full
    assert full[type_name]  # the main message has fields
