"""The command line of issue 5: simulate handstand/scenarios, report thesis, model export."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from bioloid.cli.main import main
from bioloid.simulation.trajectory import Trajectory


def _json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict:  # type: ignore[type-arg]
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)  # type: ignore[no-any-return]


def test_simulate_handstand_json_and_files(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    csv = tmp_path / "traj.csv"
    png = tmp_path / "plot.png"
    data = _json(
        capsys,
        "simulate",
        "handstand",
        "--scenario",
        "compensated-all",
        "--duration",
        "1.5",
        "--out",
        str(csv),
        "--plot",
        str(png),
    )
    for key in ("balanced", "fell_at", "peak_torque", "rms_torque", "final_error"):
        assert key in data
    assert data["balanced"] is True and data["fell_at"] is None
    assert len(data["peak_torque"]) == 2 and data["joints"] == ["shoulders", "hips"]
    traj = Trajectory.from_csv(csv)
    assert traj.t[-1] == pytest.approx(1.5)
    assert np.abs(traj.u).max(axis=0) == pytest.approx(data["peak_torque"], rel=1e-6)
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"


def test_simulate_composes_options(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    cfg = tmp_path / "exp.toml"
    cfg.write_text('[simulate]\nscenario = "dlqr-10ms"\nfriction = true\nduration = 3.0\n')
    data = _json(capsys, "simulate", "handstand", "--config", str(cfg), "--plant", "mujoco")
    assert data["config"]["friction"] is True and data["config"]["plant"] == "mujoco"
    assert data["balanced"] is False and data["fell_at"] < 1.0  # the hand-bar friction
    base = _json(
        capsys,
        "simulate",
        "handstand",
        "--duration",
        "1",
        "--x0",
        "0.02,0,0,0,0,0",
        "--controller",
        "dlqr",
        "--ts",
        "0.02",
        "--compensation",
        "table",
        "--encoder",
        "--no-gyro",
        "--deadzone",
        "0.0",
    )
    assert base["config"]["ts"] == 0.02 and base["config"]["x0"][0] == 0.02
    assert base["config"]["compensation"] == "table" and base["config"]["encoder"] is True


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--scenario", "handstand"], "unknown scenario"),
        (["--x0", "1,2"], "--x0 must be 6"),
        (["--controller", "pid"], "unknown controller"),
        (["--plant", "bullet"], "plant must be"),
        (["--ts", "0.0015"], "multiple"),
        (["--compensation", "lots"], "--compensation"),
        (["--plot", "x.jpg"], "--plot"),
        (["--out", "/nonexistent/dir/t.csv"], "does not exist"),
        (["--video", "v.avi"], "video format"),
        (["--html", "page.txt"], "page format"),
    ],
)
def test_simulate_bad_input_exits_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    assert main(["simulate", "handstand", "--duration", "0.1", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_scenarios_listing(capsys: pytest.CaptureFixture[str]) -> None:
    data = _json(capsys, "simulate", "scenarios")
    assert [d["name"] for d in data][:4] == [
        "lqr-uncompensated",
        "lqr-compensated",
        "dlqr-10ms",
        "dlqr-20ms",
    ]
    assert {d["name"]: d["thesis_balanced"] for d in data}["deadzone"] is False


def test_report_thesis_writes_one_page(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "rep"
    data = _json(
        capsys,
        "report",
        "thesis",
        "-o",
        str(out),
        "--duration",
        "2",
        "--scenario",
        "dlqr-10ms",
        "--scenario",
        "bar-friction",
    )
    assert data["agree"] == 2 and data["scenarios"] == 2
    md = (out / "report.md").read_text()
    assert "| dlqr-10ms | 6.4a |" in md and "![bar-friction](bar-friction.png)" in md
    html = (out / "report.html").read_text()
    assert "<img src='dlqr-10ms.png'" in html
    assert (out / "dlqr-10ms.png").stat().st_size > 10_000
    assert main(["report", "thesis", "-o", str(out), "--scenario", "nope"]) == 2


@pytest.mark.parametrize(
    ("robot", "fmt", "nq"),
    [
        ("gymnast", "mjcf", 3),
        ("humanoid", "mjcf", 25),
        ("gymnast", "urdf", 3),
        ("humanoid", "urdf", 18),
    ],
)
def test_model_export_loads_in_mujoco(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, robot: str, fmt: str, nq: int
) -> None:
    path = tmp_path / f"{robot}.{fmt}"
    data = _json(capsys, "model", "export", robot, "--format", fmt, "-o", str(path))
    assert data["path"] == str(path)
    if fmt == "mjcf":
        model = mujoco.MjModel.from_xml_path(str(path))
    else:
        model = mujoco.MjModel.from_xml_string(path.read_text())
    assert model.nq == nq


def test_model_export_bad_format_writes_nothing(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = tmp_path / "g.sdf"
    assert main(["model", "export", "gymnast", "--format", "sdf", "-o", str(path)]) == 2
    assert "--format" in capsys.readouterr().err and not path.exists()


def test_simulate_writes_the_html_animation(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    page = tmp_path / "run.html"
    data = _json(capsys, "simulate", "handstand", "--duration", "0.5", "--html", str(page))
    assert data["files"]["html"] == str(page)
    assert "<html" in page.read_text(encoding="utf-8").lower()
