"""MuJoCo model generation and MujocoBackend, against closed forms and MuJoCo's own quantities."""

from __future__ import annotations

import math
import os
import shutil
import struct
import subprocess
import sys
import textwrap
import time
import zlib
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from armctl.config.arm import ArmSpec, JointSpec, ServoSpec
from armctl.errors import HardwareError, InputError, JointLimitError, ShapeError
from armctl.hardware.backend import Backend
from armctl.dynamixel.table import MODELS_BY_NAME
from armctl.hardware.mujoco.backend import MujocoBackend
from armctl.scene.model import (DEFAULT_TIMESTEP, TOOL_SITE, build_model, link_name,
                                          mujoco_fk)
from armctl.scene.actuators import servo_dynamics

REPO = Path(__file__).resolve().parents[2]
PRESETS = ("armctl-4", "armctl-6", "openmanipulator-x")


def _joint(name, group, axis, origin, limits, servo_id, model="XM430-W350"):
    return JointSpec(name=name, group=group, axis=np.array(axis, float), origin=np.array(origin, float),
                     limits=limits, max_velocity=3.0, servo=ServoSpec(id=servo_id, model=model))


def four_joint_arm() -> ArmSpec:
    """Waist yaw, shoulder pitch, elbow pitch, wrist pitch; links along z then x."""
    return ArmSpec(name="test-4", joints=(
        _joint("waist", "shoulder", [0, 0, 1], [0, 0, 0.05], (-2.5, 2.5), 1),
        _joint("shoulder", "shoulder", [0, 1, 0], [0, 0, 0.04], (-1.8, 1.8), 2),
        _joint("elbow", "elbow", [0, 1, 0], [0.02, 0, 0.13], (-2.0, 1.6), 3),
        _joint("wrist", "wrist", [0, 1, 0], [0.12, 0, 0], (-1.8, 2.0), 4, "XL430-W250"),
    ), tool=np.array([0.1, 0, 0]))


def skewed_arm() -> ArmSpec:
    """Oblique axes and co-located joints (zero-length links), to catch frame mix-ups."""
    return ArmSpec(name="test-skew", joints=(
        _joint("yaw", "shoulder", [0, 0, 1], [0.01, -0.02, 0.07], (-3.0, 3.0), 1),
        _joint("pitch", "shoulder", [0, 1, 0], [0, 0, 0], (-1.5, 1.5), 2),
        _joint("roll", "shoulder", [1, 0.3, -0.2], [0, 0, 0], (-2.0, 2.0), 3),
        _joint("bend", "elbow", [0.2, 1, 0.1], [0.03, 0.01, 0.15], (-2.0, 2.0), 4, "XM430-W210"),
    ), tool=np.array([0.11, -0.01, 0.02]))


@pytest.fixture
def backend():
    with MujocoBackend(four_joint_arm()) as sim:
        yield sim


UP = np.array([0.0, 0.0, -0.4, 0.0])  # upper arm vertical, forearm tilted up: clear of the floor
REACH_OUT = np.array([0.0, 0.9, -0.9, 0.0])  # upper arm leaning forward, forearm level: gravity loads


# -- the generated model ---------------------------------------------------------------------


