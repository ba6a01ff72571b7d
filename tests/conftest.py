"""Shared test helpers: the one place where quaternion order changes for scipy, and the
hypothesis profile.

armctl stores quaternions (w, x, y, z); scipy's Rotation uses (x, y, z, w) unless told
``scalar_first=True``. Every test that compares with scipy converts here, with `to_scipy` /
`from_scipy`, and nowhere else.

Hypothesis runs derandomized by default (profile "ci": reproducible, no deadline, since the
machine is shared); ``HYPOTHESIS_PROFILE=dev`` draws fresh random examples and
``HYPOTHESIS_PROFILE=thorough`` draws 3000 of them per property.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings
from scipy.spatial.transform import Rotation

from armctl.config.arm import ArmSpec, JointSpec, ServoSpec

settings.register_profile("ci", derandomize=True, deadline=None)
settings.register_profile("dev", deadline=None)
settings.register_profile("thorough", deadline=None, max_examples=3000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

def to_scipy(q) -> Rotation:
    """scipy Rotation (one or a stack) of armctl quaternions q (..., 4) in (w, x, y, z) order."""
    return Rotation.from_quat(np.asarray(q, dtype=float), scalar_first=True)


def from_scipy(rotation: Rotation) -> np.ndarray:
    """armctl quaternions (..., 4), (w, x, y, z), of a scipy Rotation."""
    return rotation.as_quat(scalar_first=True)


def same_rotation_error(p, q) -> np.ndarray:
    """Largest component difference between quaternions p and q up to sign (q and -q are one rotation)."""
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    return np.minimum(np.abs(p - q).max(axis=-1), np.abs(p + q).max(axis=-1))


def random_unit_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    """n unit quaternions (n, 4) uniform on S³ (normalised Gaussians), from an injected generator."""
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def armctl_here(*args: str, cwd=None, stdin: str = "") -> subprocess.CompletedProcess:
    """`armctl ARGS` run in this process (`armctl.cli.main`): its exit code, stdout and stderr, as
    a subprocess would give them; `stdin` is what the user types (none: the input has ended).

    For the many tests of messages and exit codes: a new interpreter costs 2-4 s of imports and
    numba start-up each, this ~0. The tests that need a process of its own (signals, the console
    script, environment variables read at import) keep running `python -m armctl`. The "armctl"
    logger, which the CLI points at its stderr, is put back afterwards.
    """
    from armctl.cli import main

    out, err, typed = io.StringIO(), io.StringIO(), io.StringIO(stdin)
    logger = logging.getLogger("armctl")
    saved = logger.handlers[:], logger.level, logger.propagate
    folder = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), _stdin(typed):
            try:
                code = main(list(args))
            except SystemExit as exit_:  # argparse's usage errors and --help
                code = exit_.code if isinstance(exit_.code, int) else 2
    finally:
        os.chdir(folder)
        logger.handlers[:], logger.level, logger.propagate = saved
    return subprocess.CompletedProcess(["armctl", *args], code, out.getvalue(), err.getvalue())


@contextlib.contextmanager
def _stdin(stream):
    saved, sys.stdin = sys.stdin, stream
    try:
        yield
    finally:
        sys.stdin = saved


@pytest.fixture
def patient_sdk(monkeypatch):
    """dynamixel-sdk with a reply timeout of 2 x 100 ms + 2 ms instead of 34 ms.

    The virtual bus runs in a thread or process on the same 2 cores as the test; under load it
    can answer later than the SDK's default timeout, which would fail a test at random.
    LATENCY_TIMER is the knob the SDK documents for slow adapters.
    """
    import dynamixel_sdk.port_handler

    monkeypatch.setattr(dynamixel_sdk.port_handler, "LATENCY_TIMER", 100)



@pytest.fixture
def sdk(patient_sdk):
    """(port handler, packet handler) factory for a running virtual bus; the ports close after the test."""
    from dynamixel_sdk import PacketHandler, PortHandler

    opened = []

    def connect(bus):
        port = PortHandler(bus.port)
        assert port.openPort()
        opened.append(port)
        return port, PacketHandler(2.0)

    yield connect
    for port in opened:
        port.closePort()


def mixed_arm() -> ArmSpec:
    """Three joints on three models (XM430, XL430 reporting load, XL330), one mirrored with an offset:
    the virtual bus's and the ideal servos' test arm."""
    models = ["XM430-W350", "XL430-W250", "XL330-M288"]
    joints = [JointSpec(f"j{i}", "shoulder", [0, 0, 1], [0, 0, 0.05], (-2.5, 2.5), 3.0,
                        ServoSpec(i + 1, m, offset=0.2 if i == 1 else 0.0, direction=-1 if i == 1 else 1),
                        max_acceleration=30.0)
              for i, m in enumerate(models)]
    return ArmSpec("mixed", tuple(joints), [0, 0, 0.1])


VIEWS_MOTION = """arm: armctl-4
units: deg
waypoints:
  - name: home
    time: 0
    shoulder: {euler: [0, 0, 0], seq: ZYX}
    elbow: {angle: 0}
  - name: raised
    time: 0.8
    shoulder: {euler: [30, -25, 0], seq: ZYX}
    elbow: {angle: -20}
"""


@pytest.fixture(scope="module")
def short_file(tmp_path_factory):
    """The short motion every views test records (0.8 s, two waypoints of armctl-4), in a fresh
    folder of the module's: its path."""
    path = tmp_path_factory.mktemp("views") / "short.yaml"
    path.write_text(VIEWS_MOTION)
    return path


REPO = Path(__file__).resolve().parents[1]
ZERO_CONFIG_LOCK = Path("/tmp/armctl-test-port-7447.lock")  # the tests of `serve` on port 7447 take it in turn


class Served:
    """`armctl serve OPTIONS` as a process (tests/remote), returned once it says it serves: its
    NAME, its first line; `end(signal)` stops it, giving (exit code, stdout, stderr)."""

    def __init__(self, *options: str, cwd=None):
        self.name = options[options.index("--name") + 1]
        self.process = subprocess.Popen([sys.executable, "-m", "armctl", "serve", *options], stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True, cwd=cwd or REPO, stdin=subprocess.DEVNULL)
        self.first = self.process.stdout.readline()
        assert self.first.startswith("serving "), (self.first, self.process.stderr.read())

    def end(self, sig=signal.SIGTERM) -> tuple[int, str, str]:
        self.process.send_signal(sig)
        out, err = self.process.communicate(timeout=60)
        return self.process.returncode, self.first + out, err
