"""The recording and viewing options of `armctl run` and `plan`, and `armctl plot`, on the command line."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from armctl.cli import main

REPO = Path(__file__).resolve().parents[2]
INSTALL = "pip install 'armctl[viz]'"


def armctl(*args: str, cwd: Path, block: str | None = None) -> subprocess.CompletedProcess:
    """`armctl ARGS` in a subprocess; `block`: a module made unimportable first (sys.modules[name] = None),
    as if its package were not installed."""
    code = ("import sys\n" + (f"sys.modules[{block!r}] = None\n" if block else "")
            + "from armctl.cli import main\nsys.exit(main(sys.argv[1:]))")
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300,
                          cwd=cwd, env=env, stdin=subprocess.DEVNULL)


def test_run_writes_every_log_it_is_given_and_plot_reads_them(short_file):
    folder = short_file.parent
    done = armctl("run", "short.yaml", "--log", "a.csv", "--log", "a.mcap", "--rerun-save", "a.rrd", cwd=folder)
    assert done.returncode == 0, done.stderr
    for name in ("a.csv", "a.mcap", "a.rrd"):
        assert f"wrote {name} (81 cycles)" in done.stdout
    assert (folder / "a.csv").read_text().startswith("t [s],shoulder_yaw_cmd [rad],shoulder_yaw_meas [rad],")
    plotted = armctl("plot", "a.mcap", "--out", "a.png", cwd=folder)
    assert plotted.returncode == 0, plotted.stderr
    assert plotted.stdout.strip() == "wrote a.png (81 cycles)"
    assert (folder / "a.png").read_bytes()[:4] == b"\x89PNG"


def test_plan_records_and_films_the_planned_motion_without_a_backend(short_file):
    done = armctl("plan", "short.yaml", "--rerun-save", "p.rrd", "--video", "p.mp4", "--fps", "10",
                  cwd=short_file.parent)
    if done.returncode == 2 and "offscreen rendering" in done.stderr:
        pytest.skip(f"no offscreen OpenGL here: {done.stderr.strip()}")
    assert done.returncode == 0, done.stderr
    assert "wrote p.rrd (41 samples)" in done.stdout  # 0.8 s at 50 Hz, both ends
    assert "wrote p.mp4 (9 frames at 10 fps)" in done.stdout  # 0.8 s at 10 fps, both ends


@pytest.mark.parametrize("block, args, needs", [
    ("mcap", ["run", "short.yaml", "--log", "x.mcap"], "--log x.mcap needs mcap"),
    ("rerun", ["plan", "short.yaml", "--rerun-save", "x.rrd"], "--rerun-save needs rerun-sdk"),
    ("av", ["plan", "short.yaml", "--video", "x.mp4"], "--video x.mp4 needs av"),
    ("matplotlib", ["plot", "a.csv", "--out", "x.png"], "armctl plot needs matplotlib"),
])
def test_a_missing_extra_exits_2_with_the_install_line(short_file, block, args, needs):
    done = armctl(*args, cwd=short_file.parent, block=block)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip() == f"armctl: {needs}, not installed: {INSTALL}; nothing was moved"
    assert not (short_file.parent / args[-1]).exists()


@pytest.mark.parametrize("args, message", [
    (["run", "wave", "--log", "x.txt"], "--log x.txt: expected a file ending in .csv (CSV (t, <joint>_cmd, "
                                        "<joint>_meas with units)), .mcap (MCAP of ROS 2 messages)"),
    (["run", "wave", "--rerun-save", "x.txt"], "--rerun-save x.txt: expected a file ending in .rrd"),
    (["plan", "wave", "--rerun-connect", "localhost:9876"], "--rerun-connect localhost:9876: expected the viewer's "
                                                            "gRPC URL, e.g. rerun+http://127.0.0.1:9876/proxy"),
    (["run", "wave", "--port", "/dev/null", "--video", "x.mp4"], "--video x.mp4: renders the simulation only; on "
                                                                "servos record with --log FILE.mcap or --rerun-save "
                                                                "FILE.rrd"),
    (["plan", "wave", "--video", "x.mp4", "--fps", "0"], "--fps 0: expected a number of frames a second, above 0 "
                                                         "and at most 240"),
    (["plot", "a.csv"], "armctl plot: give --out PNG (a file) or --show (a window)"),
    (["plot", "a.txt", "--out", "x.png"], "a.txt: expected a run log ending in .csv or .mcap"),
])
def test_bad_options_exit_2_naming_the_option(args, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    assert capsys.readouterr().err.strip() == message
    assert list(tmp_path.iterdir()) == []


def test_rerun_without_a_display_says_what_to_use_instead(capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["plan", "wave", "--rerun"]) == 2
    assert capsys.readouterr().err.strip() == (
        "armctl: --rerun starts a viewer and needs a display (no DISPLAY or WAYLAND_DISPLAY is set); save a "
        "recording with --rerun-save FILE.rrd, or send it to a viewer elsewhere with --rerun-connect URL; nothing "
        "was moved")


def shell_commands(markdown: str) -> list[str]:
    """The `armctl ...` lines of a page's ```sh blocks, comments cut."""
    return [line.split("  #")[0].strip() for block in re.findall(r"```sh\n(.*?)```", markdown, flags=re.S)
            for line in block.splitlines() if line.startswith("armctl ")]


def test_the_commands_of_the_run_logs_page_are_the_readme_s():
    """docs/run-logs.md shows the README's commands, so tests/test_readme.py runs each of them."""
    page = shell_commands((REPO / "docs" / "run-logs.md").read_text())
    assert page and set(page) <= set(shell_commands((REPO / "README.md").read_text()))


def test_a_viewer_that_does_not_answer_is_a_setup_problem_not_a_traceback(short_file):
    done = armctl("plan", "short.yaml", "--rerun-connect", "rerun+http://127.0.0.1:9/proxy", cwd=short_file.parent)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith(
        "armctl: the Rerun recording did not get through: gRPC has been unable to connect")