@pytest.mark.parametrize("make_arm", [four_joint_arm, skewed_arm])
def test_model_matches_spec(make_arm):
    arm = make_arm()
    model = build_model(arm)
    assert model.opt.timestep == DEFAULT_TIMESTEP and 0.001 <= model.opt.timestep <= 0.002
    np.testing.assert_array_equal(model.opt.gravity, [0, 0, -9.81])
    for joint in arm.joints:
        hinge = model.joint(joint.name)
        body = model.body(link_name(joint.name))
        assert hinge.type == mujoco.mjtJoint.mjJNT_HINGE and hinge.bodyid == body.id
        np.testing.assert_allclose(hinge.axis, joint.axis, atol=1e-15)
        np.testing.assert_array_equal(hinge.pos, 0)
        np.testing.assert_array_equal(body.pos, joint.origin)
        np.testing.assert_array_equal(body.quat, [1, 0, 0, 0])
        assert hinge.limited and tuple(hinge.range) == joint.limits
        np.testing.assert_array_equal(model.site(joint.name).pos, 0)
        assert model.site(joint.name).bodyid == body.id
        assert body.mass > 0 and np.all(body.inertia > 0)
        dyn = servo_dynamics(joint.servo.model)
        actuator = model.actuator(joint.name)
        assert actuator.trnid[0] == hinge.id
        assert actuator.gainprm[0] == dyn.kp and actuator.biasprm[1] == -dyn.kp
        assert not actuator.ctrllimited  # a servo takes any setpoint: the joint's range is the hard stop
        assert tuple(actuator.forcerange) == (-dyn.force_limit, dyn.force_limit) and actuator.forcelimited
        assert hinge.damping == dyn.damping and hinge.armature == dyn.armature
        assert hinge.frictionloss == dyn.frictionloss
    tool = model.site(TOOL_SITE)
    assert tool.bodyid == model.body(link_name(arm.joints[-1].name)).id
    np.testing.assert_array_equal(tool.pos, arm.tool)


def test_servo_dynamics_follow_the_ratings():
    rating = MODELS_BY_NAME["XM430-W350"]
    dyn = servo_dynamics("XM430-W350")
    assert dyn.force_limit == rating.stall_torque == 4.1
    assert dyn.damping == pytest.approx(4.1 / (46 * 2 * math.pi / 60))
    assert 30 < dyn.kp < 50 and 0.005 < dyn.armature < 0.012 and 0.05 < dyn.frictionloss < 0.15
    with pytest.raises(HardwareError, match="no dynamics for servo model 'XM999'; known models: .*XM430-W350"):
        servo_dynamics("XM999")


def test_no_contacts_between_adjacent_or_overlapping_links():
    arm = skewed_arm()  # yaw, pitch and roll share one point: their links overlap by construction
    model = build_model(arm)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    lower, upper = arm.limits.T
    for _ in range(50):
        data.qpos[:] = rng.uniform(lower, upper)
        mujoco.mj_forward(model, data)
        bodies = {frozenset((model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]))
                  for c in data.contact[:data.ncon]}
        arm_bodies = {model.body(link_name(n)).id for n in arm.joint_names}
        for pair in bodies:
            if pair <= arm_bodies:  # a self-contact: only between links far apart along the chain
                i, j = sorted(arm.joint_names.index(model.body(b).name.removesuffix("_link")) for b in pair)
                assert j - i >= 2 and not {i, j} <= {0, 1, 2}


def test_mujoco_fk_matches_composed_rotations():
    """Link frames: R_i = R_{i-1} rot(axis_i, q_i), p_i = p_{i-1} + R_{i-1} origin_i (scipy reference)."""
    arm = skewed_arm()
    rng = np.random.default_rng(3)
    angles = rng.uniform(*arm.limits.T, size=(20, len(arm.joints)))
    frames = mujoco_fk(arm, angles)
    assert frames.names == tuple(link_name(n) for n in arm.joint_names) + (TOOL_SITE,)
    assert frames.positions.shape == (20, 5, 3) and frames.quats.shape == (20, 5, 4)
    for k, q in enumerate(angles):
        rotation, position = Rotation.identity(), np.zeros(3)
        for i, joint in enumerate(arm.joints):
            position = position + rotation.apply(np.array(joint.origin))
            rotation = rotation * Rotation.from_rotvec(joint.axis * q[i])
            np.testing.assert_allclose(frames.positions[k, i], position, atol=1e-12)
            xyzw = frames.quats[k, i][[1, 2, 3, 0]]
            assert (Rotation.from_quat(xyzw) * rotation.inv()).magnitude() < 1e-9
        np.testing.assert_allclose(frames.positions[k, -1], position + rotation.apply(np.array(arm.tool)), atol=1e-12)
        xyzw = frames.quats[k, -1][[1, 2, 3, 0]]
        assert (Rotation.from_quat(xyzw) * rotation.inv()).magnitude() < 1e-9
    with pytest.raises(ShapeError, match=r"angles: expected shape \(N, 4\) for arm test-skew, got \(2, 3\)"):
        mujoco_fk(arm, np.zeros((2, 3)))


