"""`armctl check FILE...`: validate arm and waypoint files, every problem as `file:line: message`."""

from __future__ import annotations

import sys
from pathlib import Path

from armctl.cli.common import says_when_compiling, EXIT_BAD_INPUT, EXIT_OK, find_waypoints, load_job, setup_logging
from armctl.config.arm_file import load_arm
from armctl.config.yaml_reader import read_yaml
from armctl.config.yamltree import Node
from armctl.errors import ArmctlError, ConfigError

NAME = "check"
HELP = "validate arm and waypoint files; waypoint files are also planned against their arm"


def add_arguments(parser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE", help="arm files and waypoint files")
    parser.add_argument("--arm", help="arm file or preset for the waypoint files (overrides their `arm:`)")


def _kind(path: Path) -> str:
    """'waypoints' or 'arm', from the file's top-level keys (arm files have `joints`)."""
    root = read_yaml(path)
    keys = {Node(k).value for k, _ in root.yaml.value} if root.is_mapping else set()  # None: not a scalar
    return "waypoints" if "waypoints" in keys or "joints" not in keys else "arm"


def check_file(name: str, arm_override: str | None = None) -> list[str]:
    """Every problem of one file as `file:line: message` lines; [] when it is good."""
    from armctl.kinematics.arm import Arm
    from armctl.planning.planner import plan

    try:
        path = find_waypoints(name)
        if _kind(path) == "arm":
            _check_arm(load_arm(path))
            return []
        job, spec = load_job(str(path), arm_override)
        plan(job, Arm.from_config(spec))
        return []
    except ConfigError as e:
        return [str(p) for p in e.problems]
    except ArmctlError as e:
        return str(e).splitlines()


def _check_arm(spec) -> None:
    """What a run builds from an arm file beyond reading it: the kinematics, the simulation's
    MuJoCo model and the collision check's (raises ArmctlError naming the file)."""
    from armctl.kinematics.arm import Arm
    from armctl.planning.planner import collision_checker
    from armctl.scene.model import build_model

    arm = Arm.from_config(spec)
    build_model(spec)
    collision_checker(arm, spec.obstacles, spec.clearance)


@says_when_compiling
def run(args) -> int:
    setup_logging()
    bad = 0
    for name in args.files:
        problems = check_file(name, args.arm)
        for line in problems:
            print(line, file=sys.stderr)
        if problems:
            bad += 1
        else:
            print(f"{name}: ok")
    return EXIT_BAD_INPUT if bad else EXIT_OK
