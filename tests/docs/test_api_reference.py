"""The API reference is generated from the docstrings and cannot go stale; the public API of
the pictures and configuration documents every argument."""

from __future__ import annotations

import importlib.util
import inspect
import re
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _generator() -> ModuleType:
    spec = importlib.util.spec_from_file_location("gen_api", ROOT / "docs" / "gen_api.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_api_reference_is_up_to_date() -> None:
    fresh = _generator().generate()
    committed = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    if fresh != committed:
        import difflib

        diff = "".join(
            list(
                difflib.unified_diff(
                    committed.splitlines(keepends=True),
                    fresh.splitlines(keepends=True),
                    "docs/api.md (committed)",
                    "docs/api.md (from the docstrings)",
                    n=1,
                )
            )[:60]
        )
        pytest.fail(f"docs/api.md is stale: run `python docs/gen_api.py`\n{diff}")


def test_reference_covers_every_public_module() -> None:
    import pkgutil

    import bioloid

    text = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    for info in pkgutil.walk_packages(bioloid.__path__, "bioloid."):
        if info.name.startswith("bioloid.cli") or info.name.rsplit(".", 1)[-1].startswith("_"):
            continue
        assert f"## `{info.name}`" in text, info.name
    assert "### `render_video(traj: 'Trajectory', path: 'str | Path', *, fps: 'int' = 30" in text


MINE = [
    "bioloid.viz.video",
    "bioloid.viz.html",
    "bioloid.viz.plots",
    "bioloid.viz.figure",
    "bioloid.viz.progress",
    "bioloid.config",
]


def _documented(doc: str) -> set[str]:
    """Parameter names listed in a numpydoc ``Parameters`` section."""
    sec = re.search(r"Parameters\n-+\n(.*?)(?:\n\n[A-Z][a-z]+\n-+\n|\Z)", doc, re.S)
    names: set[str] = set()
    if sec:
        for line in sec.group(1).splitlines():
            if line and not line.startswith(" "):
                names.update(n.strip() for n in line.split(":")[0].split(","))
    return names


@pytest.mark.parametrize("modname", MINE)
def test_every_public_argument_is_documented(modname: str) -> None:
    mod = importlib.import_module(modname)
    for name in mod.__all__:
        obj = getattr(mod, name)
        if not inspect.isfunction(obj) or obj.__module__ != modname:
            continue
        doc = inspect.getdoc(obj) or ""
        assert doc, f"{modname}.{name} has no docstring"
        params = [
            p
            for p in inspect.signature(obj).parameters.values()
            if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
        ]
        if not params:
            continue
        if "Parameters are those of" in doc:
            continue
        missing = {p.name for p in params} - _documented(doc)
        assert not missing, f"{modname}.{name}: arguments not documented: {sorted(missing)}"
