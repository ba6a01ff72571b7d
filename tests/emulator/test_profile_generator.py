"""The profile generator against the e-manual's closed forms ("What is the Profile")."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armctl.emulator.profile import ProfileKind, at_rest, plan, time_based, velocity_based

TICKS_PER_S_PER_PV = 0.229 / 60 * 4096  # Profile Velocity LSB [ticks/s]
TICKS_PER_S2_PER_PA = 214.577 / 3600 * 4096  # Profile Acceleration LSB [ticks/s^2]


def samples(profile, t0, t1, dt=1e-3):
    times = np.arange(t0, t1, dt)
    states = np.array([profile.state(t) for t in times])
    return times, states[:, 0], states[:, 1]


def test_trapezoid_of_the_issue_arrives_when_the_manual_says():
    """PV 50, PA 20, 1000 ticks: t1 = 64 PV / PA = 160 ms, t3 = t1 + 64 * 1000 / PV = 1440 ms."""
    profile = velocity_based(2.0, 1000.0, 0.0, 2000.0, 50, 20)
    assert profile.kind == ProfileKind.TRAPEZOIDAL
    assert profile.end - 2.0 == pytest.approx(1.440, abs=1e-3)
    t1 = 64 * 50 / 20 * 1e-3
    assert profile.state(2.0 + t1)[1] == pytest.approx(50 * TICKS_PER_S_PER_PV, rel=2e-3)  # top speed at t1
    assert profile.state(2.0 + t1 / 2)[1] == pytest.approx(50 * TICKS_PER_S_PER_PV / 2, rel=2e-3)
    assert profile.state(2.0 + 0.7)[1] == pytest.approx(50 * TICKS_PER_S_PER_PV)  # cruising
    assert profile.state(profile.end) == (2000.0, 0.0) and profile.state(9.0) == (2000.0, 0.0)
    assert profile.state(1.0) == (1000.0, 0.0)  # before it starts: where it starts
    assert profile.ongoing(profile.end - 1e-6) and not profile.ongoing(profile.end)


def test_short_move_is_a_triangle():
    """Top speed not reached: t = 2 sqrt(d / a), peak sqrt(d a) at half time."""
    d, pa = 100.0, 20
    a = pa * TICKS_PER_S2_PER_PA
    profile = velocity_based(0.0, 0.0, 0.0, -d, 200, pa)
    assert profile.kind == ProfileKind.TRIANGULAR
    assert profile.end == pytest.approx(2 * math.sqrt(d / a), rel=1e-9)
    assert profile.state(profile.end / 2) == pytest.approx((-d / 2, -math.sqrt(d * a)), rel=1e-9)


def test_no_acceleration_limit_is_rectangular_and_no_velocity_limit_a_step():
    profile = velocity_based(0.0, 0.0, 0.0, 500.0, 100, 0)
    assert profile.kind == ProfileKind.RECTANGULAR
    assert profile.end == pytest.approx(500 / (100 * TICKS_PER_S_PER_PV), rel=1e-9)
    assert profile.state(0.0)[1] == pytest.approx(100 * TICKS_PER_S_PER_PV)
    step = velocity_based(0.0, 0.0, 0.0, 500.0, 0, 20)
    assert step.kind == ProfileKind.STEP and step.end == 0.0 and step.state(0.0) == (500.0, 0.0)


@pytest.mark.parametrize("acceleration_ms, kind", [(300, ProfileKind.TRAPEZOIDAL), (700, ProfileKind.TRIANGULAR),
                                                   (0, ProfileKind.RECTANGULAR)])
def test_time_based_profile_takes_the_total_time(acceleration_ms, kind):
    """Drive Mode bit 2: PV = total time, PA = acceleration time (at most half of it), both in ms."""
    profile = plan(1.0, 0.0, 0.0, 800.0, drive_mode=0b101, profile_velocity=1000,
                   profile_acceleration=acceleration_ms)
    ramp = min(acceleration_ms, 500) * 1e-3
    assert profile.kind == kind and profile.end == pytest.approx(2.0)
    assert profile.state(1.5)[1] == pytest.approx(800.0 / (1.0 - ramp))  # cruise (or peak) speed
    assert profile.state(2.0) == (800.0, 0.0)
    assert time_based(0.0, 5.0, 0.0, 800.0, 0, 0).state(0.0) == (800.0, 0.0)  # PV 0: a step


@settings(max_examples=60, deadline=None)
@given(st.floats(-3000, 3000), st.floats(-3000, 3000), st.floats(0.01, 1.0), st.integers(1, 300),
       st.integers(1, 200))
def test_replanning_is_smooth_and_within_the_limits(first, second, switch, pv, pa):
    """A goal changed mid-move: the setpoint and its speed are continuous, |v| <= PV, |a| <= PA."""
    vmax, amax = pv * TICKS_PER_S_PER_PV, pa * TICKS_PER_S2_PER_PA
    one = velocity_based(0.0, 0.0, 0.0, first, pv, pa)
    position, velocity = one.state(switch)
    two = velocity_based(switch, position, velocity, second, pv, pa)
    assert two.state(switch) == pytest.approx((position, velocity), abs=1e-6)
    _, p, v = samples(two, switch, two.end + 0.01)
    assert np.abs(v).max() <= vmax * (1 + 1e-9)
    assert np.abs(np.diff(v)).max() <= amax * 1e-3 * (1 + 1e-6) + 1e-9
    assert np.abs(np.diff(p)).max() <= vmax * 1e-3 * (1 + 1e-9) + 1e-9
    assert two.state(two.end) == (second, 0.0)


def test_goals_streamed_every_cycle_give_one_smooth_motion():
    """Goals 10 ms apart along a ramp (as armctl's driver sends them): the setpoint never stops midway."""
    period, speed = 0.01, 600.0  # [s], [ticks/s] the goal's own speed, below PV's
    profile = at_rest(0.0, 0.0)
    speeds = []
    for k in range(100):
        t = k * period
        position, velocity = profile.state(t)
        profile = velocity_based(t, position, velocity, speed * (t + period), 60, 40)
        speeds += [profile.state(t + f * period)[1] for f in (0.25, 0.5, 0.75)]
    cruise = speeds[len(speeds) // 2:]
    assert min(speeds[3:]) > 0 and min(cruise) > 0.8 * speed
