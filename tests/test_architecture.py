"""The layering of STYLE.md: a module imports only from its own layer or the layers below.

bytes (protocol) → bus → servo → robots → dynamics → control (and motions, RoboPlus pages
played as a controller) → identification → simulation
→ viz → cli; ``errors``, ``units``, ``io`` and ``config`` are foundations usable everywhere.
The one sanctioned upward edge is the bus's use of the servo *interface* (a Protocol): the
virtual bus runs whatever servo model it is handed.
"""

from __future__ import annotations

import ast
from pathlib import Path

import bioloid

LAYERS = [
    {"errors", "units", "io", "config", "__init__", "__version__"},
    {"protocol"},
    {"bus"},
    {"servo"},
    {"robots"},
    {"dynamics"},
    {"control", "motions"},
    {"identification"},
    {"simulation"},
    {"viz"},
    {"cli"},
]
ALLOWED = {("bus", "bioloid.servo.interface")}
ROOT = Path(bioloid.__file__).parent


def layer_of(top: str) -> int:
    for i, names in enumerate(LAYERS):
        if top in names:
            return i
    raise AssertionError(f"module bioloid.{top} is in no layer of STYLE.md")


def imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append(node.module)
            if node.module == "bioloid":
                found += [f"bioloid.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            found += [a.name for a in node.names]
    return [m for m in found if m.startswith("bioloid.")]


def test_every_import_goes_down_the_layers() -> None:
    bad = []
    files = sorted(ROOT.rglob("*.py"))
    assert len(files) > 20
    for f in files:
        rel = f.relative_to(ROOT)
        top = rel.parts[0].removesuffix(".py")
        mine = layer_of(top)
        for mod in imports(f):
            target = mod.split(".")[1]
            if layer_of(target) > mine and (top, mod) not in ALLOWED:
                bad.append(f"{rel} imports {mod}")
    assert not bad, "upward imports:\n" + "\n".join(bad)
