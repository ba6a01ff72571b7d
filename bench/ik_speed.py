"""IK speed and success: armctl's closed forms beside ikpy's numerical IK, same arm, same targets.

Per preset, in one run:
- ``position``: tool-position IK. armctl `Arm.ik_position` and ikpy `Chain.inverse_kinematics`
  get the same reachable targets (FK of random in-limit configurations) and the same random
  start (armctl: `previous`; ikpy: `initial_position`). Per solve: mean time, success rate
  (error <= 1e-6 m and within limits; ikpy's own bounds are the joint limits) and the median
  and worst final error.
  Also: armctl from a start near the solution (0.05 rad noise: the controller's case, no
  search), and many random targets in one batched call (per batch sample).
- ``orientation``: `Arm.ik` of every group's orientation, one sample per call (per solve) and a
  whole slerp path in one call (per batch sample, with branch continuity).
- ``fk``: `Arm.fk` of one configuration per call (the controller's per-tick cost).
Targets: <= 20 µs per single solve, >= 1 000 000 batched samples/s, 100 % success.
Times are CPU time of this process (best of 3 for armctl, the sum over targets for ikpy), so
a busy shared machine distorts them less than wall time.

Run from the repository root: ``python -m bench.ik_speed [--targets N] [--batch N]``.
Prints a table and writes bench/results/ik_speed.json.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

import numpy as np

from armctl import rotation
from armctl.errors import ArmctlError
from armctl.kinematics.arm import Arm
from bench import best_seconds, write_results

PRESETS = ("armctl-4", "armctl-6", "openmanipulator-x")
SUCCESS = 1e-6  # [m] final error that counts as reached
SINGLE_TARGET = 20e-6  # [s] per single solve
BATCH_TARGET = 1_000_000  # samples/s


def ikpy_chain(arm: Arm):
    """The same kinematic chain for ikpy: one revolute link per joint, the tool as a fixed link."""
    from ikpy.chain import Chain
    from ikpy.link import OriginLink, URDFLink

    links = [OriginLink()]
    for joint in arm.joints:
        links.append(URDFLink(name=joint.name, origin_translation=np.array(joint.origin),
                              origin_orientation=np.zeros(3), rotation=np.array(joint.axis),
                              bounds=joint.limits))
    links.append(URDFLink(name="tool", origin_translation=np.array(arm.tool), origin_orientation=np.zeros(3),
                          joint_type="fixed"))
    return Chain(links, active_links_mask=[False] + [True] * arm.n + [False])


def _summary(seconds: float, errors: np.ndarray, ok: np.ndarray) -> dict:
    finite = errors[np.isfinite(errors)]
    return {"us_per_solve": round(seconds * 1e6, 2), "success_rate": round(float(np.mean(ok)), 4),
            "median_error_m": float(np.median(finite)) if finite.size else None,
            "max_error_m": float(np.max(finite)) if finite.size else None}


def _solve_all(arm: Arm, points: np.ndarray, starts: np.ndarray) -> list:
    solutions = []
    for point, previous in zip(points, starts):
        try:
            solutions.append(arm.ik_position(point, previous))
        except ArmctlError:
            solutions.append(None)
    return solutions


def armctl_position(arm: Arm, points: np.ndarray, starts: np.ndarray) -> dict:
    seconds = best_seconds({"armctl": lambda: _solve_all(arm, points, starts)}, repeat=3, min_seconds=0.0)
    errors = np.full(len(points), np.inf)
    for k, angles in enumerate(_solve_all(arm, points, starts)):
        if angles is not None:
            errors[k] = np.linalg.norm(arm.fk(angles).tool_position - points[k])
    return _summary(seconds["armctl"].cpu / len(points), errors, errors <= SUCCESS)


def armctl_position_batch(arm: Arm, points: np.ndarray, starts: np.ndarray) -> dict:
    """All targets in one `ik_position` call (each from its own start)."""
    seconds = best_seconds({"armctl": lambda: arm.ik_position(points, starts)}, repeat=3,
                           min_seconds=0.0)["armctl"].cpu
    error = np.linalg.norm(arm.fk(arm.ik_position(points, starts)).tool_position - points, axis=-1)
    return {"samples": len(points), "samples_per_s": round(len(points) / seconds),
            "us_per_sample": round(seconds / len(points) * 1e6, 3), "max_error_m": float(np.max(error))}


def ikpy_position(arm: Arm, points: np.ndarray, starts: np.ndarray) -> dict:
    chain = ikpy_chain(arm)
    errors, within = np.full(len(points), np.inf), np.zeros(len(points), bool)
    seconds = 0.0
    for k, (point, previous) in enumerate(zip(points, starts)):
        initial = np.concatenate([[0.0], previous, [0.0]])
        begin = time.process_time()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            full = chain.inverse_kinematics(point, initial_position=initial)
        seconds += time.process_time() - begin
        angles = full[1:-1]
        errors[k] = np.linalg.norm(arm.fk(angles).tool_position - point)
        within[k] = np.all((angles >= arm.lower - 1e-9) & (angles <= arm.upper + 1e-9))
    return _summary(seconds / len(points), errors, (errors <= SUCCESS) & within)


def orientation_single(arm: Arm, angles: np.ndarray) -> dict:
    asked = arm.group_orientations(angles)
    requests = [{g: q[k] for g, q in asked.items()} for k in range(len(angles))]

    def solve_all():
        return [arm.ik(request, angles[k]).angles for k, request in enumerate(requests)]

    seconds = best_seconds({"armctl": solve_all}, repeat=3, min_seconds=0.0)["armctl"].cpu / len(angles)
    reached = arm.group_orientations(np.array(solve_all()))
    gap = max(float(np.max(rotation.angle_between(asked[g], reached[g]))) for g in asked)
    return {"us_per_solve": round(seconds * 1e6, 2), "max_orientation_error_rad": gap}


def fk_single(arm: Arm, angles: np.ndarray) -> dict:
    seconds = best_seconds({"armctl": lambda: [arm.fk(a) for a in angles]}, repeat=3, min_seconds=0.0)
    return {"us_per_call": round(seconds["armctl"].cpu / len(angles) * 1e6, 2)}


def orientation_batch(arm: Arm, rng: np.random.Generator, samples: int) -> dict:
    """A slerp path through 5 keyframes near rest, every group, one call."""
    keys = rng.uniform(0.5 * arm.lower, 0.5 * arm.upper, size=(5, arm.n))
    frames = arm.group_orientations(keys)
    t = np.linspace(0.0, 1.0, samples // 4)
    path = {g: np.concatenate([rotation.slerp(q[i], q[i + 1], t) for i in range(4)]) for g, q in frames.items()}
    seconds = best_seconds({"armctl": lambda: arm.ik(path, keys[0], check_limits=False)}, repeat=3,
                           min_seconds=0.0)["armctl"].cpu
    solution = arm.ik(path, keys[0], check_limits=False)
    n = len(t) * 4
    return {"samples": n, "samples_per_s": round(n / seconds), "us_per_sample": round(seconds / n * 1e6, 3),
            "max_step_rad": float(np.max(np.abs(np.diff(solution.angles, axis=0))))}


def _print(rows: list[dict]) -> None:
    print(f"{'preset':<19}{'IK':<22}{'µs/solve':>10}{'success':>9}{'median err [m]':>16}{'samples/s':>12}")
    for r in rows:
        for label, key in (("position armctl", "position_armctl"), ("position ikpy", "position_ikpy"),
                           ("position armctl, near", "position_armctl_near_start")):
            s = r[key]
            median = f"{s['median_error_m']:.1e}" if s["median_error_m"] is not None else "-"
            print(f"{r['preset']:<19}{label:<22}{s['us_per_solve']:>10.1f}{s['success_rate']:>9.0%}{median:>16}")
        many = r["position_armctl_batch"]
        print(f"{r['preset']:<19}{'position batch':<22}{many['us_per_sample']:>10.3f}{'':>9}"
              f"{many['max_error_m']:>16.1e}{many['samples_per_s']:>12,}")
        single, batch = r["orientation_single"], r["orientation_batch"]
        print(f"{r['preset']:<19}{'orientation single':<22}{single['us_per_solve']:>10.1f}{'':>9}"
              f"{single['max_orientation_error_rad']:>16.1e}")
        print(f"{r['preset']:<19}{'orientation batch':<22}{batch['us_per_sample']:>10.3f}{'':>9}{'':>16}"
              f"{batch['samples_per_s']:>12,}")
        print(f"{r['preset']:<19}{'fk single':<22}{r['fk_single']['us_per_call']:>10.1f}")
        print(f"{'':<19}{'ikpy / armctl time':<22}{r['ikpy_over_armctl_time']:>10.1f}x")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.ik_speed", description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=100, help="position targets per preset (ikpy: ~10 ms each)")
    parser.add_argument("--batch", type=int, default=400_000, help="samples in the batched orientation path")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="2 targets, 10 000 batch samples")
    args = parser.parse_args(argv)
    if args.quick:
        args.targets, args.batch = 2, 10_000
    rng = np.random.default_rng(args.seed)
    rows = []
    for name in PRESETS:
        arm = Arm.from_config(name)
        configurations = rng.uniform(arm.lower, arm.upper, size=(args.targets, arm.n))
        points = arm.fk(configurations).tool_position
        starts = rng.uniform(arm.lower, arm.upper, size=(args.targets, arm.n))
        near = np.clip(configurations + rng.normal(scale=0.05, size=configurations.shape), arm.lower, arm.upper)
        many = rng.uniform(arm.lower, arm.upper, size=(args.targets * 20, arm.n))
        row = {"preset": name, "joints": arm.n,
               "position_armctl": armctl_position(arm, points, starts),
               "position_armctl_near_start": armctl_position(arm, points, near),
               "position_armctl_batch": armctl_position_batch(arm, arm.fk(many).tool_position,
                                                              rng.uniform(arm.lower, arm.upper, size=many.shape)),
               "position_ikpy": ikpy_position(arm, points, starts),
               "orientation_single": orientation_single(arm, configurations),
               "orientation_batch": orientation_batch(arm, rng, args.batch),
               "fk_single": fk_single(arm, configurations)}
        row["ikpy_over_armctl_time"] = round(row["position_ikpy"]["us_per_solve"]
                                             / row["position_armctl"]["us_per_solve"], 2)
        rows.append(row)
    import ikpy

    single = SINGLE_TARGET * 1e6
    met = {  # each target on every preset
        "success 100% from a random start": all(r["position_armctl"]["success_rate"] == 1.0 for r in rows),
        f"orientation single solve <= {single:g} µs": all(r["orientation_single"]["us_per_solve"] <= single
                                                         for r in rows),
        f"position single solve, near start, <= {single:g} µs": all(
            r["position_armctl_near_start"]["us_per_solve"] <= single for r in rows),
        f"position single solve, random start, <= {single:g} µs": all(
            r["position_armctl"]["us_per_solve"] <= single for r in rows),
        f"batched path >= {BATCH_TARGET:,} samples/s": all(r["orientation_batch"]["samples_per_s"] >= BATCH_TARGET
                                                          for r in rows)}
    _print(rows)
    for target, ok in met.items():
        print(f"target {target}: {'met' if ok else 'MISSED'}")
    print(f"(success: error <= {SUCCESS:g} m and within limits; load average {[round(x, 2) for x in os.getloadavg()]})")
    path = write_results("ik_speed", rows, quick=args.quick, targets=args.targets, success_error_m=SUCCESS,
                         single_target_us=single, batch_target_samples_per_s=BATCH_TARGET,
                         ikpy=ikpy.__version__, load_average=list(os.getloadavg()), targets_met=met)
    print(f"wrote {path}")
    return 0 if all(met.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
