"""Hostile config files: every one is a ConfigError with `file:line: field: message` (exit 2 from
the CLI), never a crash, a hang or a memory blow-up; and a fuzz test over the shipped files."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from armctl.config import load_arm, load_waypoints
from armctl.config.yaml_reader import MAX_DEPTH, MAX_FILE_BYTES, MAX_NODES
from armctl.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
ARM = ROOT / "configs" / "arms" / "armctl-4.yaml"
HEAD = f"arm: {ARM}\nunits: deg\nwaypoints:\n  - name: a\n    time: 0\n    elbow: {{angle: 0}}\n"


def waypoint(**fields: str) -> str:
    """HEAD plus a second waypoint with these fields (YAML text each)."""
    return HEAD + "  - name: b\n" + "".join(f"    {key}: {value}\n" for key, value in fields.items())


def problem_of(tmp_path: Path, text: str | bytes, loader=load_waypoints) -> str:
    path = tmp_path / "file.yaml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(ConfigError) as caught:
        loader(path)
    return str(caught.value)


BOMB = "".join(f"&m{i} " + ("{a: 1}" if i == 0 else "{<<: [" + ", ".join([f"*m{i - 1}"] * 10) + "]}") + ", "
               for i in range(9))


@pytest.mark.parametrize("text, where, message", [
    (waypoint(duration="1", elbow="{angle: 1" + "0" * 400 + "}"), ":9: waypoints[1].elbow.angle",
     r"too large: 10000.*\(401 characters\) \(at most 1e\+09"),
    (HEAD + "  - name: 2001-02-30\n    duration: 1\n", ":7: waypoints[1].name",
     r"'2001-02-30' \(read as a timestamp, but not a valid one; quote it to mean text\)"),
    (waypoint(duration="!!float x"), ":8: waypoints[1].duration", r"'x' \(read as a float, but not a valid one\)"),
    (waypoint(duration="!!float ''"), ":8: waypoints[1].duration", r"'' \(read as a float"),
    (waypoint(duration="!!timestamp 2001"), ":8: waypoints[1].duration", r"'2001' \(read as a timestamp"),
    (waypoint(duration="!!bool maybe"), ":8: waypoints[1].duration", r"'maybe' \(read as a bool"),
    (waypoint(hold="1.0e+300"), ":8: waypoints[1].hold", r"too large: 1e\+300"),
    (HEAD.replace("waypoints:\n", "waypoints: " + "[" * 500 + "]" * 500 + "\nx:\n"), ":3:",
     f"nested deeper than {MAX_DEPTH} levels"),
    (HEAD + "  - &a {<<: *a, elbow: {angle: 0}}\n", ":7:", r"an alias is inside the node it names \(a recursive alias"),
    (HEAD + f"  - [{BOMB}]\n", ":7:", f"aliases or merges here add more than {MAX_NODES} nodes"),
    ("? [a]\n: 1\n" + HEAD, ":1:", "expected text keys, got a list of 1"),
    (HEAD.encode() + b"  - name: caf\xe9\n", ":7:", "not UTF-8 text: byte 0xe9 at column 14"),
    (HEAD.encode() + b"  - name: a\x00\n", ":7:", "character #x0000 is not allowed in YAML"),
    ('arm: "a/\\0.yaml"\n' + HEAD.split("\n", 1)[1], ":1: arm", "the path contains a null byte"),
])
def test_hostile_waypoint_file_is_a_config_error_with_its_line(tmp_path, text, where, message):
    said = problem_of(tmp_path, text).splitlines()
    assert any(line.startswith(f"{tmp_path / 'file.yaml'}{where}") and re.search(message, line) for line in said), said


def test_a_shallow_alias_expanding_deep_is_refused(tmp_path):
    deep = "[" * 40 + "1" + "]" * 40
    said = problem_of(tmp_path, HEAD + f"x: &d {deep}\ny: {'[' * 30}*d{']' * 30}\n")
    assert f"file.yaml:8: nested deeper than {MAX_DEPTH} levels (an alias counts as the node it names)" in said


def test_arm_file_numbers_out_of_range_are_refused_at_load(tmp_path):
    text = ARM.read_text().replace("axis: [0, 0, 1]", "axis: [0, 1.0e+308, 1.0e+308]", 1)
    said = problem_of(tmp_path, text, load_arm)
    assert re.search(r"file\.yaml:\d+: joints\[0\]\.axis\[1\]: too large: 1e\+308", said), said


@pytest.mark.parametrize("old, new, where, message", [
    ("origin: [0.03, 0, 0] ", "origin: [1.0e+9, 0, 0]", r":34: joints\[2\]\.origin",
     r"expected metres within \+-5 m per axis, got \[1e\+09, 0, 0\]"),
    ("name: armctl-4\n", "name: armctl-4\nlink_radius: 1.0e-9\n", r":8: link_radius",
     r"expected a radius in metres, 0.001 <= r <= 0.1, got 1e-09"),
])
def test_arm_geometry_the_simulation_cannot_take_is_refused_at_load(tmp_path, old, new, where, message):
    """A 1e9 m link planned and then ran into a tracking fault of 1.8e52°; a 1e-9 m link radius
    passed `check` and then MuJoCo refused the model's masses in `run`."""
    text = ARM.read_text()
    assert old in text
    said = problem_of(tmp_path, text.replace(old, new, 1), load_arm)
    assert re.search(f"file\\.yaml{where}: {message}", said), said