@pytest.mark.parametrize("preset", PRESETS)
def test_presets_build_and_hold_against_gravity(preset):
    from armctl.config import find_arm, load_arm

    arm = load_arm(find_arm(preset))
    model = build_model(arm)
    assert tuple(model.joint(i).name for i in range(model.njnt)) == arm.joint_names
    assert tuple(model.actuator(i).name for i in range(model.nu)) == arm.joint_names
    start = np.clip(np.zeros(len(arm.joints)), *arm.limits.T)
    with MujocoBackend(arm) as sim:
        sim.set_positions(start)
        sim.enable()
        sim.wait_until(2.0)
        state = sim.read()
        kp = sim.model.actuator_gainprm[:, 0]
        band = sim.model.dof_frictionloss / kp
        np.testing.assert_array_less(np.abs((start - state.position) - sim.data.qfrc_bias / kp), band + 1e-5)
        assert np.abs(state.velocity).max() < 1e-3  # held (dry friction creeps slowly within its band)


# -- servo behaviour -------------------------------------------------------------------------


def test_protocol_and_lifecycle_errors():
    sim = MujocoBackend(four_joint_arm())
    assert isinstance(sim, Backend)
    with pytest.raises(HardwareError, match=r"simulation of test-4 is not connected: call connect\(\) first"):
        sim.read()
    sim.connect()
    with pytest.raises(HardwareError, match="already connected"):
        sim.connect()
    assert not sim.enabled().any()  # like real servos: torque off after power-up
    sim.close()
    sim.close()
    with pytest.raises(HardwareError, match=r"simulation timestep 0.05 s: expected 0 < timestep <= 0.01"):
        MujocoBackend(four_joint_arm(), timestep=0.05).connect()


def test_position_step_settles_as_the_second_order_model_says():
    """Waist yaw: a vertical axis, so no gravity; I q'' + b q' + kp q = kp target.

    Dry friction is switched off here: it stops the joint anywhere inside +-frictionloss / kp
    (3 % of this step), which the steady-state test below checks instead.
    """
    with MujocoBackend(four_joint_arm(), timestep=0.001) as sim:
        _check_step_response(sim)


def _check_step_response(backend):
    backend.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
    backend.set_positions(UP)
    backend.enable()
    mass_matrix = np.zeros((backend.model.nv, backend.model.nv))
    mujoco.mj_fullM(backend.model, backend.data, mass_matrix)
    inertia = mass_matrix[0, 0]  # includes the armature
    assert np.abs(mass_matrix[0, 1:]).max() < 1e-3 * inertia  # yaw decoupled from the pitch joints
    dyn = servo_dynamics("XM430-W350")
    omega = math.sqrt(dyn.kp / inertia)
    zeta = dyn.damping / (2 * math.sqrt(dyn.kp * inertia))
    assert 0.2 < zeta < 0.9  # underdamped: overshoot and settling time both measure it
    step = 0.08  # [rad] kp * step < stall torque: the actuator stays linear
    settle = -math.log(0.02 * math.sqrt(1 - zeta**2)) / (zeta * omega)  # envelope inside 2 %
    target = UP + [step, 0, 0, 0]
    backend.command(target)
    times, waist = [], []
    dt = backend.model.opt.timestep
    for k in range(1, round(2 * settle / dt)):
        backend.wait_until(k * dt)
        state = backend.read()
        times.append(state.time)
        waist.append(state.position[0])
    times, waist = np.array(times), np.array(waist)
    omega_d = omega * math.sqrt(1 - zeta**2)
    closed_form = step * (1 - np.exp(-zeta * omega * times)
                          * (np.cos(omega_d * times) + zeta / math.sqrt(1 - zeta**2) * np.sin(omega_d * times)))
    assert np.abs(waist - closed_form).max() < 0.03 * step
    overshoot = waist.max() / step - 1
    assert overshoot == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), abs=0.02)
    outside = np.nonzero(np.abs(waist - step) > 0.02 * step)[0]
    assert settle * 0.5 < times[outside[-1]] <= settle * 1.05


