"""Every command of docs/remote.md runs here, as it is written: the one-machine commands with the
zero configuration on port 7447 (behind the lock the other test of 7447 takes), the Python
example against them, and the two-machine set-up on this machine alone — the openssl lines,
the two Zenoh files (TLS, user/password), the Pi's `serve` on an `armctl emulate` bus standing
for /dev/ttyUSB0 and the laptop's commands — with the Pi's address 192.168.1.7 and port 7447
read as 127.0.0.1 and a free port. The README's `serve` and `--remote` commands are this page's
(tests/test_readme.py leaves them to this file)."""

from __future__ import annotations

import fcntl
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from armctl.remote.session import free_port, port_free
from conftest import ZERO_CONFIG_LOCK, Served, armctl_here

REPO = Path(__file__).resolve().parents[2]
PAGE = (REPO / "docs" / "remote.md").read_text()
PI_ADDRESS = "192.168.1.7"


def blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", PAGE, flags=re.S)


def commands(block: str) -> list[str]:
    """The lines of a ```sh block, comments cut."""
    return [line.split("  #")[0].strip() for line in block.splitlines() if line.strip()]


def page_commands() -> list[str]:
    return [line for block in blocks("sh") for line in commands(block) if line.startswith("armctl ")]


@pytest.fixture
def workdir(tmp_path):
    (tmp_path / "configs").symlink_to(REPO / "configs")
    return tmp_path


def run_command(command: str, cwd: Path):
    result = armctl_here(*shlex.split(command)[1:], cwd=cwd)
    assert result.returncode == 0, (command, result.stdout[-2000:], result.stderr[-2000:])
    assert "Traceback" not in result.stderr
    return result


def test_the_readme_shows_this_pages_commands():
    readme = (REPO / "README.md").read_text()
    shown = [line.split("  #")[0].strip() for block in re.findall(r"```sh\n(.*?)```", readme, flags=re.S)
             for line in block.splitlines() if " --remote" in line or line.startswith("armctl serve")]
    assert shown and set(shown) <= set(page_commands())


def test_on_one_machine(workdir):
    one_machine = commands(blocks("sh")[0])
    serves = [c for c in one_machine if c.startswith("armctl serve")]
    assert len(serves) == 2
    ZERO_CONFIG_LOCK.touch(exist_ok=True)
    with open(ZERO_CONFIG_LOCK) as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not port_free(7447):
            pytest.skip("port 7447 is taken on this machine by something else")
        served = [Served(*shlex.split(command)[2:], cwd=workdir) for command in serves]
        try:
            for command in one_machine:
                if not command.startswith("armctl serve"):
                    run_command(command, workdir)
            (python,) = blocks("python")
            example = subprocess.run([sys.executable, "-c", python], capture_output=True, text=True, cwd=workdir,
                                     timeout=300, stdin=subprocess.DEVNULL)
            assert example.returncode == 0, example.stderr
            assert example.stdout.splitlines()[1].startswith("completed 0 "), example.stdout
        finally:
            for process in reversed(served):
                code, out, err = process.end()
                assert code == 0, err


def test_two_machines_with_tls_and_user_password_authentication(workdir, patient_sdk):
    from tests.cli.test_cli_bus import emulated

    port = free_port()

    def here(text: str) -> str:  # the Pi's address and port, on this machine
        return text.replace("0.0.0.0:7447", f"127.0.0.1:{port}").replace(f"{PI_ADDRESS}:7447", f"127.0.0.1:{port}") \
            .replace(PI_ADDRESS, "127.0.0.1")

    certificates, machines = blocks("sh")[1:3]
    for line in commands(certificates):
        subprocess.run(here(line), shell=True, check=True, cwd=workdir, capture_output=True, timeout=120)
    pi_file, laptop_file = blocks("json5")
    (workdir / "pi.json5").write_text(here(pi_file))
    (workdir / "laptop.json5").write_text(here(laptop_file))
    serve, *laptop = commands(machines)
    emulator, device = emulated()
    try:
        argv = shlex.split(serve.replace("/dev/ttyUSB0", device))
        name = argv[argv.index("--name") + 1]
        pi = subprocess.Popen([sys.executable, "-m", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, cwd=workdir, stdin=subprocess.DEVNULL)
        first = pi.stdout.readline()
        try:
            assert first.startswith("serving armctl-4 (the servos on ") and f"tls/127.0.0.1:{port}" in first, \
                (first, pi.stderr.read() if pi.poll() is not None else "")
            scan = run_command(laptop[0], workdir)
            assert scan.stdout.splitlines()[1].split()[:3] == [name, "armctl-4", "idle"]
            run = run_command(laptop[1], workdir)
            assert "completed: " in run.stdout
            intruders = {"guess.json5": here(laptop_file).replace("change-this-password", "guess"),  # wrong password
                         "trusting.json5": re.sub(r"\n *link: .*\n", "\n", here(laptop_file))}  # no authority
            assert "root_ca_certificate" not in intruders["trusting.json5"]
            for file, text in intruders.items():
                (workdir / file).write_text(text)
                refused = armctl_here("scan", "--remote", "--zenoh-config", file, cwd=workdir)
                assert refused.returncode == 2 and "Unable to connect" in refused.stderr, (file, refused.stderr)
            plain = armctl_here("scan", "--remote", "--connect", f"tcp/127.0.0.1:{port}", cwd=workdir)
            assert plain.returncode == 2, plain.stdout  # TLS only: plain TCP finds nothing there
        finally:
            pi.terminate()
            out, err = pi.communicate(timeout=60)
            assert pi.returncode == 0 and "Traceback" not in err, (out, err)
    finally:
        emulator.terminate()
        emulator.wait(timeout=30)
