"""How the emulated servos move, read through the real dynamixel-sdk.

Times are the bus's own: Realtime Tick (120) is read in the same packet as Moving, Moving Status,
the present values and the trajectories, and the profile's start is the bus time the servo
planned it at (`servo(id).profile`). How often the test manages to read only sets how many
samples there are, never whether it passes.
"""

import math
import struct
import time

import pytest
from dynamixel_sdk import COMM_SUCCESS

from conftest import mixed_arm

from armctl.config import find_arm, load_arm
from armctl.dynamixel.table import MODELS_BY_NAME
from armctl.dynamixel.units import radians_to_ticks
from armctl.emulator import VirtualBus
from armctl.hardware.profile import ProfileBackend

(DRIVE_MODE, MIN_LIMIT, MAX_LIMIT, TORQUE, WATCHDOG, HW_ERROR, ACCELERATION, VELOCITY, GOAL, TICK,
 TRAJECTORY) = 10, 52, 48, 64, 98, 70, 108, 112, 116, 120, 140
DATA_RANGE, DATA_LIMIT = 4, 6
PERIOD = 0.01  # [s] armctl's control period at 100 Hz
PV_UNIT, PA_UNIT = 0.229 / 60 * 4096, 214.577 / 3600 * 4096  # [ticks/s], [ticks/s^2] per LSB
XM = MODELS_BY_NAME["XM430-W350"]


class Sample:
    """Registers 120..143 of one read: one instant of the servo."""

    def __init__(self, data: bytes, error: int):
        self.alert = bool(error & 0x80)  # Hardware Error Status is not 0
        (self.tick, self.moving, self.status, _pwm, self.current, self.velocity, self.position,
         self.velocity_trajectory, self.position_trajectory) = struct.unpack("<HBBhhiiii", data)
        self.t = self.tick / 1000  # [s] bus time (no wrap within a test: 32.767 s)


def sample(port, ph, servo_id) -> Sample:
    data, result, error = ph.readTxRx(port, servo_id, TICK, 24)
    assert result == COMM_SUCCESS and error & 0x7F == 0
    return Sample(bytes(data), error)


def write(port, ph, servo_id, address, value, size=4):
    writer = {1: ph.write1ByteTxRx, 2: ph.write2ByteTxRx, 4: ph.write4ByteTxRx}[size]
    return writer(port, servo_id, address, value & (1 << 8 * size) - 1)


def ok(result):
    assert result == (COMM_SUCCESS, 0)


def move(port, ph, distance, *, velocity, acceleration) -> int:
    """Servo 1: profile registers, torque on, Goal Position `distance` [ticks] away; the start [ticks]."""
    ok(write(port, ph, 1, VELOCITY, velocity))
    ok(write(port, ph, 1, ACCELERATION, acceleration))
    ok(write(port, ph, 1, TORQUE, 1, 1))
    start = sample(port, ph, 1).position
    ok(write(port, ph, 1, GOAL, start + distance))
    return start


def follow(port, ph, servo_id, until, timeout=10.0) -> list[Sample]:
    """Samples until `until(sample)` holds (or `timeout` [s] of wall time passes: then it fails)."""
    samples, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        samples.append(sample(port, ph, servo_id))
        if until(samples[-1]):
            return samples
    pytest.fail(f"servo {servo_id} never got there; last sample at {samples[-1].t} s")


def test_trapezoid_arrives_when_the_emanual_says(sdk):
    """PV 50, PA 20, 1000 ticks: Moving goes 0 at t1 + 64 * 1000 / PV = 160 + 1280 ms, within a period."""
    with VirtualBus(mixed_arm()) as bus:
        port, ph = sdk(bus)
        start = move(port, ph, 1000, velocity=50, acceleration=20)
        planned = bus.servo(1).profile
        t0 = planned.pieces[0].start
        samples = follow(port, ph, 1, lambda s: not s.moving)
        arrival = t0 + (64 * 50 / 20 + 64 * 1000 / 50) / 1000
        assert planned.end == pytest.approx(arrival, abs=PERIOD)
        assert samples[-1].t == pytest.approx(arrival, abs=PERIOD) or samples[-1].t > arrival  # read after it
        assert all(s.moving and s.status & 0x02 for s in samples if s.t < arrival - PERIOD)
        assert samples[-1].status == 0x31 and samples[-1].position == start + 1000  # trapezoid, in position
        for s in samples:  # the trajectory is the closed form at the bus's tick (1 ms resolution)
            expected, speed = planned.state(s.t)
            assert abs(s.position_trajectory - expected) <= abs(speed) * 1e-3 + 1
            assert abs(s.position - s.position_trajectory) <= XM.max_velocity * 652 * 1e-3 + 1  # ideal: on it
            assert s.velocity_trajectory <= 50 and s.velocity <= 51
        assert max(s.velocity for s in samples) >= 49


