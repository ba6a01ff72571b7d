"""The MCAP run log: ROS 2 messages in CDR that Foxglove and `ros2 bag` open (docs/run-logs.md).

Topics: ``/plan`` (trajectory_msgs/msg/JointTrajectory, once: the planned joint path at the
cycle times), ``/joint_commands`` and ``/joint_states`` (sensor_msgs/msg/JointState every
cycle: commanded position; measured position, velocity, effort [N m] as the backend reads it —
the simulated motor torque, or the servo's current times its model's torque constant — never
amperes), ``/diagnostics`` (diagnostic_msgs/msg/DiagnosticArray every DIAGNOSTICS_PERIOD: the raw servo
state the backend has — current [A], input voltage [V], temperature [°C], hardware errors — one
status per joint), ``/summary`` (std_msgs/msg/String: the run's summary as YAML, at the end).
Stamps are UNIX time: the wall clock when the run began plus the run's clock (a command at the
time it was sent, a state at its read). The arm file rides along as an attachment, and the
metadata record ``armctl`` holds the version, arm, backend, rate, start and waypoint times.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

import numpy as np
import yaml

from armctl.control.runlog import Cycle, LoggedRun, RunStart, RunSummary
from armctl.errors import ShapeError
from armctl.views import ros_messages as ros

TOPICS = {"/plan": "trajectory_msgs/JointTrajectory", "/joint_commands": "sensor_msgs/JointState",
          "/joint_states": "sensor_msgs/JointState", "/diagnostics": "diagnostic_msgs/DiagnosticArray",
          "/summary": "std_msgs/String"}
METADATA = "armctl"
DIAGNOSTICS_PERIOD = 0.1  # [s] of the run's clock between /diagnostics (encoding one costs ~0.2 ms)


def waypoint_times(trajectory) -> list[tuple[str, float]]:
    """[(name, arrival time [s])] of a planning Plan's keyframes; [] for a trajectory without them."""
    return [(k.name, float(k.time)) for k in getattr(trajectory, "keyframes", ())]


