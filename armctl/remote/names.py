"""A served arm's NAME and its Zenoh key expressions, all under ``armctl/NAME/`` (docs/remote.md).

zenoh-bridge-ros2dds maps the ROS 2 topic ``/a/b`` to the Zenoh key ``a/b``, so NAME must be a
ROS 2 name component: letters, digits and ``_``, not starting with a digit; then
``armctl/NAME/joint_states`` is the ROS topic ``/armctl/NAME/joint_states``.
"""

from __future__ import annotations

import re

from armctl.errors import InputError

PREFIX = "armctl"
_COMPONENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
JOINT_STATES = "joint_states"  # sensor_msgs/msg/JointState in CDR: at the control rate moving, >= 10 Hz idle
RUN = "run"  # queryable: the payload a waypoint file's text, the reply accepted or refused (JSON)
EVENTS = "events"  # JSON events of the runs: accepted, output, progress, end
STOP = "stop"  # put: stop safely now
STATE = "state"  # queryable: the arm's name, joints, present readings and idle / running / fault (JSON)
CLIENTS = "clients"  # liveliness tokens of the clients whose runs stop when they go


def check_name(name: str) -> str:
    """`name` if it is a ROS 2 name component; InputError saying the rule otherwise."""
    if not _COMPONENT.fullmatch(name or ""):
        raise InputError(f"--name {name!r}: expected a ROS 2 name component (letters, digits and _, not starting "
                         "with a digit; no - or /), e.g. left_arm: the arm is served as the topics "
                         f"/{PREFIX}/NAME/...")
    return name


def arm_token(name: str) -> str:
    """The liveliness token of the served arm `name`: ``armctl/NAME``."""
    return f"{PREFIX}/{name}"


ALL_ARMS = f"{PREFIX}/*"  # the liveliness tokens of every served arm


def key(name: str, leaf: str) -> str:
    """``armctl/NAME/LEAF`` (LEAF one of JOINT_STATES, RUN, EVENTS, STOP, STATE)."""
    return f"{PREFIX}/{name}/{leaf}"


def client_token(name: str, client: str) -> str:
    """The liveliness token a client holds while its run on `name` must go on: ``armctl/NAME/clients/ID``."""
    return f"{PREFIX}/{name}/{CLIENTS}/{client}"


def served_name(token: str) -> str:
    """The NAME of a served arm's liveliness token ``armctl/NAME``."""
    return token.split("/", 1)[1]