@pytest.mark.parametrize("friction", [False, True])
def test_steady_state_error_is_gravity_over_kp(backend, friction):
    """At rest kp (target - q) = qfrc_bias (gravity) - friction, |friction| <= frictionloss."""
    if not friction:
        backend.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
    backend.set_positions(REACH_OUT)
    backend.enable()
    backend.wait_until(3.0)
    state = backend.read()
    assert np.abs(state.velocity).max() < 1e-5  # at rest (dry friction is a soft constraint: it creeps)
    model, data = backend.model, backend.data
    kp = model.actuator_gainprm[:, 0]
    expected = data.qfrc_bias / kp
    band = model.dof_frictionloss / kp if friction else np.zeros(4)
    assert abs(expected[1]) > 0.005 and abs(expected[1]) > 2 * band[1]  # the shoulder really sags
    np.testing.assert_array_less(np.abs((REACH_OUT - state.position) - expected), band + 1e-6)
    back_emf = data.qfrc_damper[[model.joint(j.name).dofadr[0] for j in backend.arm.joints]]
    np.testing.assert_allclose(state.effort, kp * (REACH_OUT - state.position) + back_emf, rtol=1e-9, atol=1e-12)


def test_saturated_joint_tops_out_at_the_no_load_speed(backend):
    """Force clamped at tau_s and damping tau_s / w0: top speed w0 (1 - frictionloss / tau_s)."""
    backend.set_positions(UP - [2.4, 0, 0, 0])
    backend.enable()
    backend.command(UP + [2.4, 0, 0, 0])
    speeds = []
    for k in range(1, 500):
        backend.wait_until(k * 0.002)
        speeds.append(backend.read().velocity[0])
    rating = MODELS_BY_NAME["XM430-W350"]
    dyn = servo_dynamics("XM430-W350")
    top = rating.max_velocity * (1 - dyn.frictionloss / dyn.stall_torque)
    assert max(speeds) == pytest.approx(top, rel=0.01)


def test_disable_removes_all_actuator_force_and_the_arm_falls(backend):
    backend.set_positions(REACH_OUT)
    backend.enable()
    backend.wait_until(1.0)
    held = backend.read()
    assert abs(held.effort[1]) > 0.1
    gravity = backend.data.qfrc_bias.copy()
    backend.disable(["wrist"])
    backend.wait_until(1.1)
    assert backend.read().effort[3] == 0.0 and backend.read().effort[1] != 0.0
    np.testing.assert_array_equal(backend.enabled(), [True, True, True, False])
    backend.disable()
    for k in range(1, 11):
        backend.wait_until(1.1 + 0.01 * k)
        np.testing.assert_array_equal(backend.read().effort, 0.0)
        np.testing.assert_array_equal(backend.data.qfrc_actuator, 0.0)
    fallen = backend.read()
    # The shoulder carries more gravity torque than its dry friction: it falls the way gravity pulls.
    assert abs(gravity[1]) > 2 * backend.model.dof_frictionloss[1]
    assert -np.sign(gravity[1]) * (fallen.position[1] - held.position[1]) > 0.01


def test_enable_holds_the_present_position(backend):
    backend.set_positions(REACH_OUT)
    backend.wait_until(0.3)  # limp: sagging
    sagged = backend.read().position
    assert np.abs(sagged - REACH_OUT).max() > 0.01
    backend.enable(["shoulder", "elbow", "wrist"])
    np.testing.assert_array_equal(backend.data.ctrl[1:], sagged[1:])
    assert backend.enabled().tolist() == [False, True, True, True]


def test_context_manager_closes_on_exceptions():
    with pytest.raises(RuntimeError, match="boom"):
        with MujocoBackend(four_joint_arm()) as sim:
            sim.enable()
            raise RuntimeError("boom")
    with pytest.raises(HardwareError, match="not connected"):
        sim.read()