def test_check_of_an_arm_file_builds_what_a_run_builds(tmp_path):
    from conftest import armctl_here

    result = armctl_here("check", str(ARM))
    assert (result.returncode, result.stdout) == (0, f"{ARM}: ok\n"), result.stderr


@pytest.mark.parametrize("command, text, said", [
    ("check", "? {joints: 1}\n: 1\njoints: []\n", "file.yaml:1: expected text keys, got a mapping"),
    ("plan", HEAD.replace(f"arm: {ARM}", "arm: 1e308"),
     "file.yaml:1: arm: 1e308: no such arm file or preset; presets: armctl-4"),
    ("plan", "# no arm\n" + HEAD.split("\n", 1)[1], "file.yaml:2: arm: the file names no arm; add `arm: "),
    ("plan", HEAD.replace(f"arm: {ARM}", "arm: " + "x" * 300), "file.yaml:1: arm: xxxxx"),  # too long a file name
])
def test_the_commands_say_the_line_of_a_file_found_by_fuzzing(tmp_path, command, text, said):
    from conftest import armctl_here

    (tmp_path / "file.yaml").write_text(text)
    result = armctl_here(command, str(tmp_path / "file.yaml"))
    assert result.returncode == 2 and f"{tmp_path}/{said}" in result.stderr, result.stderr


