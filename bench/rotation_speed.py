"""Slerp speed and accuracy: armctl beside scipy (Slerp) and numpy-quaternion in one run.

Cases: (a) 1 000 000 independent pairs, one t each; (b) one pair at 1 000 t; and the
accuracy row: the largest error [rad, 3-D rotation angle] against a 50-digit mpmath
reference on near-identical pairs (1e-15…1e-9 rad apart), near-half-turn pairs (3-D
angle within 1e-9 of π) and near-antipodal quaternions (q1 ≈ -q0).

Targets: (a) ≥ 1.5 × numpy-quaternion's ``slerp_vectorized``; accuracy ≤ 1e-15 rad.
``reference_slerp`` / ``reference_error`` are also the reference of tests/rotation/test_rotation.py.
"""

from __future__ import annotations

import argparse

import numpy as np

from armctl import rotation
from bench import Row, best_seconds, format_table, write_results

SPEED_TARGET = 1.5       # × numpy-quaternion slerp_vectorized, case (a)
ACCURACY_TARGET = 1e-15  # [rad]
DIGITS = 50


def reference_slerp(q0, q1, t, *, shortest: bool = True, digits: int = DIGITS) -> np.ndarray:
    """Slerp of the float inputs (n, 4), t (n,), in `digits`-digit arithmetic.

    Returns an (n, 4) object array of mpmath numbers. Ω = 2 atan2(|u0 - u1|, |u0 + u1|)
    of the unit inputs (u1 negated when the dot product is negative, if `shortest`).
    """
    import mpmath

    q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    t = np.broadcast_to(np.asarray(t, dtype=float), q0.shape[:-1])
    out = np.empty(q0.shape, dtype=object)
    with mpmath.workdps(digits):
        for i in range(q0.shape[0]):
            a, b = [mpmath.mpf(x) for x in q0[i]], [mpmath.mpf(x) for x in q1[i]]
            na, nb = mpmath.sqrt(sum(x * x for x in a)), mpmath.sqrt(sum(x * x for x in b))
            a, b = [x / na for x in a], [x / nb for x in b]
            if shortest and sum(x * y for x, y in zip(a, b)) < 0:
                b = [-x for x in b]
            omega = 2 * mpmath.atan2(mpmath.sqrt(sum((x - y) ** 2 for x, y in zip(a, b))),
                                     mpmath.sqrt(sum((x + y) ** 2 for x, y in zip(a, b))))
            ti = mpmath.mpf(t[i])
            if omega == 0:
                c0, c1 = 1 - ti, ti
            else:
                c0, c1 = mpmath.sin((1 - ti) * omega) / mpmath.sin(omega), mpmath.sin(ti * omega) / mpmath.sin(omega)
            out[i] = [c0 * x + c1 * y for x, y in zip(a, b)]
    return out


