"""ROS message definitions: the standard texts, and a parser for any definition text.

The one place holding the geometry_msgs / std_msgs / ... definitions mapcli
knows: the decoders fall back on their field lists (:data:`KNOWN_FIELDS`) when a
schema lacks them, the fixed-layout CDR path compares a schema with them, and
the test writers (and the simulator) record logs with :func:`msg_definition`.
"""

from __future__ import annotations

import re

SEPARATOR = "=" * 80
HEADER = "std_msgs/Header"
VECTOR3 = "geometry_msgs/Vector3"
QUATERNION = "geometry_msgs/Quaternion"

# ROS 2 texts of each message, as the ROS 2 distribution ships them (comments included).
ROS2_TEXT: dict[str, str] = {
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
    "geometry_msgs/WrenchStamped": (
        "# A wrench with reference coordinate frame and timestamp\n\n"
        "std_msgs/Header header\nWrench wrench\n"),
    "geometry_msgs/Point": (
        "# This contains the position of a point in free space\n"
        "float64 x\nfloat64 y\nfloat64 z\n"),
    "geometry_msgs/Quaternion": (
        "# This represents an orientation in free space in quaternion form.\n\n"
        "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"),
    "geometry_msgs/Pose": (
        "# A representation of pose in free space, composed of position and orientation.\n\n"
        "Point position\nQuaternion orientation\n"),
    "geometry_msgs/PoseStamped": (
        "# A Pose with reference coordinate frame and timestamp\n\nstd_msgs/Header header\n"
        "Pose pose\n"),
    "geometry_msgs/PoseWithCovariance": "Pose pose\nfloat64[36] covariance\n",
    "geometry_msgs/PoseWithCovarianceStamped": (
        "std_msgs/Header header\nPoseWithCovariance pose\n"),
    "geometry_msgs/Transform": "Vector3 translation\nQuaternion rotation\n",
    "geometry_msgs/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\nTransform transform\n"),
    "geometry_msgs/Twist": "Vector3  linear\nVector3  angular\n",
    "geometry_msgs/TwistWithCovariance": "Twist twist\nfloat64[36] covariance\n",
    "nav_msgs/Odometry": (
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
        "geometry_msgs/TwistWithCovariance twist\n"),
    "baxter_core_msgs/EndpointState": (
        "std_msgs/Header header\ngeometry_msgs/Pose pose\ngeometry_msgs/Twist twist\n"
        "geometry_msgs/Wrench wrench\n"),
    "sensor_msgs/JointState": (
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
        "float64[] effort\n"),
}
# ROS 1 differs in the header (seq, a builtin time) and has no field defaults.
ROS1_TEXT: dict[str, str] = {
    "std_msgs/Header": "uint32 seq\ntime stamp\nstring frame_id\n",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
}
# The blocks that follow a main definition, in the order recorders write them.
DEPENDENCIES: dict[str, list[str]] = {
    "std_msgs/Header": ["builtin_interfaces/Time"],
    "geometry_msgs/Wrench": [VECTOR3],
    "geometry_msgs/WrenchStamped": ["geometry_msgs/Wrench", HEADER],
    "geometry_msgs/Pose": ["geometry_msgs/Point", QUATERNION],
    "geometry_msgs/PoseStamped": ["geometry_msgs/Pose", HEADER],
    "geometry_msgs/PoseWithCovariance": ["geometry_msgs/Pose"],
    "geometry_msgs/PoseWithCovarianceStamped": [HEADER, "geometry_msgs/PoseWithCovariance"],
    "geometry_msgs/Transform": [VECTOR3, QUATERNION],
    "geometry_msgs/TransformStamped": [HEADER, "geometry_msgs/Transform"],
    "geometry_msgs/Twist": [VECTOR3],
    "geometry_msgs/TwistWithCovariance": ["geometry_msgs/Twist"],
    "nav_msgs/Odometry": [HEADER, "geometry_msgs/PoseWithCovariance",
                          "geometry_msgs/TwistWithCovariance"],
    "baxter_core_msgs/EndpointState": [HEADER, "geometry_msgs/Pose", "geometry_msgs/Twist",
                                       "geometry_msgs/Wrench"],
    "sensor_msgs/JointState": [HEADER],
}