class McapLog:
    """The MCAP run log written to `path` (a `control.runlog.RunSink`); `arm`: the ArmSpec, whose
    file is attached; `version`: armctl's."""

    def __init__(self, path: str | Path, arm, version: str):
        self.path = Path(path)
        self.arm, self.version = arm, version
        self.cycles = 0
        self._file = self._writer = None

    def open(self, start: RunStart) -> None:
        from mcap_ros2.writer import Writer

        self._file = self.path.open("wb")
        self._writer = writer = Writer(self._file)
        self._schemas = {topic: writer.register_msgdef(ros.schema_name(kind), ros.definition(kind))
                         for topic, kind in TOPICS.items()}
        self.start = start
        self._next_diagnostics = 0.0  # [s] run clock
        self.names = list(start.joint_names)
        self.label = str(getattr(start.backend, "label", type(start.backend).__name__))
        writer.add_metadata(METADATA, {
            "armctl_version": self.version, "arm": self.arm.name, "backend": self.label,
            "rate_hz": repr(float(start.rate)), "wall_start": repr(start.wall_start),
            "joint_names": json.dumps(self.names), "waypoints": json.dumps(waypoint_times(start.trajectory))})
        if self.arm.source is not None and Path(self.arm.source).is_file():
            now = _nanoseconds(start.wall_start)
            writer.add_attachment(now, now, Path(self.arm.source).name, "application/yaml",
                                  Path(self.arm.source).read_bytes())
        self._write("/plan", start.wall_start, ros.joint_trajectory(start.wall_start, self.names, start.times,
                                                                    start.targets))

    def _write(self, topic: str, unix_time: float, message: dict) -> None:
        ns = _nanoseconds(unix_time)
        self._writer.write_message(topic, self._schemas[topic], message, log_time=ns, publish_time=ns)

    def write(self, cycle: Cycle) -> None:
        wall = self.start.wall_start
        reading = cycle.reading
        self._write("/joint_commands", wall + cycle.sent, ros.joint_state(wall + cycle.sent, self.names,
                                                                          cycle.command))
        read_at = wall + cycle.clock
        self._write("/joint_states", read_at, ros.joint_state(read_at, self.names, reading.position,
                                                              reading.velocity, reading.effort))
        if cycle.clock >= self._next_diagnostics:
            self._next_diagnostics = cycle.clock + DIAGNOSTICS_PERIOD
            self._write("/diagnostics", read_at, ros.diagnostic_array(read_at, self._statuses(reading)))
        self.cycles += 1

    def _statuses(self, reading) -> list[dict]:
        """One DiagnosticStatus a joint: what the backend holds of its servo (see the module doc)."""
        backend = self.start.backend
        current = getattr(backend, "current", None)  # [A] of the last read (Dynamixel)
        status = getattr(backend, "status", None) or {}  # joint -> ServoStatus of the last poll (Dynamixel)
        statuses = []
        for i, name in enumerate(self.names):
            values = {"effort [N m]": float(reading.effort[i]), "velocity [rad/s]": float(reading.velocity[i])}
            if current is not None:
                values["current [A]"] = float(np.asarray(current)[i])
            servo = status.get(name) if isinstance(status, dict) else None
            level, message = ros.OK, ""
            if servo is not None:
                values["input voltage [V]"] = float(servo.voltage)
                values["temperature [deg C]"] = float(servo.temperature)
                values["hardware error"] = ", ".join(servo.hardware_error) or "none"
                if servo.hardware_error:
                    level, message = ros.ERROR, ", ".join(servo.hardware_error)
            statuses.append(ros.diagnostic_status(name, f"{self.label}: {name}", values, level, message))
        return statuses

    def close(self, summary: RunSummary) -> None:
        if self._writer is None:
            return
        try:
            end = self.start.wall_start + summary.duration
            self._write("/summary", end, {"data": yaml.safe_dump(summary.as_dict(), sort_keys=False)})
            self._writer.finish()
        finally:
            self._file.close()
            self._writer = None


def _nanoseconds(unix_time: float) -> int:
    return round(unix_time * 1e9)


class McapRun(NamedTuple):
    """An MCAP run log read back."""

    run: LoggedRun  # t: the commands' stamps from the run's start [s]
    waypoints: list[tuple[str, float]]  # (label, time [s])
    metadata: dict[str, str]


def read_mcap_log(path: str | Path) -> McapRun:
    """Read back an MCAP log written by `McapLog` with mcap's reader and the ROS 2 decoder
    (ShapeError when it has no /joint_commands and /joint_states of the same joints)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    columns: dict[str, list] = {"/joint_commands": [], "/joint_states": []}
    names: set[tuple[str, ...]] = set()
    with Path(path).open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        metadata = {}
        for record in reader.iter_metadata():
            if record.name == METADATA:
                metadata = dict(record.metadata)
        for _, channel, _, message in reader.iter_decoded_messages(topics=list(columns)):
            columns[channel.topic].append((message.header.stamp.sec + message.header.stamp.nanosec * 1e-9,
                                           list(message.position)))
            names.add(tuple(message.name))
    commands, states = columns["/joint_commands"], columns["/joint_states"]
    if len(names) != 1 or len(commands) != len(states) or not commands:
        raise ShapeError(f"{path}: expected /joint_commands and /joint_states of one set of joints, one each a "
                         f"cycle; found {len(commands)} and {len(states)} messages of {len(names)} joint lists")
    start = float(metadata.get("wall_start", commands[0][0]))
    t = np.array([stamp for stamp, _ in commands]) - start
    run = LoggedRun(names.pop(), t, np.array([q for _, q in commands]), np.array([q for _, q in states]))
    waypoints = [(str(label), float(time)) for label, time in json.loads(metadata.get("waypoints", "[]"))]
    return McapRun(run, waypoints, metadata)
