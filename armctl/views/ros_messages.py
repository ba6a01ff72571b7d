"""The ROS 2 messages the MCAP log carries, as their full `.msg` definitions and as plain dicts.

A ROS 2 MCAP schema is the message's definition followed by every type it uses, each after a
line of 80 '=' and ``MSG: package/Type`` (what `ros2 bag` writes; `mcap-ros2-support` encodes
and decodes CDR from it), so a reader needs no ROS installation. Definitions from the ROS 2
interfaces (common_interfaces, rcl_interfaces), comments left out. `cdr_encoder` / `cdr_decoder`
give that library's CDR codec of one type (standard CDR with its 4-byte encapsulation header, as
ROS 2 puts it on the wire): `armctl serve` publishes its joint states with it.
"""

from __future__ import annotations

import math

import numpy as np

TIME = "int32 sec\nuint32 nanosec\n"  # builtin_interfaces/Time
DURATION = "int32 sec\nuint32 nanosec\n"  # builtin_interfaces/Duration
HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"  # std_msgs/Header
DEFINITIONS = {
    "builtin_interfaces/Time": TIME,
    "builtin_interfaces/Duration": DURATION,
    "std_msgs/Header": HEADER,
    "std_msgs/String": "string data\n",
    "sensor_msgs/JointState": "std_msgs/Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
                              "float64[] effort\n",
    "trajectory_msgs/JointTrajectoryPoint": "float64[] positions\nfloat64[] velocities\nfloat64[] accelerations\n"
                                            "float64[] effort\nbuiltin_interfaces/Duration time_from_start\n",
    "trajectory_msgs/JointTrajectory": "std_msgs/Header header\nstring[] joint_names\n"
                                       "JointTrajectoryPoint[] points\n",
    "diagnostic_msgs/KeyValue": "string key\nstring value\n",
    "diagnostic_msgs/DiagnosticStatus": "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\n\nbyte level\n"
                                        "string name\nstring message\nstring hardware_id\nKeyValue[] values\n",
    "diagnostic_msgs/DiagnosticArray": "std_msgs/Header header\nDiagnosticStatus[] status\n",
}
USES = {  # type -> the types its definition refers to, in the order they are appended
    "std_msgs/Header": ("builtin_interfaces/Time",),
    "sensor_msgs/JointState": ("std_msgs/Header", "builtin_interfaces/Time"),
    "trajectory_msgs/JointTrajectory": ("std_msgs/Header", "builtin_interfaces/Time",
                                        "trajectory_msgs/JointTrajectoryPoint", "builtin_interfaces/Duration"),
    "diagnostic_msgs/DiagnosticArray": ("std_msgs/Header", "builtin_interfaces/Time",
                                        "diagnostic_msgs/DiagnosticStatus", "diagnostic_msgs/KeyValue"),
}
SEPARATOR = "=" * 80
OK, WARN, ERROR = 0, 1, 2  # DiagnosticStatus levels


def schema_name(message_type: str) -> str:
    """"sensor_msgs/JointState" -> "sensor_msgs/msg/JointState", as ROS 2 names a schema."""
    package, name = message_type.split("/")
    return f"{package}/msg/{name}"


def definition(message_type: str) -> str:
    """The full definition text of `message_type` ("sensor_msgs/JointState"), every used type appended."""
    parts = [DEFINITIONS[message_type]]
    for used in USES.get(message_type, ()):
        parts.append(f"{SEPARATOR}\nMSG: {used}\n{DEFINITIONS[used]}")
    return "\n".join(parts)


def cdr_encoder(message_type: str):
    """dict of `message_type` ("sensor_msgs/JointState") -> its CDR bytes, encapsulation header first
    (mcap-ros2-support's encoder, the one the MCAP log writes with)."""
    from mcap_ros2._dynamic import serialize_dynamic

    return serialize_dynamic(schema_name(message_type), definition(message_type))[schema_name(message_type)]


def cdr_decoder(message_type: str):
    """CDR bytes of `message_type` -> the message (attributes named as its fields)."""
    from mcap_ros2._dynamic import generate_dynamic

    return generate_dynamic(schema_name(message_type), definition(message_type))[schema_name(message_type)]


def stamp(unix_time: float) -> dict:
    """builtin_interfaces/Time of a UNIX time [s]."""
    nanoseconds = round(unix_time * 1e9)
    return {"sec": nanoseconds // 1_000_000_000, "nanosec": nanoseconds % 1_000_000_000}


def duration(seconds: float) -> dict:
    """builtin_interfaces/Duration of `seconds` >= 0."""
    return stamp(seconds)


def header(unix_time: float, frame_id: str = "") -> dict:
    return {"stamp": stamp(unix_time), "frame_id": frame_id}


def joint_state(unix_time: float, names, position, velocity=(), effort=()) -> dict:
    """sensor_msgs/JointState: angles [rad], velocities [rad/s], efforts [N m] (n,) or empty."""
    return {"header": header(unix_time), "name": list(names), "position": _floats(position),
            "velocity": _floats(velocity), "effort": _floats(effort)}


def joint_trajectory(unix_time: float, names, times: np.ndarray, angles: np.ndarray) -> dict:
    """trajectory_msgs/JointTrajectory of `angles` (N, n) [rad] at `times` (N,) [s] from its start,
    velocities by finite differences [rad/s]."""
    velocities = np.gradient(angles, times, axis=0) if len(times) > 1 else np.zeros_like(angles)
    points = [{"positions": _floats(q), "velocities": _floats(v), "accelerations": [], "effort": [],
               "time_from_start": duration(t)} for t, q, v in zip(times, angles, velocities)]
    return {"header": header(unix_time), "joint_names": list(names), "points": points}


def diagnostic_array(unix_time: float, statuses: list[dict]) -> dict:
    """diagnostic_msgs/DiagnosticArray of `statuses` (from `diagnostic_status`)."""
    return {"header": header(unix_time), "status": statuses}


def diagnostic_status(name: str, hardware_id: str, values: dict[str, object], level: int = OK,
                      message: str = "") -> dict:
    """diagnostic_msgs/DiagnosticStatus with `values` written as strings (NaN as "nan")."""
    return {"level": level, "name": name, "message": message, "hardware_id": hardware_id,
            "values": [{"key": key, "value": _text(value)} for key, value in values.items()]}


def _floats(values) -> list[float]:
    return [float(v) for v in np.asarray(values, dtype=float).ravel()]


def _text(value) -> str:
    if isinstance(value, float) and not math.isnan(value):
        return repr(value)
    return str(value)
