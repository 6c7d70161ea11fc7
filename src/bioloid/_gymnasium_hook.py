"""Register the environments with Gymnasium when Gymnasium is imported (the plugin hook).

Gymnasium 0.26-0.29 loaded third-party environments from the ``gymnasium.envs`` entry point
on ``import gymnasium``; Gymnasium 1.0 removed that loader. So that ``import gymnasium;
gymnasium.make("bioloid/Handstand-v0")`` works after ``pip install bioloid`` with either, the
package installs ``bioloid-gymnasium.pth`` into site-packages (``setup.py``), whose one line
runs :func:`install` at interpreter start-up. :func:`install` imports nothing heavy: it puts a
finder on ``sys.meta_path`` that, the first time ``gymnasium`` is imported, lets the import
run as usual and then calls :func:`bioloid.envs.registration.register_envs` (which registers
ids with string entry points: no environment module is imported until ``make``). A process
that never imports Gymnasium pays for one small module. ``BIOLOID_NO_GYMNASIUM_HOOK=1``
turns the hook off. A registration that fails is reported with a warning naming the error,
and ``import gymnasium`` itself still succeeds.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import os
import sys
import warnings
from collections.abc import Sequence
from types import ModuleType
from typing import Any

TARGET = "gymnasium"


def _register() -> None:
    if "bioloid.envs.registration" in sys.modules:
        # bioloid.envs is being imported (its registration module imports Gymnasium, which
        # is how we got here) or was: bioloid.envs registers the ids itself
        return
    try:
        from bioloid.envs.registration import register_envs

        register_envs()
    except Exception as exc:  # a broken install must not break `import gymnasium`
        warnings.warn(
            f"bioloid could not register its Gymnasium environments: {exc!r}; "
            "import bioloid.envs to see the full error",
            RuntimeWarning,
            stacklevel=2,
        )


class _Loader(importlib.abc.Loader):
    """Gymnasium's own loader, and the registration once its module has run."""

    def __init__(self, inner: importlib.abc.Loader) -> None:
        self._inner = inner

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self._inner.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._inner.exec_module(module)
        _register()

    def __getattr__(self, name: str) -> Any:  # resources, get_source, …: the inner loader's
        return getattr(self._inner, name)


class _Finder(importlib.abc.MetaPathFinder):
    """One-shot: finds ``gymnasium`` through the rest of ``sys.meta_path``, wraps its loader."""

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname != TARGET:
            return None
        uninstall()
        for finder in sys.meta_path:
            find = getattr(finder, "find_spec", None)
            spec: importlib.machinery.ModuleSpec | None = (
                find(fullname, path, target) if find is not None else None
            )
            if spec is not None:
                if spec.loader is not None:
                    spec.loader = _Loader(spec.loader)
                return spec
        return None


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once; not when Gymnasium is already imported)."""
    if os.environ.get("BIOLOID_NO_GYMNASIUM_HOOK") == "1":
        return
    if TARGET in sys.modules:
        _register()
        return
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())


def uninstall() -> None:
    """Take the finder off ``sys.meta_path``."""
    sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, _Finder)]
