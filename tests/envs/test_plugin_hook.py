"""``import gymnasium; gymnasium.make("bioloid/...")`` after installing bioloid (issue 30).

Each check runs a fresh interpreter of this environment from an empty directory, so what it
sees is what the installation gives (site-packages' ``bioloid-gymnasium.pth``), not this
process's imports or the checkout on ``sys.path``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

PTH = Path(sysconfig.get_paths()["purelib"]) / "bioloid-gymnasium.pth"
pytestmark = pytest.mark.skipif(
    not PTH.exists(),
    reason=f"bioloid is not installed in this environment ({PTH} missing): `make venv`",
)


def fresh(code: str, tmp_path: Path, **env: str) -> subprocess.CompletedProcess[str]:
    environ = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | env
    return subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env=environ,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_the_pth_file_is_the_one_in_the_checkout() -> None:
    root = Path(__file__).resolve().parents[2]
    assert PTH.read_text() == (root / "bioloid-gymnasium.pth").read_text()


def test_a_plain_gymnasium_make_finds_the_environments(tmp_path: Path) -> None:
    out = fresh(
        "import gymnasium as gym\n"
        "env = gym.make('bioloid/Handstand-v0', duration=0.1)\n"
        "obs, _ = env.reset(seed=3)\n"
        "print(type(env.unwrapped).__name__, obs.shape)\n"
        "print(sorted(i for i in gym.registry if i.startswith('bioloid/')))\n",
        tmp_path,
    )
    assert out.returncode == 0, out.stderr
    first, ids = out.stdout.splitlines()
    assert first == "HandstandEnv (7,)"
    from bioloid.envs import ENVS

    assert ids == str(sorted(ENVS))


def test_without_the_hook_gymnasium_does_not_know_them(tmp_path: Path) -> None:
    """The control: the hook, not something else, is what registers the ids."""
    out = fresh(
        "import gymnasium as gym\ngym.make('bioloid/Handstand-v0')\n",
        tmp_path,
        BIOLOID_NO_GYMNASIUM_HOOK="1",
    )
    assert out.returncode != 0
    assert "bioloid" in out.stderr and "Namespace" in out.stderr


def test_start_up_imports_neither_gymnasium_nor_numpy(tmp_path: Path) -> None:
    out = fresh(
        "import sys\n"
        "print('bioloid._gymnasium_hook' in sys.modules, 'gymnasium' in sys.modules,"
        " 'numpy' in sys.modules)\n",
        tmp_path,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "False", "False"]


def test_importing_gymnasium_loads_no_environment_module(tmp_path: Path) -> None:
    out = fresh(
        "import sys, gymnasium\n"
        "print('bioloid/Handstand-v0' in gymnasium.registry,"
        " any(m.startswith('bioloid.envs.gymnast') or m == 'mujoco' for m in sys.modules))\n",
        tmp_path,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "False"]


def test_importing_bioloid_envs_first_registers_once_without_a_warning(tmp_path: Path) -> None:
    """bioloid.envs imports Gymnasium itself: the hook must not re-enter its registration."""
    out = fresh(
        "import warnings\nwarnings.simplefilter('error')\n"
        "import bioloid.envs, gymnasium\n"
        "print('bioloid/Swingup-v0' in gymnasium.registry)\n",
        tmp_path,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True"]
