"""armctl's errors: one root, and each pickles with its fields (they cross process boundaries)."""

from __future__ import annotations

import pickle

import pytest

from armctl import errors

EXAMPLES = [
    errors.ArmctlError("plain"),
    errors.InputError("bad number"),
    errors.QuaternionError("q: a zero quaternion is not a rotation"),
    errors.ShapeError("shapes do not broadcast"),
    errors.ConfigError([errors.ConfigProblem("a.yaml", 3, "joints[0].axis", "expected 3 numbers"),
                        errors.ConfigProblem("a.yaml", None, "", "the file is empty")]),
    errors.PlanningError("too fast"),
    errors.UnreachableError("too far", distance=0.25),
    errors.JointLimitError("past it", joint="elbow", angle=2.5, limit=(-2.0, 2.0)),
    errors.HardwareError("bus lost"),
    errors.ServoError("servo 2: overload", 2, ("overload",)),
]


@pytest.mark.parametrize("error", EXAMPLES, ids=lambda e: type(e).__name__)
def test_every_error_pickles_with_its_fields(error):
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is type(error) and str(back) == str(error) and isinstance(back, errors.ArmctlError)
    assert vars(back) == vars(error)