@pytest.mark.parametrize("target, reason", [
    ("/dev/zero", "not a regular file"),
    ("{tmp}", "not a regular file"),
    ("{tmp}/nothere.yaml", "No such file or directory"),
    ("{tmp}/huge.yaml", f"larger than {MAX_FILE_BYTES // 2 ** 20} MiB"),
])
def test_unreadable_arm_file_is_said_at_the_arm_line(tmp_path, target, reason):
    (tmp_path / "huge.yaml").write_bytes(b"#" * (MAX_FILE_BYTES + 1))
    target = target.format(tmp=tmp_path)
    job = tmp_path / "job.yaml"
    job.write_text(f"units: deg\narm: {target}\n" + HEAD.split("\n", 2)[2])
    run = subprocess.run([sys.executable, "-m", "armctl", "check", str(job)], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 2, run.stderr
    assert f"{job}:2: arm: {target}: cannot read the file: {reason}" in run.stderr
    assert "Traceback" not in run.stderr


def test_an_uncaught_exception_is_exit_70_not_1():
    run = subprocess.run([sys.executable, "-c", "import sys; from armctl import cli; "
                          "import armctl.cli.check as c; c.run = lambda args: 1 / 0; "
                          "sys.exit(cli.main(['check', 'armctl-4']))"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 70, run.stderr
    assert "armctl: internal error: ZeroDivisionError" in run.stderr


# -- fuzz: mutated copies of the shipped arm and waypoint files -------------------------------

SHIPPED = sorted((ROOT / "configs").rglob("*.yaml"))
NASTY = ["", "~", "[", "]", "{", "}", ":", "- ", "&x ", "*x", "<<: ", "!!float ", "!!int x", "1e999", "-.inf",
         ".nan", "1.0e+400", "9" * 30, "5e-324", "2001-02-30", "\t", "\x00", "é", "'", '"', "#", "? ", "|", ">",
         "null", "true", "[[[[[[[[[[[[[[[[[[[[", "0x1F", "0o17", "1_000"]
# values put in place of a key's value: numbers at and past every bound, wrong shapes and types
VALUES = ["0", "-0.0", "1e-310", "1e308", "-1e308", "1e9", "1.1e9", ".inf", ".nan", "[]", "{}", "[0, 0, 0]",
          "[0, 0, 0, 0]", "[1e308, 1e308, 1e308]", "[1e160, 0, 0, 1e160]", "[.nan, 0, 0, 1]", "x" * 300, "-1", "1",
          "0.0001", "100000", "'1'", "yes", "[1, 2]", "{angle: 0}", "*x", "ZYX", "é"]


@st.composite
def mutated(draw) -> tuple[Path, str]:
    source = draw(st.sampled_from(SHIPPED))
    lines = source.read_text().splitlines(keepends=True)
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(lines) - 1))
        action = draw(st.sampled_from(["delete", "duplicate", "insert", "truncate", "replace"]))
        if action == "delete":
            del lines[i]
        elif action == "replace" and ": " in lines[i]:  # `key: value  # note` -> `key: <another value>`
            lines[i] = lines[i][:lines[i].index(": ") + 2] + draw(st.sampled_from(VALUES)) + "\n"
        elif action == "duplicate":
            lines.insert(i, lines[i])
        elif action == "truncate":
            lines[i] = lines[i][:draw(st.integers(0, len(lines[i])))]
        else:
            at = draw(st.integers(0, len(lines[i])))
            lines[i] = lines[i][:at] + draw(st.sampled_from(NASTY)) + lines[i][at:]
        if not lines:
            lines = [""]
    return source, "".join(lines)


@given(mutated())
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_fuzzed_shipped_files_load_or_say_where(tmp_path, case):
    source, text = case
    path = tmp_path / source.name
    path.write_text(text)
    loader = load_arm if source.parent.name == "arms" else load_waypoints
    try:
        loader(path)
    except ConfigError as error:
        for problem in error.problems:
            assert problem.file == str(path) or problem.file.endswith(".yaml"), problem
            assert problem.message, problem
            assert problem.line is not None or problem.message in ("the file is empty",) or problem.field, problem


def _placed(tmp_path: Path, source: Path, text: str) -> Path:
    """`text` written where `source` sits relative to the shipped arm files (configs/arms/ copied
    beside it), so that a waypoint file's `arm: ../arms/...` still names its arm; the path."""
    shutil.copytree(ROOT / "configs" / "arms", tmp_path / "arms", dirs_exist_ok=True)
    path = tmp_path / source.parent.name / source.name
    path.parent.mkdir(exist_ok=True)
    path.write_text(text)
    return path


def _said_with_lines(path: Path, stderr: str) -> list[str]:
    """The lines of `stderr` that do not say `path:LINE: ...` (warnings aside; an empty file has no line)."""
    where = re.compile(re.escape(str(path)) + r":\d+: \S")
    return [line for line in stderr.splitlines()
            if not (where.match(line) or line.startswith("armctl: warning:")
                    or line == f"{path}: the file is empty")]


@given(mutated())
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_fuzzed_shipped_files_check_and_plan_or_exit_2_with_lines(tmp_path, case):
    """What the user runs on a broken file: `armctl check` on an arm file, `armctl plan` on a
    waypoint file. Either it works (exit 0), or it is bad input (exit 2) and every line it says
    names the file and a line; never a fault (1) or an internal error (70)."""
    from conftest import armctl_here

    source, text = case
    path = _placed(tmp_path, source, text)
    command = "check" if source.parent.name == "arms" else "plan"
    result = armctl_here(command, str(path))
    assert result.returncode in (0, 2), (text, result.stderr[-2000:])
    if result.returncode == 2:
        assert not _said_with_lines(path, result.stderr), (text, result.stderr[-2000:])


def test_an_exponent_without_a_dot_is_a_number_unless_quoted(tmp_path):
    """YAML 1.1 (PyYAML) reads `5e-3` as text, YAML 1.2 and people as a number: a number where a
    number is meant; quoted, it is text as ever."""
    path = tmp_path / "file.yaml"
    text = waypoint(duration="2e0", elbow="{angle: 1e1}")
    path.write_text(text.replace("units: deg\n", "units: deg\nclearance: 5e-3\n"))
    job = load_waypoints(path)
    read = job.clearance, job.waypoints[1].duration, job.waypoints[1].groups["elbow"].angle
    assert read == (5e-3, 2.0, 10.0 * np.pi / 180)
    said = problem_of(tmp_path, waypoint(duration='"2e0"', elbow="{angle: -1e999}"))
    assert "file.yaml:8: waypoints[1].duration: expected a finite number, got '2e0'" in said, said
    assert "file.yaml:9: waypoints[1].elbow.angle: too large: '-1e999'" in said, said


def test_the_documented_bounds_are_the_code_s():
    from armctl.config.arm import MAX_OFFSET, MIN_LINK_RADIUS
    from armctl.config.waypoints import MAX_WAYPOINTS
    from armctl.config.yamltree import MAX_MAGNITUDE
    from armctl.planning.planner import MAX_DURATION
    from armctl.planning.timing import MIN_SPAN

    doc = (ROOT / "docs" / "waypoint-files.md").read_text().split("## Bounds", 1)[1]
    for shown in (f"| a file | {MAX_FILE_BYTES // 2 ** 20} MiB", f"| {MAX_DEPTH} levels", f"| {MAX_NODES:,} nodes",
                  f"| waypoints in a file | {MAX_WAYPOINTS:,} |", f"| a motion | {MAX_DURATION / 3600:g} h",
                  f"±{MAX_MAGNITUDE:.0e}".replace("+0", ""), f"±{MAX_OFFSET:g} m", f"at least {MIN_LINK_RADIUS * 1e3:g} mm",
                  f"A segment or a hold lasts at least {MIN_SPAN * 1e3:g} ms"):
        assert shown.replace(",", " ") in doc, shown


NUMBER = re.compile(r"(?<![\w.])-?\d+\.?\d*(?![\w.])")


@st.composite
def rescaled(draw) -> tuple[Path, str]:
    """A shipped file with one to three of its numbers (outside comments) scaled: mostly still valid."""
    source = draw(st.sampled_from(SHIPPED))
    lines = source.read_text().splitlines(keepends=True)
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines) - 1))
        body, hash_, note = lines[i].partition("#")
        found = list(NUMBER.finditer(body))
        if found:
            at = draw(st.sampled_from(found))
            value = float(at.group()) * draw(st.sampled_from([0.0, 0.3, 0.9, 1.1, 2.0, -1.0]))
            lines[i] = body[:at.start()] + f"{value:.4g}" + body[at.end():] + hash_ + note
    return source, "".join(lines)


@given(rescaled())
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_what_plan_accepts_runs(tmp_path, case):
    """A rescaled arm file runs a demo, a rescaled waypoint file runs on its arm: when `armctl plan`
    accepts it, `armctl run` in simulation completes it (exit 0) — never a refusal or fault after."""
    from conftest import armctl_here

    source, text = case
    path = _placed(tmp_path, source, text)
    args = (str(ROOT / "configs" / "waypoints" / "wave.yaml"), "--arm", str(path)) if source.parent.name == "arms" \
        else (str(path),)
    if source.parent.name == "arms" and "openmanipulator" in source.name:
        args = (str(ROOT / "configs" / "waypoints" / "openmanipulator-x.yaml"), "--arm", str(path))
    if armctl_here("plan", *args).returncode == 0:
        result = armctl_here("run", *args)
        assert result.returncode == 0, (text, result.stderr[-2000:])
