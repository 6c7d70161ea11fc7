"""`bioloid view`: models from the data or from files; refusals in one line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bioloid.cli.main import main
from bioloid.simulation.trajectory import Trajectory
from bioloid.viz.video import load_model, render_frames

PENDULUM = """<mujoco model="pendulum">
  <include file="parts/arm.xml"/>
  <worldbody>
    <camera name="side" pos="0 -1.5 0" xyaxes="1 0 0 0 0 1"/>
  </worldbody>
</mujoco>
"""
ARM = """<mujoco>
  <worldbody>
    <body name="arm">
      <joint name="swing" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.03" rgba="0.9 0.2 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture
def pendulum(tmp_path: Path) -> Path:
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "arm.xml").write_text(ARM, encoding="utf-8")
    path = tmp_path / "pendulum.mjcf"
    path.write_text(PENDULUM, encoding="utf-8")
    return path


def test_view_info_of_a_file_with_includes(pendulum: Path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(pendulum.parent.parent)  # the include resolves beside the file
    assert main(["view", str(pendulum), "--info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["bodies"] == ["arm"] and info["joints"] == ["swing"]
    assert info["cameras"] == ["side"]


def test_video_of_a_file_model(pendulum: Path) -> None:
    t = np.array([0.0, 0.1])
    q = np.array([[0.0], [1.0]])  # the pendulum swings 1 rad
    z = np.zeros((2, 0))
    traj = Trajectory(
        t=t,
        q=q,
        qd=np.zeros_like(q),
        u=z,
        u_cmd=z,
        joint_names=("swing",),
        actuated=(False,),
        robot=str(pendulum),
    )
    frames = list(render_frames(traj, fps=10, width=96, height=96))
    red = [(f[..., 0] > 90) & (f[..., 0].astype(int) > 3 * f[..., 1].astype(int)) for f in frames]
    assert len(frames) == 2 and min(int(m.sum()) for m in red) > 20
    # hanging straight down, then swung 1 rad about +y: the arm's pixels spread sideways
    cols = [np.nonzero(m)[1] for m in red]
    assert np.ptp(cols[0]) < 6 < 20 < np.ptp(cols[1])
    assert load_model("x", mjcf=pendulum).njnt == 1


@pytest.mark.parametrize(
    ("robot", "match"),
    [
        ("walker", "error: unknown robot 'walker'; expected gymnast, humanoid"),
        ("broken.mjcf", "error: MuJoCo cannot load "),
    ],
)
def test_bad_models_are_refused_in_one_line(
    robot: str, match: str, tmp_path: Path, capsys, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "broken.mjcf").write_text("<mujoco><worldbody><body>", encoding="utf-8")
    assert main(["view", robot, "--info"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(match) and err.count("\n") == 1, err
