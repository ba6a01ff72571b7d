"""The served arm's joint states as ROS 2 `sensor_msgs/msg/JointState` in standard CDR.

The bytes start with CDR's 4-byte encapsulation header (little endian), as ROS 2 puts a message
on the wire, so a ROS 2 system bridged with zenoh-bridge-ros2dds reads ``armctl/NAME/joint_states``
as its topic ``/armctl/NAME/joint_states``. The message definition is the MCAP log's
(`armctl.views.ros_messages`), encoded and decoded by the same library (mcap-ros2-support).
Fields: header.stamp the UNIX time of the reading, name the joints in chain order, position
[rad], velocity [rad/s], effort [N m] (NaN where the backend does not know it).
"""

from __future__ import annotations

from armctl.views import ros_messages as ros

MESSAGE = "sensor_msgs/JointState"
ROS_TYPE = ros.schema_name(MESSAGE)  # "sensor_msgs/msg/JointState"


class JointStateEncoder:
    """CDR bytes of the joint states of the joints `names` (chain order)."""

    def __init__(self, names):
        self.names = list(names)
        self._encode = ros.cdr_encoder(MESSAGE)

    def encode(self, unix_time: float, state) -> bytes:
        """One message of a backend's JointState `state` read at `unix_time` [s]."""
        return bytes(self._encode(ros.joint_state(unix_time, self.names, state.position, state.velocity,
                                                  state.effort)))


def joint_state_decoder():
    """CDR bytes -> the JointState message (`.header.stamp`, `.name`, `.position`, `.velocity`, `.effort`)."""
    return ros.cdr_decoder(MESSAGE)
