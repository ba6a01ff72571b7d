"""The orientation forms a file may write (quat, euler + seq, axis_angle, rotvec,
azimuth/elevation/roll), read from one mapping into a (w, x, y, z) unit quaternion.

Waypoint group targets and box obstacles use them; angles are in the file's `units`
(rotvec always radians). docs/waypoint-files.md lists the forms.
"""

from __future__ import annotations

import logging

import numpy as np

from armctl import rotation
from armctl.config.arm import AngleUnit, units_hint
from armctl.config.yamltree import INVALID, Mapping, Node, Problems, checked, number, numbers, text

log = logging.getLogger(__name__)

FORMS = ("quat", "euler", "axis_angle", "rotvec", "azimuth")
_AZIMUTH_PARTS = ("elevation", "roll")
_NORM_TOLERANCE = 1e-6  # a quaternion further than this from unit norm is normalised with a warning


def forms_present(spec: Mapping, extra: tuple[str, ...] = ()) -> list[str]:
    """The forms (of FORMS + `extra`) `spec` writes; elevation/roll alone count as azimuth."""
    present = [key for key in FORMS + extra + _AZIMUTH_PARTS if spec.get(key, required=False) is not None]
    forms = [key for key in present if key in FORMS + extra]
    if "azimuth" not in forms and set(_AZIMUTH_PARTS) & set(present):
        forms.append("azimuth")
    return forms


def read_form(spec: Mapping, form: str, unit: AngleUnit, problems: Problems):
    """The unit quaternion (4,) that `form` (one of FORMS) of `spec` writes, or INVALID."""
    if form == "quat":
        q = spec.required("quat", numbers(4))
        return INVALID if q is INVALID else _unit_quaternion(np.array(q), spec.get("quat", required=False),
                                                             problems)
    if form == "euler":
        angles = spec.required("euler", numbers(3))
        hint_units(spec.where("euler"), angles, unit, problems)
        seq = spec.required("seq", checked(text, _euler_sequence))
        return INVALID if INVALID in (angles, seq) else rotation.from_euler(np.array(angles) * unit.radians, seq)
    if form == "axis_angle":
        return _axis_angle(spec.get("axis_angle", required=False), unit, problems)
    if form == "rotvec":  # always radians
        rv = spec.required("rotvec", numbers(3))
        return INVALID if rv is INVALID else rotation.from_rotvec(np.array(rv))
    aer = [spec.optional(key, number, default=0.0) for key in ("azimuth",) + _AZIMUTH_PARTS]
    hint_units(spec.where("azimuth") or spec.node, aer, unit, problems)
    return INVALID if INVALID in aer else rotation.from_euler(np.array(aer) * unit.radians, "azimuth-elevation-roll")


def read_orientation(node: Node, unit: AngleUnit, problems: Problems):
    """A mapping holding exactly one orientation form -> (4,) unit quaternion, or INVALID."""
    spec = Mapping.of(node, problems)
    if spec is None:
        return INVALID
    forms = forms_present(spec)
    spec.get("seq", required=False)  # read by the euler form; asked here so finish() knows it
    if len(forms) != 1:
        spec.finish()
        return problems.add(node, f"expected exactly one of {describe_forms()}; "
                                  f"got {', '.join(forms) if forms else 'none'}")
    q = read_form(spec, forms[0], unit, problems)
    spec.finish()
    return q


def hint_units(node: Node | None, angles, unit: AngleUnit, problems: Problems) -> None:
    """Warn (file:line: field) when the angles look like the other unit's (`arm.units_hint`)."""
    if node is None or angles is INVALID or INVALID in angles:
        return
    hint = units_hint(angles, unit)
    if hint:
        log.warning("%s:%s: %s: %s", problems.file, node.line, node.path, hint)


def describe_forms(extra: tuple[str, ...] = ()) -> str:
    return ", ".join(("quat", "euler (with seq)", "axis_angle", "rotvec", "azimuth/elevation/roll") + extra)


def _euler_sequence(seq: str) -> None:
    if seq not in rotation.EULER_SEQUENCES:
        raise ValueError("expected an Euler sequence such as ZYX (intrinsic) or xyz (extrinsic), or "
                         f"azimuth-elevation-roll; got {seq!r}")


def _unit_quaternion(q: np.ndarray, node: Node, problems: Problems):
    length = float(np.linalg.norm(q))
    if not length > 0:
        return problems.add(node, "expected a non-zero quaternion (w, x, y, z), got [0, 0, 0, 0]")
    if abs(length - 1.0) > _NORM_TOLERANCE:
        log.warning("%s:%s: %s: quaternion has norm %.6g; normalised", problems.file, node.line,
                    node.path, length)
    return q / length


def _axis_angle(node: Node, unit: AngleUnit, problems: Problems):
    spec = Mapping.of(node, problems)
    if spec is None:
        return INVALID
    axis = spec.required("axis", numbers(3))
    angle = spec.required("angle", number)
    spec.finish()
    if INVALID in (axis, angle):
        return INVALID
    if not np.linalg.norm(axis) > 0:
        return problems.add(node, "expected a non-zero axis, got [0, 0, 0]", field=f"{node.path}.axis")
    hint_units(spec.where("angle"), (angle,), unit, problems)
    return rotation.from_axis_angle(np.array(axis), angle * unit.radians)