def _text(name: str, ros: int, comments: bool) -> tuple[str, list[str]]:
    if ros == 2:
        body, deps = ROS2_TEXT[name], DEPENDENCIES.get(name, [])
    else:
        body = ROS1_TEXT.get(name, ROS2_TEXT[name]).replace(f"{HEADER} header", "Header header")
        deps = [] if name == HEADER else DEPENDENCIES.get(name, [])
    if not comments:
        body = "".join(line for line in body.splitlines(keepends=True)
                       if line.strip() and not line.lstrip().startswith("#"))
    return body, deps


def msg_definition(type_name: str, *, ros: int = 2, comments: bool = True) -> str:
    """The concatenated definition of ``pkg/Type`` (or ``pkg/msg/Type``) as recorders store it.

    The main text, then one ``MSG: pkg/Type`` block per dependency (depth first,
    each once), separated by a line of ``=``. ``comments=False`` leaves out
    comment and blank lines (a smaller schema, the same fields).
    """
    main = normalise_type(type_name)
    order: list[str] = []

    def visit(name: str) -> None:
        for dep in _text(name, ros, comments)[1]:
            if dep not in order:
                order.append(dep)
                visit(dep)

    visit(main)
    return "\n".join([_text(main, ros, comments)[0]]
                     + [f"{SEPARATOR}\nMSG: {dep}\n{_text(dep, ros, comments)[0]}"
                        for dep in order])


# --------------------------------------------------------------------------- parsing

_SEPARATOR_LINE = re.compile(r"^={3,}\s*$", re.MULTILINE)
_PRIMITIVES = frozenset([
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "float32", "float64", "string", "wstring", "time", "duration"])

Fields = list[tuple[str, str]]  # [(type, name), ...]


def normalise_type(name: str) -> str:
    """``geometry_msgs/msg/Pose`` (ROS 2) and ``geometry_msgs/Pose`` (ROS 1) -> the latter."""
    parts = name.strip().split("/")
    return parts[0] if len(parts) == 1 else f"{parts[0]}/{parts[-1]}"


def _resolve_type(token: str, package: str) -> str:
    base, bracket, rest = token.partition("[")
    base = re.sub(r"<=\d+$", "", base)
    if base in _PRIMITIVES:
        resolved = base
    elif "/" in base:
        resolved = normalise_type(base)
    elif base == "Header":
        resolved = HEADER
    else:
        resolved = f"{package}/{base}"
    return resolved + (bracket + rest if bracket else "")


def parse_definitions(schema_name: str, text: str) -> dict[str, Fields]:
    """Field lists ``[(type, name), ...]`` of each message in a concatenated definition.

    The first block is the main message (named ``schema_name``); each further
    block starts with ``MSG: pkg/Type``. Types come back normalised
    (``pkg/Type``, arrays keep their ``[...]`` suffix); constants are skipped.
    """
    definitions: dict[str, Fields] = {}
    for index, block in enumerate(_SEPARATOR_LINE.split(text)):
        name = normalise_type(schema_name) if index == 0 else ""
        fields: Fields = []
        for raw in block.splitlines():
            line = raw.split("#", 1)[0].strip()
            if line.startswith("MSG:"):
                name = normalise_type(line[4:])
                continue
            parts = line.split()
            if len(parts) < 2 or "=" in parts[1] or (len(parts) > 2 and parts[2][0] == "="):
                continue
            fields.append((parts[0], parts[1]))
        if name:
            package = name.split("/")[0]
            definitions[name] = [(_resolve_type(t, package), f) for t, f in fields]
    return definitions


def standard_definitions(type_name: str) -> dict[str, Fields]:
    """The parsed ROS 2 definition of a standard message and of everything it contains."""
    return parse_definitions(type_name, msg_definition(type_name))


# Messages whose fields the shape finder knows when a schema's text lacks them.
_RECOGNISED = ("geometry_msgs/Wrench", "geometry_msgs/WrenchStamped", "geometry_msgs/Pose",
               "geometry_msgs/PoseStamped", "geometry_msgs/PoseWithCovariance",
               "geometry_msgs/PoseWithCovarianceStamped", "geometry_msgs/Transform",
               "geometry_msgs/TransformStamped", "nav_msgs/Odometry")
KNOWN_FIELDS: dict[str, Fields] = {
    name: standard_definitions(name)[name] for name in _RECOGNISED}
