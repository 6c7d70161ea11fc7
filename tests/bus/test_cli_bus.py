"""`bioloid bus ...` on the command line: JSON results, exit codes, one-line errors."""

from __future__ import annotations

import json
from collections.abc import Callable

import pytest

from bioloid.cli.bus_cmd import parse_ids, robot_ids
from bioloid.cli.main import main
from bioloid.errors import InputError

from .conftest import Server

#: times real I/O or the wall clock: `make test` runs it alone, after the parallel pass
pytestmark = pytest.mark.serial


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    rc = main(list(args))
    out, err = capsys.readouterr()
    return rc, out, err


def test_budget_json_reproduces_eq_2_1(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run(
        capsys, "bus", "budget", "--baud", "57600", "--servos", "19", "--exchange", "cm5", "--json"
    )
    assert rc == 0
    (b,) = json.loads(out)["budgets"]
    assert b["rate"] == pytest.approx(144.0) and b["bytes_per_cycle"] == 40


def test_robot_ids_come_from_the_robot_data() -> None:
    assert robot_ids("gymnast") == [1, 2, 11, 12]
    assert robot_ids("humanoid") == list(range(1, 19))


def test_parse_ids() -> None:
    assert parse_ids("1-3,7") == [1, 2, 3, 7]
    with pytest.raises(InputError, match="--ids '1-x'"):
        parse_ids("1-x")
    with pytest.raises(InputError, match=r"0\.\.253, got 300"):
        parse_ids("300")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["bus", "serve", "--robot", "gymnast"], "exactly one of --pty PATH or --tcp"),
        (["bus", "serve", "--robot", "walker", "--tcp", "127.0.0.1:0"], "--robot 'walker'"),
        (["bus", "serve", "--mode", "cm6", "--tcp", "127.0.0.1:0"], "--mode 'cm6'"),
        (["bus", "budget", "--exchange", "bulk"], "unknown exchange 'bulk'"),
        (
            ["bus", "serve", "--max-clients", "0", "--tcp", "127.0.0.1:0"],
            "--max-clients 0: expected a positive integer",
        ),
        (
            ["bus", "serve", "--max-output", "10", "--tcp", "127.0.0.1:0"],
            "--max-output 10: expected an integer >= 64 (bytes)",
        ),
        (
            ["bus", "read", "socket://127.0.0.1:1", "1", "goal_pos"],
            "unknown AX-12 register 'goal_pos'",
        ),
    ],
)
def test_bad_input_exits_2_with_one_line(
    capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    rc, _, err = run(capsys, *args)
    assert rc == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_ax12_model_is_lazily_imported_with_a_clear_error(
    capsys: pytest.CaptureFixture[str],
) -> None:
    import importlib.util

    rc, _, err = run(capsys, "bus", "serve", "--servo-model", "ax13", "--tcp", "127.0.0.1:0")
    assert rc == 2 and "--servo-model 'ax13'" in err
    if importlib.util.find_spec("bioloid.servo.ax12") is None:
        rc, _, err = run(capsys, "bus", "serve", "--servo-model", "ax12", "--tcp", "127.0.0.1:0")
        assert rc == 2 and "not in this build" in err


def test_scan_read_write_loop_against_a_server(
    capsys: pytest.CaptureFixture[str], serve: Callable[..., Server]
) -> None:
    srv = serve("--robot", "gymnast")
    rc, out, _ = run(
        capsys, "bus", "scan", "--port", srv.address, "--ids", "0-13", "--timeout", "0.3", "--json"
    )
    assert rc == 0
    found = json.loads(out)["servos"]
    assert [s["id"] for s in found] == [1, 2, 11, 12] and {s["model_number"] for s in found} == {12}
    rc, _, _ = run(capsys, "bus", "write", srv.address, "2", "Goal Position", "0.5")
    assert rc == 0
    rc, out, _ = run(capsys, "bus", "read", srv.address, "2", "goal_position", "--json")
    got = json.loads(out)
    assert got["raw"] == 512 + round(0.5 / (5.235987755982988 / 1023)) and got["unit"] == "rad"
    rc, _, err = run(capsys, "bus", "write", srv.address, "2", "present_position", "3", "--raw")
    assert rc == 2 and "read-only" in err
    rc, _, err = run(capsys, "bus", "read", srv.address, "9", "led")
    assert rc == 1 and "no status packet from servo 9" in err
    rc, out, _ = run(
        capsys,
        "bus",
        "loop",
        "--port",
        srv.address,
        "--ids",
        "1,2,11,12",
        "--rate",
        "100",
        "--cycles",
        "30",
        "--json",
    )
    rep = json.loads(out)
    # absolute deadlines: the median period is the asked one and the rate never exceeds it
    assert rc == 0 and rep["cycles"] == 30 and rep["period_p50"] == pytest.approx(0.01, rel=0.1)
    assert rep["rate"] <= 100 * 1.01
    assert 0 < rep["latency_p50"] < 0.05


@pytest.mark.parametrize("command", ["serve", "scan", "read", "write", "budget", "loop"])
def test_every_bus_command_has_help_with_an_example(
    capsys: pytest.CaptureFixture[str], command: str
) -> None:
    rc, out, _ = run(capsys, "bus", command, "--help")
    assert rc == 0 and "Example: bioloid bus " + command in " ".join(out.split())
