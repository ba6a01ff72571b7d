"""`armctl move JOINT=ANGLE ... | --pose NAME`: jog joints from where the arm is, through the planner.

The move is planned from the present angles (limits, speeds, collisions) and run by the same path
as `armctl run` (`run.execute`: the control loop, its safe stop, the summary, `--log`). Angles are
in the arm file's units; joints not named keep their angle. In simulation (no --port) the arm
starts at its `home` pose. Torque stays on at the end unless --release.
"""

from __future__ import annotations

import math

import numpy as np

from armctl.cli import viewing
from armctl.cli.common import load_arm_option, report, says_when_compiling, setup_logging
from armctl.cli.run import add_execution_arguments, check_options, execute, pose_waypoint
from armctl.config.arm import check_within
from armctl.errors import ArmctlError, InputError

NAME = "move"
HELP = ("move joints to angles (JOINT=ANGLE, in the arm file's units) or to a named pose, from where the arm is, "
        "through the planner: in simulation by default, on servos with --port")


def add_arguments(parser) -> None:
    parser.add_argument("targets", nargs="*", metavar="JOINT=ANGLE",
                        help="a joint and its angle in the arm file's units; joints not named keep theirs")
    parser.add_argument("--arm", required=True, help="arm file or preset")
    parser.add_argument("--pose", metavar="NAME", help="go to this pose of the arm file (home, rest, ...)")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="take this many seconds (default: as fast as 80 %% of the joint limits allow)")
    parser.add_argument("--release", action="store_true", help="torque off at the end (default: it stays on)")
    add_execution_arguments(parser)


def goal(spec, targets: list[str], pose: str | None) -> dict[str, float]:
    """Joint -> angle [rad] from JOINT=ANGLE items (arm file units) or a pose; InputError naming the item."""
    if bool(targets) == bool(pose):
        raise InputError("give JOINT=ANGLE ... or --pose NAME (one of the two)")
    if pose:
        return pose_waypoint(spec, pose, 0, "--pose").joints.angles
    unit, angles = spec.units, {}
    for item in targets:
        joint, _, value = item.partition("=")
        if joint not in spec.joint_names:
            raise InputError(f"{item}: expected JOINT=ANGLE with JOINT one of {', '.join(spec.joint_names)}")
        try:
            angle = float(value) * unit.radians
        except ValueError:
            angle = math.nan
        if not math.isfinite(angle):
            raise InputError(f"{item}: expected JOINT=ANGLE with ANGLE a number of {unit.name}")
        try:
            check_within(angle, spec.joint(joint).limits, unit)
        except ValueError as e:
            raise InputError(f"{item}: {e}") from None
        angles[joint] = angle
    return angles


@says_when_compiling
def run(args) -> int:
    from armctl.config.waypoints import JointPins, Waypoint
    from armctl.kinematics.arm import Arm
    from armctl.planning.planner import plan

    setup_logging(args.verbose)
    viewing.use_offscreen_gl(args)  # before MuJoCo is imported (planning imports it)
    try:
        check_options(args)
        if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
            raise InputError(f"--duration {args.duration:g}: expected a positive number of seconds")
        spec = load_arm_option(args.arm)
        angles = goal(spec, args.targets, args.pose)
        arm = Arm.from_config(spec)
    except ArmctlError as e:
        return report(e)

    def from_present(present: np.ndarray):
        target = Waypoint(0, f"pose {args.pose}" if args.pose else "move", None, joints=JointPins(angles),
                          duration=args.duration)
        return plan([target], arm, start=present)  # a lead-in from the present angles, then the target held

    title = f"move to {args.pose}" if args.pose else "move " + " ".join(args.targets)
    return execute(args, spec, arm, from_present, title, torque_off=args.release)

