"""Collision checking of joint configurations on the arm's own MuJoCo model.

`CollisionChecker` compiles a copy of the model that `scene.model` generates from the arm file
(so the checked geometry is the simulated one), adds the declared obstacles as static geoms,
and gives every geom a margin of `clearance`; it owns its `MjData`, so a simulation's contacts
are untouched. For each configuration it runs MuJoCo's kinematics and collision detection and
reports every pair of parts closer than the clearance: the arm against the table (the floor
plane), against itself (pairs excluded only by `model.collocated_pairs` and MuJoCo's
parent/child rule) and against the obstacles.

Parts are named for people: the link after a group's last joint is "upper_arm" (shoulder),
"forearm" (elbow) or "hand" (wrist); other links keep their body name; the base servo is
"base", the floor "table", an obstacle its `name`. Distances [m], signed: negative = overlap.
Angles [rad], in the arm's chain order.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import NamedTuple

import mujoco
import numpy as np

from armctl.config.arm import ArmSpec
from armctl.config.obstacles import DEFAULT_CLEARANCE, TABLE, Obstacle
from armctl.errors import ShapeError
from armctl.scene.model import arm_spec, compile_spec, joint_qpos_indices, link_name

PART_NAMES = {"shoulder": "upper_arm", "elbow": "forearm", "wrist": "hand"}  # a group's last link
BASE = "base"
FLOOR_GEOM, BASE_GEOM = "floor", "base_servo"
OBSTACLE_RGBA = (0.35, 0.55, 0.85, 0.6)
TOLERATED_SLACK = 1e-4  # [m] how much closer a tolerated contact may come (sampling, solver noise)
# A point of the arm moves at most this fraction of the clearance between two checked samples
# (bounded as in `_levers`), plus one sample's own travel: samples of a slow motion are skipped,
# those of a fast one all checked.
CHECK_STEP = 0.25
# [m] beyond the chain's own lengths, how far a part (a servo case, a gripper) reaches from the
# last joint point: the largest case diagonal of the table (XM540: 0.08 m) and a margin.
PART_REACH = 0.1


class Contact(NamedTuple):
    """Two parts closer than the clearance; `distance` [m] is signed (negative: they overlap)."""

    first: str
    second: str
    distance: float

    @property
    def bodies(self) -> str:
        return f"{self.first} and {self.second}"


class Collision(NamedTuple):
    """The first configuration of a sequence that comes within the clearance, and its worst pair."""

    index: int  # into the configurations checked
    contact: Contact


def part_names(arm: ArmSpec) -> dict[str, str]:
    """Body name of each link -> the part name messages use."""
    names = {link_name(j.name): link_name(j.name) for j in arm.joints}
    for index, joint in enumerate(arm.joints):
        last_of_group = index + 1 == len(arm.joints) or arm.joints[index + 1].group != joint.group
        if last_of_group and joint.group in PART_NAMES:
            names[link_name(joint.name)] = PART_NAMES[joint.group]
    return names


def _add_obstacle(body, obstacle: Obstacle) -> None:
    geom = body.add_geom()
    geom.name = f"obstacle:{obstacle.name}"
    geom.pos = obstacle.center
    geom.rgba = OBSTACLE_RGBA
    if obstacle.shape == "sphere":
        geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
        geom.size = [obstacle.size[0], 0, 0]
    elif obstacle.shape == "cylinder":
        geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        geom.size = [obstacle.size[0], obstacle.size[1] / 2, 0]
    else:
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.size = np.asarray(obstacle.size) / 2
        geom.quat = obstacle.orientation


def checking_model(arm: ArmSpec, obstacles: Iterable[Obstacle] = (), clearance: float = DEFAULT_CLEARANCE
                   ) -> mujoco.MjModel:
    """The arm's scene model plus `obstacles` (a static body), every geom's margin `clearance` [m]."""
    spec = arm_spec(arm)
    obstacles = tuple(obstacles)
    if obstacles:
        holder = spec.worldbody.add_body()
        holder.name = "obstacles"
        for obstacle in obstacles:
            _add_obstacle(holder, obstacle)
    for geom in spec.geoms:  # in the spec: MuJoCo sizes its bounding volumes by the margin at compile
        geom.margin, geom.gap = clearance, 0.0
    return compile_spec(arm, spec)


class CollisionChecker:
    """Checks configurations (n,) or sequences (m, n) [rad] for parts within `clearance` [m]."""

    def __init__(self, arm: ArmSpec, obstacles: Iterable[Obstacle] = (), clearance: float | None = None):
        self.arm = arm
        self.obstacles = tuple(obstacles)
        self.clearance = DEFAULT_CLEARANCE if clearance is None else float(clearance)
        self.model = checking_model(arm, self.obstacles, self.clearance)
        self.data = mujoco.MjData(self.model)
        self._qpos = joint_qpos_indices(self.model, arm)
        self._levers = _levers(arm)
        links = part_names(arm)
        named = {FLOOR_GEOM: TABLE, BASE_GEOM: BASE}
        named.update({f"obstacle:{o.name}": o.name for o in self.obstacles})
        self._fixed = set(named.values())  # named after the moving part: "forearm and table"
        self._part = []
        for g in range(self.model.ngeom):
            geom_name = self.model.geom(g).name
            body_name = self.model.body(self.model.geom_bodyid[g]).name
            self._part.append(named.get(geom_name) or links.get(body_name) or geom_name or body_name)

    def _check_shape(self, angles: np.ndarray) -> None:
        if angles.shape[-1] != len(self.arm.joints):
            raise ShapeError(f"angles: expected shape (..., {len(self.arm.joints)}) for arm {self.arm.name}, "
                             f"got {angles.shape}")

    def _detect(self, q: np.ndarray) -> bool:
        """Kinematics and collision detection at q (n,); whether any pair is within the clearance
        (MuJoCo may also return points of a pair beyond its margin, such as a capsule's far end)."""
        return next(self._within(q[None], (0,)), None) is not None

    def _within(self, q: np.ndarray, indices: Iterable[int]) -> Iterator[int]:
        """Of `indices` into the configurations q (m, n), in order, those at which some pair is
        within the clearance; each detection's contacts are in `data` when its index is yielded.
        The loop every check runs (~3 µs a detection, two thirds of it MuJoCo's): locals only, and
        the contact array read only when MuJoCo found a contact."""
        model, data, clearance = self.model, self.data, self.clearance
        qpos, kinematics, collision = data.qpos, mujoco.mj_kinematics, mujoco.mj_collision
        rows = np.zeros((len(q), model.nq))
        rows[:, self._qpos] = q
        for index in indices:
            qpos[:] = rows[index]
            kinematics(model, data)
            collision(model, data)
            if data.ncon and np.any(data.contact.dist < clearance):
                yield index

    def _contacts(self) -> list[Contact]:
        """The pairs of the last detection within the clearance, one entry per pair, closest first."""
        found: dict[tuple[str, str], float] = {}
        contacts = self.data.contact
        for dist, (g1, g2) in zip(contacts.dist.tolist(), contacts.geom.tolist()):
            if not dist < self.clearance:
                continue
            pair = tuple(sorted((self._part[g1], self._part[g2]), key=lambda p: (p in self._fixed, p)))
            found[pair] = min(found.get(pair, np.inf), dist)
        return sorted((Contact(a, b, d) for (a, b), d in found.items()), key=lambda c: c.distance)

    def contacts(self, angles) -> list[Contact]:
        """Every pair of parts within the clearance at one configuration (n,) [rad], closest first."""
        q = np.asarray(angles, dtype=float)
        self._check_shape(q)
        if q.ndim != 1:
            raise ShapeError(f"angles: expected one configuration ({len(self.arm.joints)},), got {q.shape}")
        self._detect(q)
        return self._contacts()

    def first_collision(self, angles, tolerated: Iterable[Contact] = ()) -> Collision | None:
        """The first configuration of `angles` (m, n) [rad] within the clearance, with its closest
        pair; None when all are clear. `tolerated`: contacts the sequence starts in (an arm resting
        on the table), allowed until the pair first clears, as long as it gets no closer (0.1 mm).
        Cost: one detection per sample where the arm has moved CHECK_STEP of the clearance since the
        last checked one (and the first and last samples): a stationary hold costs one, a slow
        motion few."""
        q = np.asarray(angles, dtype=float)
        self._check_shape(q)
        if q.ndim != 2:
            raise ShapeError(f"angles: expected a sequence of configurations (m, {len(self.arm.joints)}), "
                             f"got {q.shape}")
        allowed = {(c.first, c.second): c.distance - TOLERATED_SLACK for c in tolerated}
        due = self._due(q).tolist()
        looked = 0
        while allowed and looked < len(due):  # a tolerated pair: every checked sample looked at until it clears
            index, looked = due[looked], looked + 1
            self._detect(q[index])
            if (bad := self._untolerated(allowed)) is not None:
                return Collision(index, bad)
        for index in self._within(q, due[looked:]):
            if (bad := self._untolerated(allowed)) is not None:
                return Collision(index, bad)
        return None

    def _untolerated(self, allowed: dict[tuple[str, str], float]) -> Contact | None:
        """The closest pair of the last detection that `allowed` (pair -> the closest it may come
        [m]) does not tolerate; a pair no longer within the clearance leaves `allowed` for good."""
        contacts = self._contacts()
        pairs = {(c.first, c.second) for c in contacts}
        for cleared in [pair for pair in allowed if pair not in pairs]:
            del allowed[cleared]
        return next((c for c in contacts if c.distance < allowed.get((c.first, c.second), np.inf)), None)

    def _due(self, q: np.ndarray) -> np.ndarray:
        """Indices of the samples (m, n) to check: the first, the last, and each where the bound
        on how far any point has moved since the last checked one passes CHECK_STEP x clearance."""
        travel = np.zeros(len(q))
        travel[1:] = np.cumsum(np.abs(np.diff(q, axis=0)) @ self._levers)
        steps = np.floor(travel / (CHECK_STEP * self.clearance)) if self.clearance > 0 else np.arange(len(q))
        due = np.ones(len(q), dtype=bool)
        due[1:] = steps[1:] > steps[:-1]
        due[0] = due[-1] = True
        return np.flatnonzero(due)

    def describe(self, contact: Contact) -> str:
        """ "forearm and table overlap by 12.3 mm (clearance 5.0 mm)" or "... come within 3.2 mm,
        inside the clearance 5.0 mm"."""
        clearance = self.clearance * 1e3
        if contact.distance < 0:
            return f"{contact.bodies} overlap by {-contact.distance * 1e3:.1f} mm (clearance {clearance:.1f} mm)"
        return f"{contact.bodies} come within {contact.distance * 1e3:.1f} mm, inside the clearance {clearance:.1f} mm"


def _levers(arm: ArmSpec) -> np.ndarray:
    """(n,) [m] for each joint, a bound on how far from its axis a point it moves can be: the
    lengths of the chain beyond it and the tool, plus PART_REACH. A turn of dθ moves no point
    more than lever · dθ, and a motion Σ lever_j · |dθ_j| (the triangle inequality)."""
    lengths = [float(np.linalg.norm(joint.origin)) for joint in arm.joints[1:]] + [float(np.linalg.norm(arm.tool))]
    return np.cumsum(lengths[::-1])[::-1] + PART_REACH
