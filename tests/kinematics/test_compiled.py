"""The compiled solver's own paths: world-frame direction targets, targets it cannot use, and
where the kernels are cached (a directory named by every kernel module's source), and the
notice a job gives when it has to compile them."""

from __future__ import annotations

import hashlib
import importlib
import inspect
import platform
import re
from pathlib import Path

import numba
import numpy as np
import pytest

import armctl
from armctl import rotation
from armctl.kinematics import compiled
from armctl.kinematics.chain import chain_rotation
from armctl.errors import InputError, QuaternionError
from armctl.kinematics.arm import Arm


@pytest.fixture(scope="module")
def six():
    return Arm.from_config("armctl-6")


def test_world_frame_directions_point_the_link_there_sample_by_sample_along_a_path(six):
    rng = np.random.default_rng(30)
    angles = rng.uniform(0.6 * six.lower, 0.6 * six.upper, size=(40, six.n))
    angles[:, :4] = np.linspace(angles[0, :4], angles[-1, :4], 40)  # shoulder and elbow move along the path
    wrist = six.groups["wrist"]
    world = six.group_orientations(angles, frame="world")
    directions = rotation.rotate(world["wrist"], wrist.pointing) * 3.0  # any length
    asked = {"shoulder": world["shoulder"], "elbow": world["elbow"], "wrist": directions}
    path = six.ik(asked, angles[0], frame="world", check_limits=False)
    one_by_one = six.ik(asked, angles, frame="world", sequence=False, check_limits=False)
    for solution in (path, one_by_one):
        parent = six.link_orientation(solution.angles, wrist.parent)
        reached = rotation.rotate(rotation.qmul(parent, chain_rotation(wrist.axes, solution.angles[:, 4:])),
                                  wrist.pointing)
        np.testing.assert_allclose(reached, directions / 3.0, atol=1e-12)
        assert np.max(solution.residual["wrist"]) < 1e-12
        np.testing.assert_allclose(solution.angles[:, :4], angles[:, :4], atol=1e-12)


@pytest.mark.parametrize("target, error, message", [
    ({"shoulder": [0.0, 0.0, 0.0, 0.0]}, QuaternionError, "a zero quaternion is not a rotation"),
    ({"shoulder": [1.0, np.nan, 0.0, 0.0]}, QuaternionError, "contains NaN or infinity"),
    ({"wrist": [0.0, 0.0, 0.0]}, InputError, "wrist: a zero vector is not a direction"),
    ({"wrist": [np.inf, 0.0, 0.0]}, InputError, "wrist: direction contains NaN or infinity"),
])
def test_targets_the_solver_cannot_use_are_refused_with_what_is_wrong(six, target, error, message):
    ok = {"elbow": rotation.IDENTITY}
    with pytest.raises(error, match=message):
        six.ik({**ok, **target})
    with pytest.raises(error, match=message):  # in a batch, and in the world frame too
        six.ik({name: np.stack([rotation.IDENTITY if name != "wrist" else [0, 0, -1.0], value])
                for name, value in {**ok, **target}.items()}, frame="world", sequence=False)


@pytest.mark.parametrize("name", ["armctl-4", "armctl-6", "openmanipulator-x"])
@pytest.mark.parametrize("bad, message", [("point", "tool_position: contains NaN or infinity"),
                                          ("previous", "previous: contains NaN or infinity")])
def test_position_targets_not_finite_are_refused_even_one_in_a_batch(name, bad, message):
    # the kernels check every sample and the wrapper words the error only then
    arm = Arm.from_config(name)
    previous = np.zeros((3, arm.n))
    points = arm.fk(np.full((3, arm.n), 0.2)).tool_position
    (points if bad == "point" else previous)[1, -1] = np.nan if name != "armctl-6" else np.inf
    with pytest.raises(InputError, match=message):
        arm.ik_position(points, previous)
    with pytest.raises(InputError, match=message):
        arm.ik_position(points[1], previous[1])


def test_a_start_not_finite_is_refused_by_the_orientation_ik(six):
    asked = six.group_orientations(np.full((4, 6), 0.1))
    previous = np.zeros((4, 6))
    previous[2, 3] = np.nan
    with pytest.raises(InputError, match="previous: contains NaN or infinity"):
        six.ik(asked, previous, sequence=False)
    with pytest.raises(InputError, match="previous: contains NaN or infinity"):
        six.ik({"shoulder": asked["shoulder"][0]}, [0, 0, 0, np.inf, 0, 0])


def test_a_quaternion_of_any_finite_scale_is_its_rotation(six):
    q = rotation.normalize([0.9, 0.1, -0.3, 0.2])
    expected = six.ik({"shoulder": q}).angles
    for scale in (1e-300, 1e-5, 7.0, 1e300):
        np.testing.assert_allclose(six.ik({"shoulder": q * scale}).angles, expected, atol=1e-15)


def test_the_kernel_cache_is_named_by_every_kernel_module_and_the_versions():
    root, package = Path(armctl.__file__).parent, Path(compiled.__file__).parent
    hashed = [root / f"{name.replace('.', '/')}.py" for name in compiled.KERNEL_MODULES]
    versions = f"numba {numba.__version__} python {platform.python_version()}".encode()
    digest = hashlib.sha256(b"".join(path.read_bytes() for path in hashed) + versions).hexdigest()
    assert Path(compiled.CACHE_DIR).name == f"kernels-{digest[:16]}" and compiled.SOURCE_DIGEST == digest
    kernel_files = {f"kinematics.{p.stem}" for p in package.glob("*.py") if "@kernel" in p.read_text()}
    assert kernel_files <= set(compiled.KERNEL_MODULES)  # every module with kernels is hashed
    # and every module whose functions they compile or call as kernels (scalar_ops compiles the
    # formulas armctl.rotation shares)
    sources = {Path(inspect.getfile(value.py_func)) for name in kernel_files
               for value in vars(importlib.import_module(f"armctl.{name}")).values()
               if isinstance(value, numba.core.dispatcher.Dispatcher)}
    assert root / "rotation" / "formulas.py" in sources
    assert sources <= set(hashed)


def test_a_compile_is_said_with_its_time_and_nothing_is_said_without_one():
    said = []
    with compiled.compile_notice(said.append):
        numba.njit(lambda x: x + 1)(1)  # a new function: numba compiles it
    assert said[0].startswith("compiling the kinematics kernels") and len(said) == 2
    assert re.fullmatch(r"compiled the kinematics kernels in \d+\.\d s", said[1])
    said.clear()
    compiled_once = numba.njit(lambda x: x + 2)
    compiled_once(1)
    with compiled.compile_notice(said.append):
        compiled_once(2)  # compiled before: no notice
    assert said == []