def reference_error(q, reference, *, digits: int = DIGITS) -> np.ndarray:
    """3-D rotation angle [rad] (n,) from float quaternions q (n, 4) to `reference_slerp` output."""
    import mpmath

    q = np.asarray(q, dtype=float)
    errors = np.empty(q.shape[0])
    with mpmath.workdps(digits):
        for i in range(q.shape[0]):
            a = [mpmath.mpf(x) for x in q[i]]
            minus = mpmath.sqrt(sum((x - y) ** 2 for x, y in zip(a, reference[i])))
            plus = mpmath.sqrt(sum((x + y) ** 2 for x, y in zip(a, reference[i])))
            errors[i] = float(4 * mpmath.atan2(min(minus, plus), max(minus, plus)))
    return errors


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _hard_pairs(rng: np.random.Generator, n: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Pairs that are hard for slerp numerics, each (q0 (n, 4), q1 (n, 4))."""
    q0 = _unit(rng, n)
    axes = rng.normal(size=(n, 3))
    tiny = 10.0 ** rng.uniform(-15, -9, size=n)
    near_pi = np.pi - 10.0 ** rng.uniform(-12, -9, size=n) * rng.choice([-1.0, 1.0], size=n)
    return {
        "near-identical (1e-15…1e-9 rad)": (q0, rotation.qmul(q0, rotation.from_axis_angle(axes, tiny))),
        "near half turn (π ± 1e-12…1e-9)": (q0, rotation.qmul(q0, rotation.from_axis_angle(axes, near_pi))),
        "near-antipodal (q1 ≈ -q0)": (q0, -rotation.qmul(q0, rotation.from_axis_angle(axes, tiny))),
    }


def _peers():
    """(numpy-quaternion module, its slerp_vectorized ufunc, scipy Rotation, scipy Slerp)."""
    import quaternion  # numpy-quaternion registers np.slerp_vectorized when imported
    from scipy.spatial.transform import Rotation, Slerp

    return quaternion, np.slerp_vectorized, Rotation, Slerp


def speed_rows(n_pairs: int, n_times: int, repeat: int, rng: np.random.Generator) -> list[Row]:
    quaternion, slerp_vectorized, Rotation, Slerp = _peers()
    rows = []
    # (a) independent pairs, one t each; peers get their native input types, built untimed
    q0, q1, t = _unit(rng, n_pairs), _unit(rng, n_pairs), rng.uniform(size=n_pairs)
    a, b = quaternion.as_quat_array(q0), quaternion.as_quat_array(q1)
    keys = Rotation.from_quat(np.stack([q0, q1], axis=1).reshape(-1, 4), scalar_first=True)
    key_times = np.arange(2.0 * n_pairs)
    at = 2.0 * np.arange(n_pairs) + t  # pair i is the segment from key 2i to key 2i+1
    calls = {
        "armctl slerp": lambda: rotation.slerp(q0, q1, t),
        "numpy-quaternion slerp_vectorized": lambda: slerp_vectorized(a, b, t),
        "numpy-quaternion slerp": lambda: quaternion.slerp(a, b, 0.0, 1.0, t),
        "scipy Slerp (keys 2i, 2i+1)": lambda: Slerp(key_times, keys)(at),
    }
    rows += _rate_rows(f"(a) {n_pairs:,} pairs, one t each", calls, n_pairs, repeat)
    # (b) one pair at many t
    p0, p1, ts = q0[0], q1[0], np.linspace(0.0, 1.0, n_times)
    pa, pb = quaternion.as_quat_array(p0), quaternion.as_quat_array(p1)
    pair = Rotation.from_quat(np.stack([p0, p1]), scalar_first=True)
    calls = {
        "armctl slerp": lambda: rotation.slerp(p0, p1, ts),
        "numpy-quaternion slerp_vectorized": lambda: slerp_vectorized(pa, pb, ts),
        "numpy-quaternion slerp": lambda: quaternion.slerp(pa, pb, 0.0, 1.0, ts),
        "scipy Slerp": lambda: Slerp([0.0, 1.0], pair)(ts),
    }
    rows += _rate_rows(f"(b) one pair at {n_times:,} t", calls, n_times, repeat)
    return rows


def _rate_rows(case: str, calls, count: int, repeat: int) -> list[Row]:
    """Interpolations/s of each implementation, by wall clock and by CPU time."""
    slow = {name: min(repeat, 3) for name in calls if name.startswith("scipy")}  # seconds per call
    seconds = best_seconds(calls, repeat=repeat, repeats=slow)
    ours = seconds["armctl slerp"]
    return [Row(case, name, count / getattr(timing, clock), unit,
                None if name == "armctl slerp" else getattr(timing, clock) / getattr(ours, clock))
            for clock, unit in (("wall", "interpolations/s"), ("cpu", "interpolations/s (CPU time)"))
            for name, timing in seconds.items()]


def accuracy_rows(n: int, rng: np.random.Generator) -> list[Row]:
    quaternion, slerp_vectorized, Rotation, Slerp = _peers()
    rows = []
    for label, (q0, q1) in _hard_pairs(rng, n).items():
        t = rng.uniform(size=n)
        reference = reference_slerp(q0, q1, t)
        a, b = quaternion.as_quat_array(q0), quaternion.as_quat_array(q1)
        results = {
            "armctl slerp": rotation.slerp(q0, q1, t),
            "numpy-quaternion slerp_vectorized": quaternion.as_float_array(slerp_vectorized(a, b, t)),
            "scipy Slerp": np.stack([
                Slerp([0.0, 1.0], Rotation.from_quat(np.stack([x, y]), scalar_first=True))(ti)
                .as_quat(scalar_first=True) for x, y, ti in zip(q0, q1, t)]),
        }
        errors = {name: reference_error(q, reference).max() for name, q in results.items()}
        ours = errors["armctl slerp"]
        rows += [Row(f"accuracy: {label}", name, err, "rad max error",
                     None if name == "armctl slerp" else (err / ours if ours > 0 else float("inf")),
                     f"vs {DIGITS}-digit mpmath, {n} pairs")
                 for name, err in errors.items()]
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.rotation_speed", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="100 000 pairs, fewer repeats, 50 accuracy pairs")
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    n_pairs, repeat, n_accuracy = (100_000, 3, 50) if args.quick else (1_000_000, 7, 300)
    rows = speed_rows(n_pairs, 1_000, repeat, rng) + accuracy_rows(n_accuracy, rng)
    speed = {r.unit: r.ratio for r in rows
             if r.case.startswith("(a)") and r.implementation == "numpy-quaternion slerp_vectorized"}
    worst = max(r.value for r in rows if r.case.startswith("accuracy") and r.implementation == "armctl slerp")
    targets = {f"speed (a) vs slerp_vectorized, {unit}": {"target": SPEED_TARGET, "measured": ratio,
                                                         "met": ratio >= SPEED_TARGET}
               for unit, ratio in speed.items()}
    targets["accuracy [rad]"] = {"target": ACCURACY_TARGET, "measured": worst, "met": worst <= ACCURACY_TARGET}
    print(format_table("slerp: armctl beside numpy-quaternion and scipy (armctl × = armctl's rate / peer's; "
                       "for errors, peer's error / armctl's)", rows))
    for name, target in targets.items():
        print(f"target {name}: {target['measured']:.3g} (target {target['target']:g}) "
              f"{'met' if target['met'] else 'NOT met'}")
    path = write_results("rotation_speed", rows, quick=args.quick, targets=targets)
    print(f"wrote {path}")
    return 0 if all(t["met"] for t in targets.values()) else 1  # the CPU-time speed ratio counts too


if __name__ == "__main__":
    raise SystemExit(main())
