"""The layering of docs/architecture.md: a module imports only from its own layer or below.

bytes (protocol) → bus → servo → dynamics → robots → control → identification →
motions, locomotion → simulation → studies → run, envs → viz → cli; ``errors``, ``units``,
``io`` and ``config`` are foundations usable everywhere. The one sanctioned upward edge is
the bus's use of the servo *interface* (a Protocol): the virtual bus runs whatever servo
model it is handed.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Sequence
from pathlib import Path

import pytest

import bioloid

LAYERS: list[set[str]] = [
    {"errors", "units", "io", "config", "__init__", "__version__"},
    {"protocol"},
    {"bus"},
    {"servo"},
    {"dynamics"},
    {"robots"},
    {"control"},
    {"identification"},
    {"motions", "locomotion"},
    {"simulation"},
    {"studies"},
    {"run", "envs", "_gymnasium_hook"},
    {"viz"},
    {"cli"},
]
ALLOWED = {("bus", "bioloid.servo.interface")}
ROOT = Path(bioloid.__file__).parent

#: The order before issue 26: robots below dynamics (dynamics/chain.py imported
#: ChainParameters from robots/model.py), no rooms for the studies or the bus runner.
OLD_LAYERS: list[set[str]] = [
    {"errors", "units", "io", "config", "__init__", "__version__"},
    {"protocol"},
    {"bus"},
    {"servo"},
    {"robots"},
    {"dynamics"},
    {"control"},
    {"identification"},
    {"simulation"},
    {"viz"},
    {"cli"},
]


def layer_of(top: str, layers: Sequence[set[str]] = LAYERS) -> int:
    for i, names in enumerate(layers):
        if top in names:
            return i
    raise AssertionError(f"module bioloid.{top} is in no layer of docs/architecture.md")


def imports(source: str) -> list[str]:
    tree = ast.parse(source)
    found: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append(node.module)
            if node.module == "bioloid":
                found += [f"bioloid.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            found += [a.name for a in node.names]
    return [m for m in found if m.startswith("bioloid.")]


def upward_imports(
    modules: Iterable[tuple[Path, str]], layers: Sequence[set[str]] = LAYERS
) -> list[str]:
    """Every import of ``modules`` (path relative to the package, source) from a higher layer."""
    bad = []
    for rel, source in modules:
        top = rel.parts[0].removesuffix(".py")
        mine = layer_of(top, layers)
        for mod in imports(source):
            target = mod.split(".")[1]
            if layer_of(target, layers) > mine and (top, mod) not in ALLOWED:
                bad.append(f"{rel} imports {mod}")
    return bad


def test_every_import_goes_down_the_layers() -> None:
    files = sorted(ROOT.rglob("*.py"))
    assert len(files) > 20
    mods = [(f.relative_to(ROOT), f.read_text(encoding="utf-8")) for f in files]
    bad = upward_imports(mods)
    assert not bad, "upward imports:\n" + "\n".join(bad)


def test_every_package_is_in_a_layer() -> None:
    tops = {p.name for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert tops <= set().union(*LAYERS)
    assert {"run", "studies", "locomotion"} <= tops


#: The two edges of the old layout the new order forbids: the generic dynamics on the robot
#: data, and the bus runner inside simulation.
OLD_TREE = [
    (Path("dynamics/chain.py"), "from bioloid.robots.model import ChainParameters\n"),
    (Path("robots/model.py"), "from bioloid.errors import ModelError\n"),
    (Path("simulation/busloop.py"), "from bioloid.bus.loop import _report\n"),
    (Path("simulation/montecarlo.py"), "from bioloid.simulation.loop import simulate\n"),
]


def test_the_old_layout_fails_the_new_order() -> None:
    """The checker is not vacuous: the old layout's dynamics → robots edge is an upward
    import under the new order, though the old order allowed it."""
    assert upward_imports(OLD_TREE, OLD_LAYERS) == []
    assert upward_imports(OLD_TREE) == ["dynamics/chain.py imports bioloid.robots.model"]


def test_a_study_imported_by_simulation_fails() -> None:
    tree = [(Path("simulation/loop.py"), "from bioloid.studies.scenarios import SCENARIOS\n")]
    assert upward_imports(tree) == ["simulation/loop.py imports bioloid.studies.scenarios"]


def test_a_module_outside_every_layer_is_refused() -> None:
    with pytest.raises(AssertionError, match=r"bioloid\.nowhere"):
        upward_imports([(Path("nowhere.py"), "import numpy\n")])
