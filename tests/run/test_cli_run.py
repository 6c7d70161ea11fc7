"""``bioloid run handstand`` and ``bioloid bus serve --physics``: help, bad input (exit 2, one
line, nothing written)."""

from __future__ import annotations

from pathlib import Path

import pytest

from bioloid.cli.main import main

#: times real I/O or the wall clock: `make test` runs it alone, after the parallel pass
pytestmark = pytest.mark.serial


def test_help_has_an_example(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "handstand", "--help"]) == 0
    out = capsys.readouterr().out
    assert "Example: bioloid run handstand --port" in out and "--no-pace" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--rate", "-5"], "--rate -5.0: expected a positive loop rate in Hz"),
        (["--duration", "0"], "--duration 0.0: expected a positive number of seconds"),
        (["--controller", "pid"], "--controller 'pid': expected one of"),
        (["--compensation", "1,2"], "--compensation must be 3 comma-separated"),
        (["--board-id", "300"], "--board-id 300: expected an id in 0..253"),
        ([], "cannot open port"),
    ],
)
def test_bad_input_exits_2_with_one_line(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = tmp_path / "run.csv"
    port = str(tmp_path / "no-such-port")
    assert main(["run", "handstand", "--port", port, "--log", str(log), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0]
    assert not log.exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--physics", "bullet"], "--physics 'bullet': expected none, mujoco or planar"),
        (["--clock", "lockstep"], "--clock 'lockstep' needs --physics mujoco or planar"),
        (["--physics", "mujoco", "--clock", "fast"], "--clock 'fast': expected realtime"),
        (["--physics", "mujoco", "--period", "0"], "--period 0.0: expected a positive"),
        (["--physics", "mujoco", "--x0", "1,2"], "--x0 must be 6 comma-separated"),
        (["--physics", "mujoco", "--deadzone", "1.5"], "--deadzone 1.5: expected a fraction"),
        (
            ["--physics", "planar", "--robot", "humanoid"],
            "--robot humanoid serves --physics mujoco in dynamixel mode only",
        ),
    ],
)
def test_bus_serve_physics_bad_input(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["bus", "serve", "--robot", "gymnast", "--pty", str(tmp_path / "p"), *argv]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "p").exists()
