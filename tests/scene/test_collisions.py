"""The collision check against hand-computed poses: the table, the arm itself, each obstacle
shape; bodies and signed distance asserted, and the clearance deciding a 4 mm gap."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from armctl.config.arm_file import load_arm
from armctl.config.obstacles import Obstacle
from armctl.scene.collisions import CollisionChecker, part_names
from armctl.scene.model import build_model, collocated_pairs

ARM4 = load_arm("armctl-4")
RADIUS = ARM4.link_radius  # 12 mm
PITCH_HEIGHT = 0.12  # [m] armctl-4's shoulder pitch axis above the table
STRAIGHT = 0.03 + 0.15 + 0.16  # [m] pitch axis -> tool along the straight arm
XM430_WIDTH = 0.0285  # [m] the XM430 case's narrow side (e-manual drawing)


def pitched_down_to(lowest: float) -> np.ndarray:
    """armctl-4 straight, pitched down until its tool cap's lowest point is at z = `lowest` [m]."""
    pitch = math.asin((PITCH_HEIGHT - RADIUS - lowest) / STRAIGHT)
    return np.array([0.0, pitch, 0.0, 0.0])


@pytest.mark.parametrize("lowest", [-0.010, -0.002])
def test_the_forearm_in_the_table_is_found_with_its_depth(lowest):
    contacts = CollisionChecker(ARM4).contacts(pitched_down_to(lowest))
    assert (contacts[0].first, contacts[0].second) == ("forearm", "table")
    assert contacts[0].distance == pytest.approx(lowest, abs=1e-6)


def test_a_4_mm_gap_to_the_table_passes_at_3_mm_clearance_and_fails_at_5():
    pose = pitched_down_to(0.004)
    assert CollisionChecker(ARM4, clearance=0.003).contacts(pose) == []
    contacts = CollisionChecker(ARM4, clearance=0.005).contacts(pose)
    assert [(c.bodies, round(c.distance, 6)) for c in contacts] == [("forearm and table", 0.004)]


def test_every_preset_is_clear_at_rest():
    for name in ("armctl-4", "armctl-6", "openmanipulator-x"):
        spec = load_arm(name)
        assert CollisionChecker(spec).contacts(np.zeros(len(spec.joints))) == [], name


FOLDING_ARM = """\
name: folding
units: deg
link_radius: 0.012
joints:
  - {name: yaw, group: shoulder, axis: [0, 0, 1], origin: [0, 0, 0.5], limits: [-90, 90],
     max_velocity: 90, servo: {id: 1, model: XM430-W350}}
  - {name: pitch, group: shoulder, axis: [0, 1, 0], origin: [0, 0, 0.04], limits: [-90, 90],
     max_velocity: 90, servo: {id: 2, model: XM430-W350}}
  - {name: elbow, group: elbow, axis: [0, 1, 0], origin: [0.2, 0, 0], limits: [-120, 120],
     max_velocity: 90, servo: {id: 3, model: XM430-W350}}
  - {name: wrist, group: wrist, axis: [0, 1, 0], origin: [FOREARM, 0, 0], limits: [-120, 120],
     max_velocity: 90, servo: {id: 4, model: XM430-W350}}
tool: [0.12, 0, 0]
"""


def folding_arm(tmp_path, forearm: float):
    path = tmp_path / "folding.yaml"
    path.write_text(FOLDING_ARM.replace("FOREARM", repr(forearm)))
    return load_arm(path)


@pytest.mark.parametrize("gap, clearance, found", [(0.004, 0.003, False), (0.004, 0.005, True),
                                                   (-0.003, 0.005, True)])
def test_the_hand_folded_under_the_upper_arm_meets_the_elbow_servo(tmp_path, gap, clearance, found):
    # elbow 90° puts the forearm straight down from the elbow, wrist 90° turns the hand back under
    # the upper arm, `forearm` below it: its capsule's top is forearm - r below the elbow axis; the
    # elbow's XM430 case, carried by the upper arm, reaches half its width below that axis
    forearm = gap + RADIUS + XM430_WIDTH / 2
    checker = CollisionChecker(folding_arm(tmp_path, forearm), clearance=clearance)
    contacts = checker.contacts(np.radians([0, 0, 90, 90]))
    if not found:
        assert contacts == []
        return
    assert contacts[0].bodies == "hand and upper_arm"
    assert contacts[0].distance == pytest.approx(gap, abs=1e-6)


def test_the_issues_wrist_folded_through_the_upper_arm_is_found():
    spec = load_arm("armctl-6")
    contacts = CollisionChecker(spec).contacts(np.radians([0, -60, 0, 140, 105, 0]))
    assert contacts[0].bodies == "hand and upper_arm"
    assert contacts[0].distance == pytest.approx(-2 * spec.link_radius, abs=2e-4)  # axes within 0.1 mm


FOREARM_TOP = PITCH_HEIGHT + RADIUS  # [m] armctl-4 at rest: the forearm capsule's top
OBSTACLES = {  # obstacle above the forearm's middle (x = 0.26) at a gap g [m]
    "sphere": lambda g: Obstacle("coffee_mug", "sphere", (0.26, 0, FOREARM_TOP + 0.03 + g), (0.03,)),
    "box": lambda g: Obstacle("coffee_mug", "box", (0.26, 0, FOREARM_TOP + 0.01 + g), (0.04, 0.04, 0.02)),
    # 6 cm along y, 2 cm along z turned 90° about x: 2 cm along y, 6 cm high
    "turned box": lambda g: Obstacle("coffee_mug", "box", (0.26, 0, FOREARM_TOP + 0.03 + g), (0.04, 0.06, 0.02),
                                     (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)),
    "cylinder": lambda g: Obstacle("coffee_mug", "cylinder", (0.26, 0, FOREARM_TOP + 0.02 + g), (0.02, 0.04)),
}


