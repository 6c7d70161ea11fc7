"""Issue 29, "Ctrl-C and stopping": real signals to a real ``bioloid`` process group.

``bioloid robustness --workers 2`` and ``bioloid recovery --workers 2`` end within 2 s of
SIGINT or SIGTERM with no process of their group left; the finished samples are on disk and
``--resume`` goes on from them (for ``recovery``, to the clean run's file and result); a
parent killed with SIGKILL takes its workers with it (``bioloid.simulation.workers``).
These time the wall clock: serial.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.serial

STOP_WITHIN = 2.0  # s, issue 29
MARGIN = 1.5  # s, for a loaded 2-core machine: the exit itself, the interpreter's teardown

# dlqr only, short runs: cheap samples, 8 chunks of 5 for 40 samples on 2 workers
ROBUSTNESS = [
    "robustness",
    "--controller",
    "dlqr",
    "--baseline",
    "dlqr",
    "--samples",
    "40",
    "--duration",
    "0.2",
    "--no-basin",
    "--workers",
    "2",
    "--per-sample",  # a chunk at a time, as the stop needs (batched, 40 draws take one go)
]

# 120 draws with a short horizon (~0.03 s each): 12 chunks of 10, about 2 s on 2 workers
RECOVERY = ["recovery", "--samples", "120", "--horizon", "0.2"]


def group(pgid: int) -> list[int]:
    """The live (not zombie) processes of process group ``pgid``, from /proc."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()  # state, ppid, pgrp, ...
        if int(fields[2]) == pgid and fields[0] != "Z":
            out.append(int(d))
    return out


def start(argv: list[str]) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "bioloid.cli.main", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "CI": "1"},
        start_new_session=True,
        # SIGINT as at a terminal, even where pytest's runner ignores it (inherited)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def wait_for(what: object, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not what():  # type: ignore[operator]
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def stop(proc: subprocess.Popen[str], signals: list[int]) -> tuple[float, str]:
    """Send ``signals`` to the whole group (0.2 s apart); the seconds to the exit, stderr."""
    t0 = time.monotonic()
    for k, s in enumerate(signals):
        if k:
            time.sleep(0.2)
        os.killpg(proc.pid, s)
    try:
        _, err = proc.communicate(timeout=STOP_WITHIN + MARGIN + 5)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    return time.monotonic() - t0, err


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize(
    "signals", [[signal.SIGINT], [signal.SIGTERM, signal.SIGTERM]], ids=["sigint", "sigterm-x2"]
)
def test_robustness_stops_keeps_the_finished_and_resumes(
    tmp_path: Path, signals: list[int]
) -> None:
    out = tmp_path / "s.csv"
    partial = tmp_path / "s.csv.partial"
    proc = start([*ROBUSTNESS, "--samples-csv", str(out)])
    wait_for(partial.exists)  # a first chunk finished and checkpointed
    took, err = stop(proc, signals)
    assert took < STOP_WITHIN + MARGIN, (took, err)
    assert proc.returncode == 128 + signals[0], err
    assert "Traceback" not in err
    assert "the same command with --resume goes on" in err
    time.sleep(0.1)
    assert group(proc.pid) == []
    kept = rows(partial)
    assert 0 < len(kept) < 40 and not out.exists()
    # the rerun keeps them, runs only the rest, and ends with all 40 in FILE
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "bioloid.cli.main",
            *ROBUSTNESS,
            "--samples-csv",
            str(out),
            "--resume",
            "--json",
        ],
        capture_output=True,
        text=True,
        env={**os.environ, "CI": "1"},
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert f"--resume: {len(kept)} outcomes from {partial}" in r.stderr
    final = rows(out)
    assert sorted(int(x["index"]) for x in final) == list(range(40))
    by_index = {x["index"]: x for x in final}
    assert all(by_index[x["index"]] == x for x in kept)  # the kept rows, unchanged
    assert not partial.exists()


def cli(argv: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "bioloid.cli.main", *argv],
        capture_output=True,
        text=True,
        env={**os.environ, "CI": "1"},
        timeout=300,
    )


@pytest.fixture(scope="module")
def clean_recovery(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[dict[str, str]], str]:
    """The uninterrupted run's rows and JSON, on one worker (in-process: the other path)."""
    out = tmp_path_factory.mktemp("clean") / "r.csv"
    r = cli([*RECOVERY, "--workers", "1", "--samples-csv", str(out), "--json"])
    assert r.returncode == 0, r.stderr
    return rows(out), r.stdout


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_recovery_stops_keeps_the_finished_and_resumes_to_the_clean_result(
    tmp_path: Path, sig: int, clean_recovery: tuple[list[dict[str, str]], str]
) -> None:
    clean_rows, clean_json = clean_recovery
    assert [int(x["index"]) for x in clean_rows] == list(range(120))
    out = tmp_path / "r.csv"
    partial = tmp_path / "r.csv.partial"
    proc = start([*RECOVERY, "--workers", "2", "--samples-csv", str(out)])
    wait_for(partial.exists)  # a first chunk of 10 finished and checkpointed
    took, err = stop(proc, [sig])
    assert took < STOP_WITHIN + MARGIN, (took, err)
    assert proc.returncode == 128 + sig and "Traceback" not in err, err
    assert "the same command with --resume goes on" in err
    time.sleep(0.1)
    assert group(proc.pid) == [] and not out.exists()
    kept = rows(partial)
    assert 0 < len(kept) < 120
    assert f"interrupted: {len(kept)} excursions kept in {partial}" in err
    by_index = {x["index"]: x for x in clean_rows}
    assert all(by_index[x["index"]] == x for x in kept)  # finished rows: the clean run's
    # the rerun computes only the rest and ends where the clean run ends, row for row
    r = cli([*RECOVERY, "--workers", "2", "--samples-csv", str(out), "--resume", "--json"])
    assert r.returncode == 0, r.stderr
    assert f"--resume: {len(kept)} excursions from {partial}" in r.stderr
    assert rows(out) == clean_rows
    assert r.stdout == clean_json
    assert not partial.exists()


def test_recovery_resume_refuses_another_runs_rows(tmp_path: Path) -> None:
    out = tmp_path / "r.csv"
    partial = tmp_path / "r.csv.partial"
    partial.write_text("index,recovery_excursion,seed,horizon\n0,0.1,0,0.2\n")
    r = cli([*RECOVERY, "--samples-csv", str(out)])  # a stopped run, and no --resume
    assert r.returncode == 2 and "add --resume to go on with it" in r.stderr
    r = cli([*RECOVERY[:-1], "0.3", "--samples-csv", str(out), "--resume"])
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip() == (
        f"error: {partial}, row 1: horizon is 0.2, but this run has horizon = 0.3: "
        "the file comes from another run"
    )
    assert not out.exists() and partial.read_text().count("\n") == 2  # nothing touched


def test_a_killed_parent_takes_its_workers() -> None:
    proc = start([*ROBUSTNESS, "--samples", "400"])
    wait_for(lambda: len(group(proc.pid)) >= 3)
    workers = [p for p in group(proc.pid) if p != proc.pid]
    os.kill(proc.pid, signal.SIGKILL)  # the parent only: no handler runs
    proc.communicate(timeout=10)
    deadline = time.monotonic() + STOP_WITHIN + MARGIN
    while group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = group(proc.pid)
    for p in left:  # leave nothing behind, whatever the test says
        os.kill(p, signal.SIGKILL)
    assert left == [], f"workers {workers}: {left} still running after the parent's SIGKILL"