def test_lockstep_wait_until_advances_exactly():
    with MujocoBackend(four_joint_arm(), timestep=0.001) as sim:
        assert sim.now() == 0.0
        sim.wait_until(0.25)
        assert sim.now() == pytest.approx(0.25, abs=1e-12)
        assert sim.data.time == sim.now()
        sim.wait_until(0.1)  # in the past: no step
        assert sim.now() == pytest.approx(0.25, abs=1e-12)
        sim.wait_until(0.2505)  # between steps: the next step at or after it
        assert sim.now() == pytest.approx(0.251, abs=1e-12)
        steps = 0
        start = sim.now()
        while sim.now() < start + 0.05 - 1e-9:
            sim.wait_until(sim.now() + 0.001)
            steps += 1
        assert steps == 50


def test_realtime_wait_until_tracks_the_wall_clock():
    with MujocoBackend(four_joint_arm(), realtime=True) as sim:
        start = time.monotonic()
        sim.wait_until(0.05)
        assert sim.now() == pytest.approx(0.05, abs=1e-12)  # the same steps as lockstep
        assert time.monotonic() - start >= 0.05 - 0.002  # and not sooner than the wall clock
        with pytest.raises(InputError, match="wait_until: expected a finite time"):
            sim.wait_until(math.nan)


def test_bad_commands_are_refused_and_move_nothing(backend):
    backend.set_positions(UP)
    backend.enable()
    before = backend.data.ctrl.copy()
    with pytest.raises(JointLimitError, match=r"command: joint elbow at 1.7 rad is outside its limits "
                                              r"\[-2, 1.6\] rad; nothing was moved"):
        backend.command([0, 0, 1.7, 0])
    with pytest.raises(JointLimitError, match="joint waist at nan rad"):
        backend.command([math.nan, 0, 0, 0])
    with pytest.raises(ShapeError, match=r"command: expected shape \(4,\) for the joints waist, shoulder, "
                                         r"elbow, wrist, got \(3,\)"):
        backend.command([0, 0, 0])
    with pytest.raises(InputError, match="unknown joint.*knee.*has: waist, shoulder, elbow, wrist"):
        backend.enable(["knee"])
    np.testing.assert_array_equal(backend.data.ctrl, before)


def test_viewer_refused_without_a_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    sim = MujocoBackend(four_joint_arm(), viewer=True)
    with pytest.raises(HardwareError, match=r"the MuJoCo viewer needs a display and neither \$DISPLAY nor "
                                            r"\$WAYLAND_DISPLAY is set"):
        sim.connect()


VIEWER_SCRIPT = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv[1])
    sys.path.insert(0, sys.argv[2])
    from test_mujoco_backend import four_joint_arm, REACH_OUT
    from armctl.hardware.mujoco.backend import MujocoBackend
    with MujocoBackend(four_joint_arm(), viewer=True) as sim:
        sim.set_positions(REACH_OUT)
        sim.enable()
        sim.wait_until(0.2)
        print("VIEWER-OK", sim.now())
