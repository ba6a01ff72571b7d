"""Orientation paths: armctl's C0, C1 and C2 curves beside scipy and numpy-quaternion in one run.

20 keyframes (seeded) sampled at 10 000 times, each case timed with its peers interleaved:

- C0: `OrientationPath(interpolation="slerp").orientation` beside numpy-quaternion's
  ``slerp_vectorized`` after the same searchsorted segment lookup, and scipy's ``Slerp``;
- C1: ``"c1"`` beside numpy-quaternion's ``squad`` (another C1 curve, the same work);
- C2: ``"c2"`` beside scipy's ``RotationSpline`` (the same curve): orientation alone, and
  orientation + angular velocity + acceleration (scipy: orders 0, 1 and 2);
- construction of each path, beside RotationSpline's and Slerp's (reported, no target).

Targets: C0 orientation ≥ 2 × numpy-quaternion; C2 evaluation (both cases) ≥ 2 ×
RotationSpline. Rates are samples/s (constructions/s); "armctl ×" = armctl's rate / the
peer's. ``python -m bench.curves_speed [--quick]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from armctl import rotation
from armctl.trajectory.paths import OrientationPath
from bench import Row, best_seconds, format_table, write_results

KEYFRAMES = 20
TARGET = 2.0  # × the peer, for the cases in _TARGETS
_TARGETS = {("C0 orientation", "numpy-quaternion slerp_vectorized"),
            ("C2 orientation", "scipy RotationSpline"),
            ("C2 orientation+ω+α", "scipy RotationSpline")}
_INTERPOLATIONS = {"C0": "slerp", "C1": "c1", "C2": "c2"}


def keyframes(seed: int = 2026) -> tuple[np.ndarray, np.ndarray]:
    """Times (20,) [s] from 0 with steps in [0.5, 1.5] and canonicalized random quaternions (20, 4)."""
    rng = np.random.default_rng(seed)
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, KEYFRAMES - 1))])
    return times, rotation.canonicalize(rotation.normalize(rng.normal(size=(KEYFRAMES, 4))))


def _cases(times: np.ndarray, q: np.ndarray, t: np.ndarray) -> dict[str, dict[str, object]]:
    """{case: {implementation: callable}}, armctl first in each case."""
    import quaternion  # numpy-quaternion; registers np.slerp_vectorized
    from scipy.spatial.transform import Rotation, RotationSpline, Slerp

    paths = {name: OrientationPath(times, q, interpolation=kind) for name, kind in _INTERPOLATIONS.items()}
    as_quat = quaternion.as_quat_array(q)
    keys = Rotation.from_quat(q[:, [1, 2, 3, 0]])  # scipy orders (x, y, z, w)
    slerp, spline = Slerp(times, keys), RotationSpline(times, keys)

    def segment_slerp():
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
        return np.slerp_vectorized(as_quat[k], as_quat[k + 1], (t - times[k]) / (times[k + 1] - times[k]))

    cases = {
        "C0 orientation": {"armctl slerp": lambda: paths["C0"].orientation(t),
                           "numpy-quaternion slerp_vectorized": segment_slerp, "scipy Slerp": lambda: slerp(t)},
        "C1 orientation": {"armctl c1": lambda: paths["C1"].orientation(t),
                           "numpy-quaternion squad": lambda: quaternion.squad(as_quat, times, t)},
        "C2 orientation": {"armctl c2": lambda: paths["C2"].orientation(t), "scipy RotationSpline": lambda: spline(t)},
        "C2 orientation+ω+α": {"armctl c2": lambda: paths["C2"].evaluate(t),
                               "scipy RotationSpline": lambda: (spline(t), spline(t, 1), spline(t, 2))},
    }
    for name in ("C0", "C1"):
        cases[f"{name} orientation+ω+α"] = {f"armctl {_INTERPOLATIONS[name]}": lambda p=paths[name]: p.evaluate(t)}
    cases["construction"] = {f"armctl {kind}": lambda kind=kind: OrientationPath(times, q, interpolation=kind)
                             for kind in _INTERPOLATIONS.values()}
    cases["construction"].update({"scipy RotationSpline": lambda: RotationSpline(times, keys),
                                  "scipy Slerp": lambda: Slerp(times, keys)})
    return cases


def measure(samples: int, repeat: int) -> list[Row]:
    """Rows for wall time and, marked "(CPU time)", for this process's CPU time."""
    times, q = keyframes()
    t = np.linspace(times[0], times[-1], samples)
    rows = []
    for case, calls in _cases(times, q, t).items():
        timings = best_seconds(calls, repeat=repeat)
        for clock, suffix in (("wall", ""), ("cpu", " (CPU time)")):
            seconds = {name: getattr(timing, clock) for name, timing in timings.items()}
            if case == "construction":
                rows += [Row(case, name, 1.0 / s, "constructions/s" + suffix,
                             s / seconds["armctl c2"] if name == "scipy RotationSpline" else None,
                             f"{KEYFRAMES} keyframes" + ("; ratio vs armctl c2" if name == "scipy RotationSpline"
                                                         else ""))
                         for name, s in seconds.items()]
                continue
            first, ours = next(iter(seconds.items()))  # armctl's, listed first in each case
            rows += [Row(case, name, samples / s, "samples/s" + suffix, None if name == first else s / ours,
                         f"{KEYFRAMES} keyframes, {samples:,} t")
                     for name, s in seconds.items()]
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.curves_speed", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="1 000 sample times, 3 repeats")
    args = parser.parse_args(argv)
    samples, repeat = (1_000, 3) if args.quick else (10_000, 7)
    rows = measure(samples, repeat)
    targets = {f"{r.case} vs {r.implementation}{r.unit[len('samples/s'):]}":
               {"target": TARGET, "measured": r.ratio, "met": r.ratio >= TARGET}
               for r in rows if (r.case, r.implementation) in _TARGETS}
    print(format_table("orientation paths: armctl beside numpy-quaternion and scipy "
                       "(armctl × = armctl's rate / peer's)", rows))
    for name, target in targets.items():
        print(f"target {name}: {target['measured']:.3g} (target ≥ {target['target']:g}) "
              f"{'met' if target['met'] else 'NOT met'}")
    path = write_results("curves_speed", rows, quick=args.quick, targets=targets)
    print(f"wrote {path}")
    return 0 if all(t["met"] for t in targets.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
