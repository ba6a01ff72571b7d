"""The servers of a virtual Dynamixel Protocol 2.0 bus: a pty whose servos are backend joints.

`BusServer(arm)` opens a pty pair and serves the arm's servos (one `VirtualServo` per
joint, ids and models from the arm file) to any client that opens `server.port`, such as
the real dynamixel-sdk. A background thread reads instruction packets (CRC checked; bad
ones ignored, as a servo does), answers with stuffed status packets after each servo's
Return Delay Time, and advances the backend to the wall clock: every `SERVO_PERIOD` each
servo's profile gives its setpoint to `backend.drive` (the servo firmware's path, not bounded by
the joint limits: the simulated joint's range is the hard stop), Torque Enable goes to
`backend.enable/disable`, and `backend.read()` fills the present registers. Overload is raised
after persistent load at the servo's stall torque; the Bus Watchdog stops a servo that hears
nothing for its time. A servo hears a packet only when the client's line speed
(`emulator.line`) is its Baud Rate; the servos start at the arm file's `bus.baudrate`.
Replies due together leave in one write, and a read is answered from present registers at
most `FRESH` old (`_serve`). Faults (`armctl.emulator.faults`) drop or corrupt replies, add
latency, remove servos and raise hardware error bits; `stats()` counts what arrived.

The serving thread needs the interpreter lock for every reply, so a server answers on time
only in a process where no other thread keeps that lock busy: `armctl emulate` runs one in
a process of its own, and `armctl.emulator.VirtualBus` runs one in a child process.
"""

from __future__ import annotations

import logging
import math
import os
import select
import threading
import time
import tty
from collections import Counter
from collections.abc import Mapping

import numpy as np

from armctl.config.arm import ArmSpec
from armctl.errors import HardwareError
from armctl.hardware.backend import Backend
from armctl.dynamixel.baud import baud_rate_value
from armctl.dynamixel.table import model_named
from armctl.dynamixel.registers import HardwareErrorBit
from armctl.dynamixel.codec import BROADCAST_ID, PacketReader
from armctl.dynamixel.units import ticks_to_radians
from armctl.emulator.faults import ErrorInjection, Faults, ServoRemoval
from armctl.emulator.instructions import InstructionHandler
from armctl.emulator.line import line_speed
from armctl.emulator.servo import VirtualServo

log = logging.getLogger(__name__)

POLL = 0.005  # [s] select() timeout: how often the backend is advanced when the bus is idle
# [s] ... when, besides, the arm rests (every joint slower than REST_SPEED, no profile under way):
# a resting simulation catches up on a read in a few steps, and an idle bus costs ~1 % of a core
REST_POLL = 0.05
REST_SPEED = 0.05  # [rad/s] (a limp joint of the simulation creeps at ~0.007 rad/s on its stop)
FRESH = 0.001  # [s] present registers older than this are refreshed before a packet that reads them
LEAD = 0.0004  # [s] how long before a steady client's next read the idle bus advances (< FRESH)
STALE_PARTIAL = 0.05  # [s] a partial packet older than this is dropped, as a servo times out
# |motor torque| at or above this fraction of the stall torque counts as overload: a simulated
# actuator clamps its force at the stall torque, so "above stall" means "saturated" (a joint
# against a hard stop or an obstacle); a free move near the no-load speed reads little torque.
OVERLOAD_LEVEL = 0.999
# [s] how often a servo's profile gives its setpoint to the backend (MuJoCo's default timestep)
SERVO_PERIOD = 0.002
class ReadCadence:
    """When a client polling at a steady rate will read next [s, monotonic]: its last read plus
    the mean of its recent intervals (a control loop reads once a cycle)."""

    SMOOTHING = 0.2  # weight of the newest interval
    PERIODS = (0.002, 0.1)  # [s] intervals outside this range are not a cycle: start over

    def __init__(self):
        self.last = self.period = None
        self.next_read = -math.inf  # unknown

    def read_at(self, t: float) -> None:
        """A packet that reads present registers arrived at `t` (packets of one burst count once)."""
        if self.last is not None and t - self.last < self.PERIODS[0] / 2:
            return
        interval = None if self.last is None else t - self.last
        self.last = t
        if interval is None or not self.PERIODS[0] <= interval <= self.PERIODS[1]:
            self.period, self.next_read = None, -math.inf
            return
        self.period = interval if self.period is None else \
            self.period + self.SMOOTHING * (interval - self.period)
        self.next_read = t + self.period