""")


def test_viewer_opens_on_a_display():
    """Under a virtual X server (Debian package xvfb), when there is one."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("no Xvfb to give the viewer a display (Debian: apt-get install xvfb)")
    read_end, write_end = os.pipe()
    server = subprocess.Popen([xvfb, "-displayfd", str(write_end), "-screen", "0", "640x480x24", "-nolisten", "tcp"],
                              pass_fds=(write_end,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_end)
    try:
        with os.fdopen(read_end) as numbers:
            display = numbers.readline().strip()
        env = {**os.environ, "DISPLAY": f":{display}", "MUJOCO_GL": "glfw"}
        run = subprocess.run([sys.executable, "-c", VIEWER_SCRIPT, str(REPO), str(REPO / "tests" / "hardware")],
                             env=env, capture_output=True, text=True, timeout=120)
    finally:
        server.terminate()
        server.wait(timeout=10)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("VIEWER-OK 0.2")


# -- fault hooks -----------------------------------------------------------------------------


def test_weak_servo_sags_and_obeys_its_force_limit(backend):
    backend.set_positions(REACH_OUT)
    backend.enable()
    backend.set_force_limit("shoulder", 0.05)
    backend.wait_until(0.5)
    state = backend.read()
    assert abs(backend.data.actuator_force[1]) <= 0.05 + 1e-12  # effort adds the back-EMF of the sagging joint
    assert abs(state.position[1] - REACH_OUT[1]) > 0.1
    backend.clear_faults()
    np.testing.assert_array_equal(backend.model.actuator_forcerange[1], [-4.1, 4.1])
    with pytest.raises(InputError, match="force limit of shoulder: expected a torque >= 0 N m, got -1"):
        backend.set_force_limit("shoulder", -1)


def test_blocked_joint_stops_at_the_obstacle(backend):
    backend.set_positions(UP)
    backend.enable()
    backend.block_joint("waist", -0.1, 0.2)
    backend.command(UP + [1.0, 0, 0, 0])
    backend.wait_until(1.0)
    assert backend.read().position[0] == pytest.approx(0.2, abs=0.01)
    assert abs(backend.read().effort[0]) == pytest.approx(4.1)  # pushing at stall against the stop
    backend.clear_faults()
    backend.wait_until(2.0)
    assert backend.read().position[0] == pytest.approx(1.0, abs=0.01)


# -- pictures ------------------------------------------------------------------------------------


def _png_pixels(path: Path) -> np.ndarray:
    """Decode an 8-bit RGB, non-interlaced PNG with filter type 0 rows (as write_png makes)."""
    blob = path.read_bytes()
    assert blob[:8] == b"\x89PNG\r\n\x1a\n"
    chunks, at = {}, 8
    while at < len(blob):
        (length,), kind = struct.unpack(">I", blob[at:at + 4]), blob[at + 4:at + 8]
        body = blob[at + 8:at + 8 + length]
        assert struct.unpack(">I", blob[at + 8 + length:at + 12 + length])[0] == zlib.crc32(kind + body)
        chunks[kind] = chunks.get(kind, b"") + body
        at += 12 + length
    width, height = struct.unpack(">II", chunks[b"IHDR"][:8])
    rows = np.frombuffer(zlib.decompress(chunks[b"IDAT"]), np.uint8).reshape(height, 1 + 3 * width)
    assert np.all(rows[:, 0] == 0)
    return rows[:, 1:].reshape(height, width, 3)


RENDER_SCRIPT = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv[1])
    sys.path.insert(0, sys.argv[2])
    from test_mujoco_backend import four_joint_arm, REACH_OUT
    from armctl.errors import HardwareError
    from armctl.hardware.mujoco.backend import MujocoBackend
    with MujocoBackend(four_joint_arm()) as sim:
        sim.set_positions(REACH_OUT)
        try:
            sim.render_png(sys.argv[3], width=160, height=120)
        except HardwareError as e:
            print("NO-GL", e)
""")


@pytest.mark.parametrize("gl", ["egl", "osmesa"])
def test_render_png_offscreen(tmp_path, gl):
    out = tmp_path / "arm.png"
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM")}
    env["MUJOCO_GL"] = gl
    run = subprocess.run([sys.executable, "-c", RENDER_SCRIPT, str(REPO), str(REPO / "tests" / "hardware"), str(out)],
                         env=env, capture_output=True, text=True, timeout=120)
    if run.returncode != 0 and "OpenGL" in run.stderr and gl == "osmesa":
        pytest.skip("MUJOCO_GL=osmesa: `import mujoco` fails without libOSMesa (Debian: libosmesa6)")
    assert run.returncode == 0, run.stderr
    if run.stdout.startswith("NO-GL"):
        assert "offscreen rendering with MUJOCO_GL=" + gl + " failed" in run.stdout
        pytest.skip(f"no OpenGL through {gl} here: {run.stdout.strip()}")
    pixels = _png_pixels(out)
    assert pixels.shape == (120, 160, 3)
    assert pixels.std() > 10  # a scene, not a blank frame
    arm_orange = (pixels[..., 0] > 150) & (pixels[..., 2] < 100)
    assert arm_orange.sum() > 20  # the arm is in the camera's view


def test_render_png_refused_without_gl(backend, tmp_path, monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(HardwareError, match="offscreen rendering needs OpenGL: set MUJOCO_GL=egl"):
        backend.render_png(tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()