@pytest.mark.parametrize("shape", OBSTACLES)
@pytest.mark.parametrize("gap, clearance, found", [(0.004, 0.003, False), (0.004, 0.005, True),
                                                   (-0.005, 0.005, True)])
def test_an_obstacle_above_the_forearm_is_found_by_name(shape, gap, clearance, found):
    checker = CollisionChecker(ARM4, [OBSTACLES[shape](gap)], clearance=clearance)
    contacts = checker.contacts(np.zeros(4))
    if not found:
        assert contacts == []
        return
    assert contacts[0].bodies == "forearm and coffee_mug"
    assert contacts[0].distance == pytest.approx(gap, abs=1e-5)


def test_a_sequence_reports_its_first_collision_and_skips_repeated_samples():
    checker = CollisionChecker(ARM4)
    clear, hit = np.zeros(4), pitched_down_to(-0.01)
    assert checker.first_collision(np.stack([clear] * 5)) is None
    found = checker.first_collision(np.stack([clear, clear, hit, hit]))
    assert found.index == 2 and found.contact.bodies == "forearm and table"


@pytest.fixture(scope="module")
def checkers():
    """armctl-4's checker at its clearance, and one at half of it."""
    checker = CollisionChecker(ARM4)
    return checker, CollisionChecker(ARM4, clearance=checker.clearance / 2)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**32 - 1))
def test_the_skipped_samples_of_a_sequence_are_clear_as_checking_each_would_find(checkers, seed):
    """The skipped samples against checking every sample: a motion between two random
    configurations (200 samples) is refused at the first sample that checking each finds, or
    later only within CHECK_STEP (a quarter) of the clearance of travel, so where no pair is within
    half the clearance; a motion passed has no sample with a pair within half the clearance."""
    rng = np.random.default_rng(seed)
    lower, upper = np.array([j.limits for j in ARM4.joints]).T
    start, end = rng.uniform(lower, upper), rng.uniform(lower, upper)
    motion = start + np.linspace(0.0, 1.0, 200)[:, None] * (end - start)
    checker, half = checkers
    found = checker.first_collision(motion)
    each = [i for i, q in enumerate(motion) if checker.contacts(q)]
    if found is None:
        assert not any(half.contacts(q) for q in motion)
    else:
        assert each and found.index >= each[0] and checker.contacts(motion[found.index])
        assert found.index == each[0] or not half.contacts(motion[each[0]])


def test_the_simulation_model_keeps_no_margin_and_no_obstacles():
    checker = CollisionChecker(ARM4, [OBSTACLES["sphere"](0.0)], clearance=0.01)
    simulated = build_model(ARM4)
    assert np.all(simulated.geom_margin == 0) and np.all(checker.model.geom_margin == 0.01)
    assert checker.model.ngeom == simulated.ngeom + 1


def test_excluded_pairs_are_only_neighbours_and_compact_assemblies():
    assert collocated_pairs(ARM4) == [(0, 2)]  # shoulder_yaw_link and the upper arm
    assert collocated_pairs(load_arm("armctl-6")) == [(0, 2), (3, 5)]  # ... and forearm, hand
    assert collocated_pairs(load_arm("openmanipulator-x")) == []
    model = build_model(ARM4)
    excluded = {tuple(sorted((model.body(s >> 16).name, model.body(s & 0xFFFF).name)))
                for s in model.exclude_signature}
    assert excluded == {("shoulder_yaw_link", "world"), ("shoulder_roll_link", "shoulder_yaw_link")}


def test_parts_are_named_after_the_groups():
    assert part_names(load_arm("armctl-6")) == {
        "shoulder_yaw_link": "shoulder_yaw_link", "shoulder_pitch_link": "shoulder_pitch_link",
        "shoulder_roll_link": "upper_arm", "elbow_pitch_link": "forearm",
        "wrist_pitch_link": "wrist_pitch_link", "wrist_roll_link": "hand"}


def test_link_radius_sizes_the_capsules(tmp_path):
    path = tmp_path / "thick.yaml"
    path.write_text(ARM4.source.read_text().replace("tool: [0.16, 0, 0]", "tool: [0.16, 0, 0]\nlink_radius: 0.02"))
    model = build_model(load_arm(path))
    capsules = model.geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE
    assert np.all(model.geom_size[capsules, 0] == 0.02)


def test_a_tolerated_starting_contact_may_clear_but_not_deepen():
    checker = CollisionChecker(ARM4)
    resting, deeper, clear = pitched_down_to(-0.0002), pitched_down_to(-0.003), np.zeros(4)
    start = checker.contacts(resting)
    leaving = np.stack([resting, (resting + clear) / 2, clear])
    assert checker.first_collision(leaving) == (0, start[0])
    assert checker.first_collision(leaving, start) is None
    found = checker.first_collision(np.stack([resting, deeper]), start)
    assert found.index == 1 and found.contact.distance == pytest.approx(-0.003, abs=1e-6)
    # once cleared, the pair is checked again
    assert checker.first_collision(np.stack([resting, clear, resting]), start).index == 2
