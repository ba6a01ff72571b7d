"""The short motion every views test records (0.8 s, two waypoints of armctl-4)."""

from __future__ import annotations

import pytest

SHORT = """arm: armctl-4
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
    """SHORT in a fresh folder of the module's: its path."""
    path = tmp_path_factory.mktemp("views") / "short.yaml"
    path.write_text(SHORT)
    return path
