"""Several arms, from anywhere: `armctl serve` over Zenoh, and its clients (docs/remote.md).

Owns the served arm (`server.ArmServer`: joint states in ROS 2 CDR, the `run` and `state`
queryables, `stop`, the `events`, the liveliness token), the client (`client.RemoteArm`,
`served_arms`), the names and key expressions under ``armctl/NAME/`` (`names`), the Zenoh
configuration and the zero-configuration rule (`session`), the JointState codec (`joint_state`)
and the relay of what a served run prints (`relay`). Sits above `control`, `views` and
`hardware`: it imports `errors`, `config`, `control` (the run sink interface, the stop signal's
exception), `views` (the ROS 2 message definitions and codec) and `hardware` (the readings of a
backend's state); the motion itself is the command line's `run.execute`, handed in by `armctl
serve` as a `server.Runner`, so nothing here imports the CLI. Zenoh (eclipse-zenoh, the
`[remote]` extra) is imported when a session is opened.
"""

__all__ = ["RemoteArm", "served_arms"]


def __getattr__(name: str):
    if name in __all__:
        from armctl.remote import client

        return getattr(client, name)
    raise AttributeError(f"module 'armctl.remote' has no attribute {name!r}")
