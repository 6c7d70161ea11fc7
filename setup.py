"""Build hooks only (the metadata is in pyproject.toml): ship ``bioloid-gymnasium.pth``.

The .pth file goes to the root of site-packages, in the wheel and in the editable wheel of
``pip install -e``, so that ``import gymnasium`` finds the environments
(``src/bioloid/_gymnasium_hook.py`` says why Gymnasium 1.x needs it).
"""

from __future__ import annotations

import os

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.command.editable_wheel import editable_wheel

PTH = "bioloid-gymnasium.pth"


class BuildPyWithPth(build_py):
    """``build_py``, and the .pth file at the wheel's root."""

    def run(self) -> None:
        super().run()
        self.copy_file(PTH, os.path.join(self.build_lib, PTH))


class EditableWheelWithPth(editable_wheel):
    """``editable_wheel``, and the .pth file at the editable wheel's root."""

    def _create_wheel_file(self, bdist_wheel):  # type: ignore[no-untyped-def]
        from wheel.wheelfile import WheelFile

        path = super()._create_wheel_file(bdist_wheel)
        with WheelFile(path, "a") as whl:
            whl.write(PTH, PTH)
        return path


setup(cmdclass={"build_py": BuildPyWithPth, "editable_wheel": EditableWheelWithPth})
