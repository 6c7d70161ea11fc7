"""Conventions every ``bioloid`` command keeps, checked on the whole command tree.

Walks the typer/click tree as registered (commands added by any subsystem are checked as
they appear): ``--help`` works and shows an ``Example:``; commands that print results take
``--json``; exit codes mean 0 ok, 1 the run failed, 2 bad input, with one-line errors.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import pytest
import typer

from bioloid.cli.main import app, main

# Commands that print no results (so need no --json), each with the reason.
NO_RESULTS = {
    "bus serve": "a long-running server; it prints where it listens, then serves until stopped",
}


def _walk(cmd: Any, path: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], Any]]:
    subs = getattr(cmd, "commands", None)
    if subs is None:
        yield path, cmd
        return
    yield path, cmd
    for name, sub in sorted(subs.items()):
        yield from _walk(sub, (*path, name))


TREE = list(_walk(typer.main.get_command(app)))
LEAVES = [(p, c) for p, c in TREE if getattr(c, "commands", None) is None]
GROUPS = [(p, c) for p, c in TREE if getattr(c, "commands", None) is not None]


def _ids(items: list[tuple[tuple[str, ...], Any]]) -> list[str]:
    return [" ".join(p) or "bioloid" for p, _ in items]


def test_the_tree_holds_the_core_commands() -> None:
    names = {" ".join(p) for p, _ in LEAVES}
    # the lead's core and this subsystem's command; others add theirs
    assert {"linearize", "lqr", "model show", "view"} <= names
    assert len(LEAVES) >= 4


@pytest.mark.parametrize(("path", "cmd"), LEAVES, ids=_ids(LEAVES))
def test_help_shows_an_example(path: tuple[str, ...], cmd: Any, capsys) -> None:
    assert main([*path, "--help"]) == 0
    out = capsys.readouterr().out
    assert "Example:" in out, f"`bioloid {' '.join(path)} --help` shows no Example: line"
    example = (cmd.help or "").split("Example:", 1)[-1].strip().splitlines()[0]
    assert example.startswith("bioloid " + " ".join(path)), example


@pytest.mark.parametrize(("path", "cmd"), GROUPS, ids=_ids(GROUPS))
def test_groups_have_help(path: tuple[str, ...], cmd: Any, capsys) -> None:
    assert main([*path, "--help"]) == 0
    out = capsys.readouterr().out
    assert "Usage:" in out
    for name in cmd.commands:
        assert name in out


@pytest.mark.parametrize(("path", "cmd"), LEAVES, ids=_ids(LEAVES))
def test_commands_that_print_results_take_json(path: tuple[str, ...], cmd: Any) -> None:
    opts = {
        o for p in cmd.params for o in (*getattr(p, "opts", ()), *getattr(p, "secondary_opts", ()))
    }
    key = " ".join(path)
    if key in NO_RESULTS:
        assert "--json" not in opts, f"{key} has --json now: remove it from NO_RESULTS"
        return
    assert "--json" in opts, f"`bioloid {key}` prints results but has no --json"


def test_exempt_commands_exist() -> None:
    names = {" ".join(p) for p, _ in LEAVES}
    stale = set(NO_RESULTS) - names
    assert not stale, f"NO_RESULTS names commands that do not exist: {stale}"


def test_version(capsys) -> None:
    import bioloid

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"bioloid {bioloid.__version__}"


@pytest.mark.parametrize(
    "argv", [["view", "--bogus"], ["view"], ["no-such-command"], ["lqr", "--bogus-option", "1"]]
)
def test_usage_errors_exit_2_with_one_error_line(argv: list[str], capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert len([ln for ln in err.splitlines() if ln.startswith("Error:")]) == 1, err


def test_bad_input_exits_2_with_one_line(tmp_path, capsys) -> None:
    assert main(["view", str(tmp_path / "missing.mjcf")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: MJCF file ")
    assert "missing.mjcf" in err


def test_run_failed_exits_1_with_one_line(monkeypatch, capsys) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", "gymnast"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: no display")


def test_view_info_json_is_the_robot_data(capsys) -> None:
    from bioloid.robots import load_chain_robot

    assert main(["view", "gymnast", "--info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    robot = load_chain_robot("gymnast")
    assert info["joints"] == [j.name for j in robot.joints]
    assert info["actuators"] == [j.name for j in robot.joints if j.actuated]
    assert info["total_mass"] == pytest.approx(sum(lk.mass for lk in robot.links), rel=1e-9)
    assert "side" in info["cameras"]


WITH_CONFIG = [(p, c) for p, c in LEAVES if any(par.name == "config" for par in c.params)]


@pytest.mark.parametrize(("path", "cmd"), WITH_CONFIG, ids=_ids(WITH_CONFIG))
def test_config_files_take_every_option_a_flag_has(path, cmd, tmp_path, monkeypatch) -> None:
    """What the command allows in its --config file is every one of its flags."""
    import bioloid.config

    seen: dict[str, set[str]] = {}

    class _Stop(Exception):
        pass

    def spy(file, allowed, section=None, *, types=None):  # stands in for load_config
        seen["allowed"] = {a.replace("-", "_") for a in allowed}
        seen["typed"] = {a.replace("-", "_") for a in (types or {})}
        raise _Stop

    monkeypatch.setattr(bioloid.config, "load_config", spy)
    exp = tmp_path / "exp.toml"
    exp.write_text("", encoding="utf-8")
    with pytest.raises(_Stop):
        main([*path, "--config", str(exp)])
    flags = {
        p.name
        for p in cmd.params
        if p.name not in ("config", "json_out", "json", "help")
        and getattr(p, "opts", None)
        and p.opts[0].startswith("--")
    }
    missing = flags - seen["allowed"]
    assert not missing, f"`bioloid {' '.join(path)} --config` cannot set {sorted(missing)}"
    untyped = flags - seen["typed"]  # a value of the wrong type must be refused, not used
    assert not untyped, f"`bioloid {' '.join(path)} --config` does not check {sorted(untyped)}"
