"""Zenoh sessions: the configuration from --connect / --listen / --zenoh-config, the zero-configuration
rule of `armctl serve`, and opening a session with errors that name the endpoints.

Nothing listens beyond 127.0.0.1 and multicast scouting is off unless the user says so (a
--listen endpoint, or a --zenoh-config file with its own `listen` or `scouting.multicast`), so
nothing on the network can move an arm until asked. `armctl serve` is a Zenoh router; with no
endpoint given it listens on tcp/127.0.0.1:7447 if that port is free, else it connects to it (the
first `serve` of the machine) and listens on a free local port: the served arms of one machine
find each other, and a client connects to tcp/127.0.0.1:7447 by default. A client's session
announces a lease of CLIENT_LEASE_MS, so a client that disappears without closing its connection
(a machine gone off the network) is dropped, and its run stopped, within that time; one that
exits or is killed closes its connection and is dropped at once.
"""

from __future__ import annotations

import json
import re
import socket
from pathlib import Path
from typing import NamedTuple

from armctl.errors import InputError, SetupError

LOCALHOST = "127.0.0.1"
DEFAULT_PORT = 7447  # Zenoh's own default port: a router on it serves every client of the machine
DEFAULT_ENDPOINT = f"tcp/{LOCALHOST}:{DEFAULT_PORT}"
CLIENT_LEASE_MS = 1000  # [ms] a client silent this long is gone (Zenoh's default lease: 10 s)
KEEP_ALIVES = 4  # keep-alive messages a lease (Zenoh's default)
CONNECT = "connect/endpoints"
LISTEN = "listen/endpoints"


class Endpoints(NamedTuple):
    """Where a session connects and listens (Zenoh endpoints, e.g. tcp/192.168.1.7:7447), and the
    Zenoh configuration file under them (None: Zenoh's defaults)."""

    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config: str | None = None

    def tried(self) -> str:
        """The endpoints a client tried, for a message."""
        return ", ".join(self.connect) or "no endpoint"


def zenoh_module():
    """The `zenoh` module; SetupError with the install line when eclipse-zenoh (or the CDR codec of
    the joint states, mcap-ros2-support) is missing."""
    from armctl.views.extras import require

    require("armctl serve (with its --remote clients)", "zenoh", "mcap_ros2", extra="remote")
    import zenoh

    return zenoh


def port_free(port: int, host: str = LOCALHOST) -> bool:
    """True if a TCP listener could be bound to `host`:`port` now (as Zenoh binds one: a port whose
    last listener is gone but whose connections linger in TIME_WAIT is free)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError:
            return False
    return True


def free_port(host: str = LOCALHOST) -> int:
    """A TCP port on `host` that no one listens on now (the system's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((host, 0))
        return probe.getsockname()[1]


def serve_endpoints(given: Endpoints, *, default_port: int = DEFAULT_PORT) -> Endpoints:
    """The endpoints of `armctl serve`: those given (--connect, --listen, else the configuration
    file's own); with none, listen on tcp/127.0.0.1:`default_port` if it is free, else connect to
    it and listen on a free local port."""
    given = _with_file_endpoints(given, "router")
    if given.connect or given.listen:
        return given
    default = f"tcp/{LOCALHOST}:{default_port}"
    if port_free(default_port):
        return given._replace(listen=(default,))
    return given._replace(connect=(default,), listen=(f"tcp/{LOCALHOST}:{free_port()}",))


def client_endpoints(given: Endpoints) -> Endpoints:
    """The endpoints of a client: those given (else the configuration file's); with none it
    connects to tcp/127.0.0.1:7447."""
    given = _with_file_endpoints(given, "peer" if given.listen else "client")
    if given.connect or given.listen:
        return given
    return given._replace(connect=(DEFAULT_ENDPOINT,))


def _load(path: str | None):
    zenoh = zenoh_module()
    if path is None:
        return zenoh.Config()
    if not Path(path).is_file():
        raise InputError(f"--zenoh-config {path}: no such file")
    try:
        return zenoh.Config.from_file(path)
    except zenoh.ZError as e:
        raise InputError(f"--zenoh-config {path}: {_first_line(e)}") from None


def _with_file_endpoints(given: Endpoints, mode: str) -> Endpoints:
    """`given` with the configuration file's connect and listen endpoints where no option gives them
    (a file's list for each mode: the one of `mode`)."""
    if given.config is None:
        return given
    config, defaults = _load(given.config), _load(None)
    found = {}
    for field in (CONNECT, LISTEN):
        value = json.loads(config.get_json(field))
        if value == json.loads(defaults.get_json(field)):
            value = []
        found[field] = tuple(value.get(mode, []) if isinstance(value, dict) else value)
    return given._replace(connect=given.connect or found[CONNECT], listen=given.listen or found[LISTEN])


def zenoh_config(mode: str, endpoints: Endpoints, *, lease_ms: int | None = None):
    """The zenoh.Config of a session in `mode` ("router", "peer", "client") at `endpoints`: the
    configuration file's, its endpoints replaced by those given (and set, to none, where the file
    leaves Zenoh's default, which would listen on every interface), multicast scouting off unless
    the file speaks of it; `lease_ms`: the lease this session announces."""
    config, defaults = _load(endpoints.config), _load(None)
    config.insert_json5("mode", json.dumps(mode))
    for field, chosen in ((CONNECT, endpoints.connect), (LISTEN, endpoints.listen)):
        if chosen or config.get_json(field) == defaults.get_json(field):  # Zenoh's defaults: never kept
            config.insert_json5(field, json.dumps(list(chosen)))
    if endpoints.config is None or not _speaks_of_multicast(Path(endpoints.config).read_text(errors="replace")):
        config.insert_json5("scouting/multicast/enabled", "false")
    if lease_ms is not None:
        config.insert_json5("transport/link/tx/lease", str(lease_ms))
        config.insert_json5("transport/link/tx/keep_alive", str(KEEP_ALIVES))
    return config


def _speaks_of_multicast(text: str) -> bool:
    """Whether a JSON5 configuration's text names `multicast` outside its comments (a comment that
    mentions it must not turn on Zenoh's default, multicast scouting)."""
    uncommented = re.sub(r"/\*.*?\*/|//[^\n]*", "", text, flags=re.DOTALL)
    return re.search(r"\bmulticast\b", uncommented) is not None


def open_session(mode: str, endpoints: Endpoints, *, lease_ms: int | None = None):
    """An open zenoh.Session; SetupError naming the endpoints when it cannot connect or listen."""
    zenoh = zenoh_module()
    config = zenoh_config(mode, endpoints, lease_ms=lease_ms)
    try:
        return zenoh.open(config)
    except zenoh.ZError as e:
        what = (f"connect to {endpoints.tried()}" if endpoints.connect else "open a Zenoh session") + \
            (f" and listen on {', '.join(endpoints.listen)}" if endpoints.listen else "")
        raise SetupError(f"cannot {what}: {_first_line(e)}") from None


def client_session(endpoints: Endpoints):
    """A client's session (`client` mode; `peer` when it listens itself) with the short lease."""
    return open_session("peer" if endpoints.listen else "client", endpoints, lease_ms=CLIENT_LEASE_MS)


def _first_line(error: Exception) -> str:
    """Zenoh's message without the Rust source location it ends with."""
    return str(error).split(" at /", 1)[0].strip().rstrip("!.") or type(error).__name__
