"""Declared obstacles and the collision clearance, as arm and waypoint files write them.

A top-level `obstacles:` list in either file; each entry has an optional `name` and one
shape, in metres in the base (world) frame: `sphere: {center, radius}`, `box: {center, size,
orientation}` (full edge lengths; the orientation in any waypoint form, default axis-aligned),
`cylinder: {center, radius, height}` (vertical axis). `clearance:` [m] is the distance the
arm keeps from the table, from itself and from every obstacle (default `DEFAULT_CLEARANCE`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from armctl import rotation
from armctl.config.arm import AngleUnit, above_zero, at_least_zero
from armctl.config.orientations import read_orientation
from armctl.config.yamltree import INVALID, Mapping, Node, Problems, checked, number, numbers, sequence, text

SHAPES = ("sphere", "box", "cylinder")
DEFAULT_CLEARANCE = 0.005  # [m] when neither file gives `clearance`
TABLE = "table"  # how messages name the floor plane the arm stands on


@dataclass(frozen=True)
class Obstacle:
    """One declared obstacle, in the base (world) frame.

    shape "sphere": size = (radius,); "box": size = (dx, dy, dz) full edge lengths, rotated by
    `orientation`; "cylinder": size = (radius, height), axis vertical. Lengths [m].
    """

    name: str
    shape: str
    center: tuple[float, float, float]  # [m]
    size: tuple[float, ...]
    orientation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)  # w x y z, box only
    line: int | None = field(default=None, compare=False)


def read_obstacles(node: Node | None, unit: AngleUnit, problems: Problems) -> tuple[Obstacle, ...]:
    """The `obstacles:` list (None: no obstacles); angles in the file's `unit`."""
    if node is None:
        return ()
    items = sequence(node, problems, what="obstacle")
    found = [_obstacle(i, item, unit, problems) for i, item in enumerate(items)]
    names: dict[str, int] = {}
    for obstacle, item in zip(found, items):
        if obstacle is INVALID:
            continue
        if obstacle.name in names or obstacle.name == TABLE:
            clash = f"line {names[obstacle.name]}" if obstacle.name in names else "the table"
            problems.add(item, f"duplicate obstacle name {obstacle.name!r} (also {clash})", field=f"{item.path}.name")
        names.setdefault(obstacle.name, item.line)
    return tuple(o for o in found if o is not INVALID)


def read_clearance(node: Node | None, problems: Problems):
    """`clearance:` [m] (a number >= 0), None when absent, INVALID when wrong."""
    return None if node is None else checked(number, at_least_zero("a distance", " [m]"))(node, problems)


def _obstacle(index: int, node: Node, unit: AngleUnit, problems: Problems):
    entry = Mapping.of(node, problems)
    if entry is None:
        return INVALID
    name = entry.optional("name", text, default=f"obstacle {index}")
    given = [shape for shape in SHAPES if entry.get(shape, required=False) is not None]
    entry.finish()
    if len(given) != 1:
        return problems.add(node, f"expected exactly one shape of {', '.join(SHAPES)}; got "
                                  f"{', '.join(given) if given else 'none'}")
    shape = given[0]
    spec = Mapping.of(entry.where(shape), problems)
    if spec is None:
        return INVALID
    center = spec.required("center", numbers(3))
    orientation = rotation.IDENTITY
    if shape == "sphere":
        size = (spec.required("radius", checked(number, _LENGTH)),)
    elif shape == "cylinder":
        size = (spec.required("radius", checked(number, _LENGTH)),
                spec.required("height", checked(number, _LENGTH)))
    else:
        edges = spec.required("size", checked(numbers(3), _all_positive))
        size = INVALID if edges is INVALID else tuple(edges)
        turned = spec.get("orientation", required=False)
        if turned is not None:
            orientation = read_orientation(turned, unit, problems)
    spec.finish()
    if any(value is INVALID for value in (name, center, orientation, size)) or INVALID in size:
        return INVALID
    return Obstacle(name=name, shape=shape, center=tuple(float(c) for c in center),
                    size=tuple(float(v) for v in size),
                    orientation=tuple(float(c) for c in np.asarray(orientation, dtype=float)), line=node.line)


_LENGTH = above_zero("a length", " [m]")


def _all_positive(values) -> None:
    if not all(v > 0 for v in values):
        raise ValueError(f"expected 3 edge lengths > 0 [m], got [{', '.join(f'{v:g}' for v in values)}]")