@pytest.mark.parametrize("velocity, acceleration, distance, kind", [
    (0, 0, 300, 0b00), (40, 0, 300, 0b01), (300, 10, 300, 0b10), (40, 100, 300, 0b11)])
def test_profile_kind_in_moving_status(sdk, velocity, acceleration, distance, kind):
    """Bits 4-5: step (PV 0), rectangular (PA 0), triangular (PV not reached), trapezoidal."""
    with VirtualBus(mixed_arm()) as bus:
        port, ph = sdk(bus)
        move(port, ph, -distance, velocity=velocity, acceleration=acceleration)
        samples = follow(port, ph, 1, lambda s: not s.moving)
        assert {s.status >> 4 for s in samples} == {kind}
        top = max(abs(s.velocity_trajectory) for s in samples)
        if kind == 0b10:
            assert top < velocity and top == pytest.approx(math.sqrt(distance * 10 * PA_UNIT) / PV_UNIT, abs=2)
        elif kind:
            assert top == velocity


def test_time_based_profile_takes_profile_velocity_milliseconds(sdk):
    """Drive Mode bit 2: 112 is the total time, 108 the acceleration time [ms]."""
    with VirtualBus(mixed_arm()) as bus:
        port, ph = sdk(bus)
        ok(write(port, ph, 1, DRIVE_MODE, 0b100, 1))
        move(port, ph, 500, velocity=600, acceleration=150)  # [ms] in a time-based profile
        t0 = bus.servo(1).profile.pieces[0].start
        samples = follow(port, ph, 1, lambda s: not s.moving)
        assert all(s.moving for s in samples if s.t < t0 + 0.6 - PERIOD)
        assert samples[-1].t >= t0 + 0.6 - PERIOD
        cruise = 500 / (0.6 - 0.15) / PV_UNIT  # [LSB]
        assert max(s.velocity_trajectory for s in samples) == pytest.approx(cruise, abs=1)


def test_a_read_just_after_a_goal_sees_the_motion_begun(sdk):
    """Moving and the profile bit are set with the write, not at the next update of the present
    registers (which may come up to a millisecond later)."""
    with VirtualBus(mixed_arm()) as bus:
        port, ph = sdk(bus)
        for _ in range(20):
            move(port, ph, 400, velocity=50, acceleration=20)
            servo = bus.servo(1)  # the registers as the write's status packet left them
            assert servo.get("Moving") == 1 and servo.get("Moving_Status") & 0x02
            first = sample(port, ph, 1)
            assert first.moving and first.status & 0x02, (first.moving, first.status)
            ok(write(port, ph, 1, TORQUE, 0, 1))  # stopped where it got to, for the next round


def test_goals_streamed_every_cycle_move_without_stopping(sdk):
    """Each new goal is planned from the setpoint's speed: the speed never drops on the way."""
    with VirtualBus(mixed_arm()) as bus:
        port, ph = sdk(bus)
        # 20 x 0.229 rpm = 313 ticks/s, full speed after t1 = 64 ms (the ratio of the two sets t1)
        ok(write(port, ph, 1, VELOCITY, 20))
        ok(write(port, ph, 1, ACCELERATION, 20))
        ok(write(port, ph, 1, TORQUE, 1, 1))
        speeds, replanned = [], []
        for _ in range(2000):  # a bound on cycles, not a timing assertion: until 5 samples at full speed
            # each goal leads the setpoint by 300 ticks: beyond its braking distance (10) and 0.9 s of motion
            ok(write(port, ph, 1, GOAL, sample(port, ph, 1).position_trajectory + 300))
            replanned.append(bus.servo(1).profile.pieces[0].velocity)
            speeds.append(sample(port, ph, 1).velocity_trajectory)
            if speeds.count(20) == 5:
                break
        assert speeds.count(20) == 5, speeds  # full speed reached
        assert all(later >= earlier for earlier, later in zip(speeds, speeds[1:])), speeds  # never slower
        assert min(replanned[speeds.index(20) + 1:]) == pytest.approx(20 * PV_UNIT)  # from full speed, not rest