class BusServer:
    """Protocol 2.0 servos of `arm` on a pseudo-terminal, served from a background thread.

    backend: any `Backend` over the arm's joints (default: the ideal `ProfileBackend`);
    overload_time: [s] the motor's torque at its stall torque (`OVERLOAD_LEVEL`) for this long
    raises the overload bit (torque goes off, as Shutdown's default has that bit); the e-manual
    gives no time, 1 s is a blocked joint's, far longer than any ordinary move pushes; firmware: Firmware
    Version of every servo, or {id: version} (default: the first with Fast Sync Read; older
    servos ignore 0x8A/0x9A as unknown broadcast instructions).
    """

    def __init__(self, arm: ArmSpec, *, backend: Backend | None = None, faults: Faults = Faults(),
                 overload_time: float = 1.0, firmware: int | Mapping[int, int] | None = None):
        if backend is None:
            from armctl.hardware.profile import ProfileBackend
            backend = ProfileBackend(arm)
        if tuple(backend.joint_names) != arm.joint_names:
            raise HardwareError(f"the backend's joints {', '.join(backend.joint_names)} are not the arm's "
                                f"{', '.join(arm.joint_names)} (same names, chain order)")
        self.arm = arm
        self.backend = backend
        self.faults = faults
        self.overload_time = overload_time
        self._rng = np.random.default_rng(faults.seed)
        self.servos: list[VirtualServo] = []
        for joint in arm.joints:  # ArmSpec has checked the models and that ids are unique
            version = firmware.get(joint.servo.id) if isinstance(firmware, Mapping) else firmware
            servo = VirtualServo(model_named(joint.servo.model), joint.servo.id, offset=joint.servo.offset,
                                 direction=joint.servo.direction, firmware=version)
            servo.set("Baud_Rate", baud_rate_value(arm.bus.baudrate))  # as `armctl setup` left it
            servo.torque_changed = self._torque_changed
            self.servos.append(servo)
        self._directions = np.array([s.direction for s in self.servos])
        self._resolution = np.array([s.model.resolution for s in self.servos])
        self._lower = np.array([j.limits[0] for j in arm.joints])
        self._upper = np.array([j.limits[1] for j in arm.joints])
        self._handler = InstructionHandler(self)
        self._removed: set[int] = set()
        self._pending_removals = list(faults.removals)
        self._pending_errors = list(faults.errors)
        self._over_since: dict[int, float] = {}
        self._heard: dict[VirtualServo, float] = {}  # bus time of each servo's last instruction packet
        drive = getattr(backend, "drive", None)  # a backend without one gets commands within the limits
        self._drive = drive or (lambda setpoints: backend.command(np.clip(setpoints, self._lower, self._upper)))
        self._counts: Counter[str] = Counter()
        self._outgoing = bytearray()  # status packets not yet written (`send`, `flush`)
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._master = self._slave = -1
        self.port = ""
        self._t0 = 0.0
        self.failure: Exception | None = None  # what stopped the serve thread, if anything did
        self._still = False  # every joint slower than REST_SPEED at the last refresh

    # --- lifecycle --------------------------------------------------------------------
    def start(self) -> BusServer:
        """Open the pty, connect the backend and start serving; `self.port` is the device path."""
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self.backend.connect()
        self._t0 = time.monotonic() - self.backend.now()
        self._sync_present()
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve, name=f"virtual-bus {self.port}", daemon=True)
        self._thread.start()
        log.info("virtual bus for arm %s on %s (%d servos)", self.arm.name, self.port, len(self.servos))
        return self

    def stop(self) -> None:
        """Stop serving, close the backend and the pty (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = -1
        self.backend.close()

    def __enter__(self) -> BusServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # --- Python API for tests and scripts ---------------------------------------------
    @property
    def serving(self) -> bool:
        """True while the serve thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def now(self) -> float:
        """The bus clock [s]: wall time since start, aligned with the backend clock."""
        return time.monotonic() - self._t0

    def stats(self) -> dict[str, int]:
        """Counts: instructions by name ("SYNC_WRITE", ...), "crc_failures", "dropped", "corrupted"."""
        with self._lock:
            return dict(self._counts)

    def reset_stats(self) -> None:
        with self._lock:
            self._counts.clear()

    def remove_servo(self, servo_id: int, at: float | None = None) -> None:
        """Servo `servo_id` stops answering now, or at bus time `at` [s]."""
        with self._lock:
            self._pending_removals.append(ServoRemoval(servo_id, self.now() if at is None else at))

    def raise_error(self, servo_id: int, bit: int, at: float | None = None) -> None:
        """Raise Hardware Error Status `bit` on a servo now, or at bus time `at` [s]."""
        with self._lock:
            self._pending_errors.append(ErrorInjection(servo_id, bit, self.now() if at is None else at))

    def servo(self, servo_id: int) -> VirtualServo:
        for s in self.servos:
            if s.id == servo_id:
                return s
        raise KeyError(f"no servo {servo_id} on the bus; ids: {[s.id for s in self.servos]}")

    # --- used by the instruction handler ----------------------------------------------
    def answering(self, baudrate: int | None) -> list[VirtualServo]:
        """Servos present on the bus that hear a client at `baudrate` [bit/s] (their Baud Rate), in id order."""
        return sorted((s for s in self.servos if s.id not in self._removed and s.baudrate == baudrate),
                      key=lambda s: s.id)

    def count(self, key: str) -> None:
        with self._lock:
            self._counts[key] += 1

    def goals_changed(self) -> None:
        """Start a profile on every servo with torque on whose Goal Position was written (now), its
        Moving and trajectory registers at once: a read after the write sees the motion begun, as
        from a real servo, whose control cycle passes before the next packet can arrive."""
        t = self.now()
        for servo in self.servos:
            if servo.goal_written and servo.torque_on:
                servo.start_profile(t)
                servo.refresh_motion(t)

    def heard(self, servo_id: int, servos: list[VirtualServo]) -> None:
        """An instruction packet for `servo_id` (or broadcast) arrived: those of `servos` (the ones
        that hear its baud rate) restart their Bus Watchdogs."""
        t = self.now()
        for servo in servos:
            if servo_id in (BROADCAST_ID, servo.id):
                self._heard[servo] = t

    def send(self, delay: float, packet: bytes) -> None:
        """Send one status packet `delay` [s] (plus the latency fault) after the previous one; may drop or
        corrupt it. Packets due together leave in one write (`flush`): each write wakes the client."""
        if self._rng.random() < self.faults.drop:
            self.count("dropped")
            return
        if self._rng.random() < self.faults.corrupt:
            data = bytearray(packet)
            data[int(self._rng.integers(len(data)))] ^= 1 << int(self._rng.integers(8))
            packet = bytes(data)
            self.count("corrupted")
        wait = delay + self.faults.latency
        if wait > 0:
            self.flush()
            time.sleep(wait)  # overshoots by ~0.1 ms, but frees the CPU and the GIL for the client
        self._outgoing += packet

    def flush(self) -> None:
        """Write the status packets sent since the last flush, in one piece."""
        data = memoryview(self._outgoing)
        while data:
            data = data[os.write(self._master, data):]
        data.release()
        self._outgoing.clear()

    # --- serve loop -------------------------------------------------------------------
    def _serve(self) -> None:
        """Read packets and answer them.

        A packet that reads present registers gets them fresh (advanced within `FRESH`); other
        packets wait for the backend only when it is `POLL` behind (for faults due and watchdogs;
        a goal's profile starts at the bus time it arrives). An idle bus advances every `POLL`
        (`REST_POLL` while the arm rests), and `LEAD` before a steady client's next read is due,
        so that read usually finds the registers fresh and is answered at once.
        """
        reader = PacketReader()
        last_byte = last_advance = time.monotonic()
        cadence = ReadCadence()
        try:
            while not self._stop.is_set():
                timeout = REST_POLL if self._resting() else POLL
                if cadence.next_read - LEAD > last_advance:  # not advanced since the lead-in began
                    timeout = min(POLL, max(0.0, cadence.next_read - LEAD - time.monotonic()))
                ready, _, _ = select.select([self._master], [], [], timeout)
                if not ready:
                    self._advance()
                    last_advance = time.monotonic()
                    if reader.pending and last_advance - last_byte > STALE_PARTIAL:
                        reader.clear()
                    continue
                try:
                    data = os.read(self._master, 4096)
                except OSError:  # no client has the slave open: EIO on Linux
                    time.sleep(POLL)
                    continue
                last_byte = time.monotonic()
                baudrate = line_speed(self._master)  # the client's, as it sent these bytes
                reader.feed(data)
                for packet in reader:
                    reads = self._handler.needs_present(packet)
                    if reads:
                        cadence.read_at(last_byte)
                    if time.monotonic() - last_advance > (FRESH if reads else POLL):  # faults due, watchdogs
                        self._advance()
                        last_advance = time.monotonic()
                    self._handler.handle(packet, baudrate)
                    self.flush()
                if reader.crc_failures:
                    with self._lock:
                        self._counts["crc_failures"] += reader.crc_failures
                    reader.crc_failures = 0
        except Exception as e:  # the thread must not die silently: the client would only see timeouts
            log.exception("virtual bus %s stopped on an error", self.port)
            self.failure = e

    def _advance(self) -> None:
        """Bring the backend to the wall clock, apply due faults, refresh present registers."""
        t = self.now()
        self._run_profiles(t)
        with self._lock:
            due = [r for r in self._pending_removals if r.at <= t]
            self._pending_removals = [r for r in self._pending_removals if r.at > t]
            raised = [e for e in self._pending_errors if e.at <= t]
            self._pending_errors = [e for e in self._pending_errors if e.at > t]
        for removal in due:
            self._removed.add(removal.servo_id)
            log.info("servo %d removed from the bus at %.3f s", removal.servo_id, t)
        for injection in raised:
            self.servo(injection.servo_id).raise_hardware_error(injection.bit)
        for servo in self.servos:
            if servo.watchdog_due(t - self._heard.setdefault(servo, t)):
                servo.expire_watchdog(t)
        self._sync_present()

    def _setpoints(self, t: float) -> np.ndarray:
        """(n,) the servos' setpoints at bus time `t` [s] as joint angles [rad]."""
        ticks = np.array([servo.setpoint(t) for servo in self.servos])
        offsets = np.array([servo.offset for servo in self.servos])  # Clear shifts them by whole turns
        return ticks_to_radians(ticks, offset=offsets, direction=self._directions,
                                resolution=self._resolution)

    def _run_profiles(self, t: float) -> None:
        """Step the backend to bus time `t` [s], giving it the servos' setpoints every SERVO_PERIOD
        while a profile is under way (one step to `t` when every setpoint rests).

        A backend may stop a hair short of `t` (a clock within its step tolerance counts as
        there): the loop ends when a step makes no progress, or it would spin forever."""
        start = self.backend.now()
        while start < t:
            moving = any(servo.torque_on and servo.profile.ongoing(start) for servo in self.servos)
            step = min(start + SERVO_PERIOD, t) if moving else t
            self._drive(self._setpoints(step))
            self.backend.wait_until(step)
            reached = self.backend.now()
            if reached <= start:  # `t` is within the backend's step tolerance (MuJoCo: 1e-6 timestep)
                break
            start = reached

    def _resting(self) -> bool:
        """Whether the arm rests: every joint slower than REST_SPEED and no profile under way."""
        t = self.backend.now()
        return self._still and not any(servo.torque_on and servo.profile.ongoing(t) for servo in self.servos)

    def _sync_present(self) -> None:
        state = self.backend.read()
        self._still = bool(np.all(np.abs(state.velocity) < REST_SPEED))
        for i, servo in enumerate(self.servos):
            effort = float(state.effort[i])
            servo.set_present(float(state.position[i]), float(state.velocity[i]), effort, state.time)
            self._check_overload(servo, effort, state.time)

    def _check_overload(self, servo: VirtualServo, effort: float, t: float) -> None:
        """Overload after the motor's torque stayed at its stall torque for `overload_time`."""
        if not (servo.torque_on and np.isfinite(effort) and abs(effort) >= OVERLOAD_LEVEL * servo.model.stall_torque):
            self._over_since.pop(servo.id, None)
            return
        since = self._over_since.setdefault(servo.id, t)
        overloaded = servo.get("Hardware_Error_Status") >> HardwareErrorBit.OVERLOAD & 1
        if t - since >= self.overload_time and not overloaded:
            servo.raise_hardware_error(HardwareErrorBit.OVERLOAD)

    def _torque_changed(self, servo: VirtualServo, on: bool) -> None:
        joint = self.arm.joints[self.servos.index(servo)].name
        t = self.now()
        self._run_profiles(t)  # the change happens now, not at the last poll
        if on:
            self.backend.enable([joint])
            self._sync_present()
            servo.set("Goal_Position", servo.get("Present_Position"))
            servo.hold(t)
            self._drive(self._setpoints(t))
        else:
            self.backend.disable([joint])
