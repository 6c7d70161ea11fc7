"""One registration path: every command module is imported by name and adds its commands to
the app it is given; a command module that cannot be imported stops the command line."""

from __future__ import annotations

import importlib
import pkgutil
import sys

import pytest
import typer

import bioloid.cli
from bioloid.cli import main as cli_main


def _registers() -> list[tuple[str | None, cli_main.Register]]:
    return [(None, r) for r in cli_main.COMMANDS] + [
        (name, r) for name, _help, regs in cli_main.GROUPS for r in regs
    ]


def test_every_module_with_commands_is_registered() -> None:
    modules = {
        info.name
        for info in pkgutil.iter_modules(bioloid.cli.__path__, "bioloid.cli.")
        if hasattr(importlib.import_module(info.name), "register")
    }
    registered = [r.__module__ for _group, r in _registers()]
    assert sorted(registered) == sorted(modules)
    assert len(set(registered)) == len(registered), "a module is registered twice"


@pytest.mark.parametrize(
    ("group", "register"), _registers(), ids=lambda v: getattr(v, "__module__", str(v))
)
def test_register_adds_to_the_app_it_is_given(group: str | None, register: object) -> None:
    def command_names(t: typer.Typer) -> list[str]:
        return [c.name or "" for c in t.registered_commands]

    root_before = command_names(cli_main.app)
    given = typer.Typer()
    register(given)  # type: ignore[operator]
    assert given.registered_commands, f"{register} added nothing to the app it was given"
    assert command_names(cli_main.app) == root_before  # nothing added anywhere else
    # and what it adds is what `bioloid [group]` serves
    tree = typer.main.get_command(cli_main.app)
    served = tree.commands[group].commands if group else tree.commands  # type: ignore[attr-defined]
    assert set(command_names(given)) <= set(served)


def test_a_command_module_that_cannot_be_imported_stops_the_command_line(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # as if bioloid/cli/view_cmd.py were broken or missing from the build
    monkeypatch.setitem(sys.modules, "bioloid.cli.view_cmd", None)
    monkeypatch.delattr(bioloid.cli, "view_cmd")
    monkeypatch.delitem(sys.modules, "bioloid.cli.main")
    with pytest.raises(ModuleNotFoundError, match=r"bioloid\.cli\.view_cmd"):
        importlib.import_module("bioloid.cli.main")
