"""What it must show (3), and the other ways a run ends early: the loop stops cleanly, with
torque disabled on every servo (or the attempt recorded), the reason in the log, exit 1
(130 for Ctrl-C)."""

from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from bioloid.bus import Bus
from bioloid.run import read_log

from .conftest import BIOLOID, ENV, Proc, start_runner

#: times real I/O or the wall clock: `make test` runs it alone, after the parallel pass
pytestmark = pytest.mark.serial


def _wait_for_rows(folder: Path, rows: int, timeout: float = 30.0) -> None:
    """Wait until the log being written (a temporary file beside the target) has ``rows``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for f in folder.glob(".run.*.csv"):
            if f.read_text(encoding="utf-8").count("\n") > rows:
                return
        time.sleep(0.05)
    raise AssertionError(f"the run did not log {rows} cycles within {timeout} s")


def _runner(port: str, log: Path, *extra: str) -> Proc:
    # the physics is lockstep (deterministic, holds however loaded the machine is); the loop
    # is paced at 100 Hz by the wall clock so that the run lasts while we interfere
    return start_runner(
        ["--port", port, "--duration", "60", "--log", str(log), "--latency", "0.5", *extra]
    )


def test_killing_the_virtual_bus_stops_the_loop_cleanly(
    gymnast: Callable[..., Proc], tmp_path: Path
) -> None:
    log = tmp_path / "run.csv"
    srv = gymnast("--physics", "mujoco", "--clock", "lockstep")
    run = _runner(srv.address, log)
    _wait_for_rows(tmp_path, 30)
    srv.proc.kill()  # SIGKILL: the pty's master side vanishes mid-run
    srv.proc.wait(10)
    t_kill = time.monotonic()
    rc = run.proc.wait(30)
    took = time.monotonic() - t_kill
    _, err = run.output()
    assert rc == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: handstand stopped: bus failed:")
    assert "torque off: failed" in lines[0]  # attempted, and the bus is gone
    assert took < 5.0
    cols, stop = read_log(log)
    assert stop.startswith("bus-error: bus failed:") and "torque off: failed" in stop
    n = len(cols["cycle"])
    assert n >= 30 and list(cols["cycle"]) == list(range(n))  # every cycle up to the kill


@pytest.mark.parametrize(
    ("sig", "code", "name"), [(signal.SIGINT, 130, "SIGINT"), (signal.SIGTERM, 1, "SIGTERM")]
)
def test_a_signal_disables_torque_on_every_servo(
    gymnast: Callable[..., Proc], tmp_path: Path, sig: int, code: int, name: str
) -> None:
    log = tmp_path / "run.csv"
    srv = gymnast("--physics", "mujoco", "--clock", "lockstep")
    run = _runner(srv.address, log)
    _wait_for_rows(tmp_path, 20)
    run.proc.send_signal(sig)
    assert run.proc.wait(30) == code
    _, err = run.output()
    assert f"stopped by {name}" in err and "torque off: sent" in err
    _, stop = read_log(log)
    assert stop == f"{name.lower()}: stopped by {name}; torque off: sent"
    with Bus.open(srv.address, latency=0.5) as bus:
        for ident in (1, 2, 11, 12):
            assert bus.read_raw(ident, "torque_enable") == 0
            assert (
                bus.read_raw(ident, "cw_angle_limit") == bus.read_raw(ident, "ccw_angle_limit") == 0
            )


def test_error_bits_stop_the_run(gymnast: Callable[..., Proc], tmp_path: Path) -> None:
    # 16 V is above the AX-12's Max Voltage Limit (14.0 V): every status carries INPUT_VOLTAGE
    srv = gymnast("--physics", "mujoco", "--clock", "lockstep", "--voltage", "16")
    log = tmp_path / "run.csv"
    run = subprocess.run(
        [*BIOLOID, "run", "handstand", "--port", srv.address, "--log", str(log),
         "--latency", "0.5"],
        capture_output=True, text=True, env=ENV, timeout=60,
    )  # fmt: skip
    assert run.returncode == 1
    assert "INPUT_VOLTAGE" in run.stderr and "torque off: sent" in run.stderr
    cols, stop = read_log(log)
    assert stop.startswith("servo-error: error bits from the bus") and len(cols["cycle"]) == 0


def test_a_missing_gyro_board_is_named(gymnast: Callable[..., Proc], tmp_path: Path) -> None:
    srv = gymnast("--physics", "planar", "--clock", "lockstep")
    run = subprocess.run(
        [*BIOLOID, "run", "handstand", "--port", srv.address, "--board-id", "99"],
        capture_output=True, text=True, env=ENV, timeout=60,
    )  # fmt: skip
    assert run.returncode == 1
    assert run.stderr.strip() == (
        "error: handstand stopped: sensor board 99 does not answer (torque off: sent)"
    )