def test_current_is_small_on_a_free_move_and_stall_against_an_obstacle(sdk):
    """MuJoCo: at full speed the motor's torque nearly cancels its back-EMF; blocked, it reads stall."""
    from armctl.hardware.mujoco.backend import MujocoBackend

    arm = load_arm(find_arm("armctl-4"))
    stall = XM.stall_current / XM.current_unit  # [LSB] 855
    with VirtualBus(arm, backend=MujocoBackend(arm), overload_time=0.3) as bus:
        port, ph = sdk(bus)
        ok(write(port, ph, 1, TORQUE, 1, 1))  # shoulder yaw: no gravity load; factory profile: full speed
        ok(write(port, ph, 1, GOAL, radians_to_ticks(2.4)))
        samples = follow(port, ph, 1, lambda s: not s.moving)
        no_load = XM.max_velocity / XM.velocity_unit  # [LSB]
        top = max(samples, key=lambda s: s.velocity)
        assert top.velocity > 0.9 * no_load  # saturated: on the datasheet's line tau_s (1 - w / w0)
        assert abs(top.current - stall * (1 - top.velocity / no_load)) <= 0.02 * stall and top.current < 0.1 * stall
        assert ph.read1ByteTxRx(port, 1, HW_ERROR) == (0, COMM_SUCCESS, 0)  # 0.5 s at full speed: no overload
        bus.backend.block_joint("shoulder_yaw", 2.3, 2.5)  # an obstacle: the way back is blocked
        ok(write(port, ph, 1, GOAL, radians_to_ticks(0.0)))
        start = bus.now()
        settled = start + 0.2  # the setpoint stepped (factory profile); the joint met the stop at once
        blocked = follow(port, ph, 1, lambda s: s.t > settled)[-1]
        assert blocked.moving and blocked.velocity == 0 and abs(blocked.current + stall) <= 2  # pushing at stall
        overloaded = follow(port, ph, 1, lambda s: s.alert, timeout=5.0)
        assert overloaded[-1].t - start >= 0.3  # after persistent load only
        assert ph.read1ByteTxRx(port, 1, HW_ERROR)[0] == 0x20 and ph.read1ByteTxRx(port, 1, TORQUE)[0] == 0


def test_goal_beyond_the_hard_stop_pushes_and_overloads(sdk):
    """No clipping: the joint (range +-2.5 rad) stops at its hard stop, keeps Moving, reads stall, overloads."""
    arm = mixed_arm()
    with VirtualBus(arm, overload_time=0.3) as bus:
        port, ph = sdk(bus)
        assert ph.read4ByteTxRx(port, 1, MIN_LIMIT)[0] == 0 and ph.read4ByteTxRx(port, 1, MAX_LIMIT)[0] == 4095
        ok(write(port, ph, 1, TORQUE, 1, 1))
        stop = radians_to_ticks(2.5)
        ok(write(port, ph, 1, GOAL, 4000))
        reached = follow(port, ph, 1, lambda s: s.position == stop)[-1]
        last = follow(port, ph, 1, lambda s: s.t > reached.t + 0.02)[-1]
        assert last.position == stop and last.position_trajectory == 4000 and last.moving == 1
        assert last.status & 0x01 == 0 and last.status & 0x08  # not in position, not following
        assert last.current == round(XM.stall_current / XM.current_unit)
        overloaded = follow(port, ph, 1, lambda s: s.alert, timeout=5.0)
        assert overloaded[-1].t - reached.t >= 0.3 - 0.01  # after 0.3 s pushing (it met the stop by reached.t)
        assert ph.read1ByteTxRx(port, 1, HW_ERROR)[0] == 0x20 and ph.read1ByteTxRx(port, 1, TORQUE)[0] == 0


def test_goal_outside_the_written_limits_is_a_data_limit_error(sdk):
    with VirtualBus(mixed_arm()) as bus:
        port, ph = sdk(bus)
        ok(write(port, ph, 1, MAX_LIMIT, 3000))
        ok(write(port, ph, 1, TORQUE, 1, 1))
        before = bus.servo(1).profile
        assert write(port, ph, 1, GOAL, 3001) == (COMM_SUCCESS, DATA_LIMIT)
        assert bus.servo(1).profile == before and ph.read4ByteTxRx(port, 1, MAX_LIMIT)[0] == 3000


def test_bus_watchdog_stops_the_servo_and_locks_the_goals(sdk):
    """98 x 20 ms without an instruction, torque on: stop with a zero profile, 98 reads -1, Goal writes
    answer Data Range until 98 is written 0. With torque off the watchdog does not run."""
    with VirtualBus(mixed_arm()) as bus:
        port, ph = sdk(bus)
        ok(write(port, ph, 1, WATCHDOG, 5, 1))  # 100 ms
        time.sleep(0.3)  # silence, torque off
        assert ph.read1ByteTxRx(port, 1, WATCHDOG)[0] == 5
        move(port, ph, 2000, velocity=20, acceleration=5)  # a slow move of > 6 s
        time.sleep(0.3)  # silence longer than 100 ms: the servo stops
        assert ph.read1ByteTxRx(port, 1, WATCHDOG)[0] == 0xFF
        profile = bus.servo(1).profile
        assert profile.end < profile.pieces[0].start + 1e-9 and profile.kind == 0  # stopped: a step
        s = sample(port, ph, 1)
        assert s.velocity == 0 and s.position_trajectory == s.position and s.status & 0x01
        assert ph.read4ByteTxRx(port, 1, VELOCITY)[0] == 0 and ph.read4ByteTxRx(port, 1, ACCELERATION)[0] == 0
        assert ph.read1ByteTxRx(port, 1, TORQUE)[0] == 1
        assert write(port, ph, 1, GOAL, s.position + 100) == (COMM_SUCCESS, DATA_RANGE)
        ok(write(port, ph, 1, WATCHDOG, 0, 1))
        ok(write(port, ph, 1, GOAL, s.position + 100))
        follow(port, ph, 1, lambda x: x.position == s.position + 100)


def test_torque_on_by_goal_update(sdk):
    """Drive Mode bit 3: a Goal Position written with torque off turns the torque on and is followed."""
    with VirtualBus(mixed_arm()) as bus:
        port, ph = sdk(bus)
        start = sample(port, ph, 1).position
        ok(write(port, ph, 1, GOAL, start + 100))  # bit 3 clear: stored, nothing moves
        assert ph.read1ByteTxRx(port, 1, TORQUE)[0] == 0 and sample(port, ph, 1).position == start
        ok(write(port, ph, 1, DRIVE_MODE, 0b1000, 1))
        ok(write(port, ph, 1, GOAL, start + 200))
        assert ph.read1ByteTxRx(port, 1, TORQUE)[0] == 1
        assert follow(port, ph, 1, lambda s: not s.moving)[-1].position == start + 200


def test_models_without_current_sensing_report_present_load(sdk):
    """XL430-W250 (servo 2, mirrored): 126 is Present Load, 0.1 % of the 1.4 N m stall torque, in the servo's sense."""
    arm = mixed_arm()
    with VirtualBus(arm, backend=ProfileBackend(arm, load=[0.0, 0.7, 0.0])) as bus:
        port, ph = sdk(bus)
        ok(write(port, ph, 2, TORQUE, 1, 1))
        load = ph.read2ByteTxRx(port, 2, 126)[0]
        assert load - (1 << 16) == round(-0.7 / 1.4 / 0.001)  # -500: half the maximum, mirrored
