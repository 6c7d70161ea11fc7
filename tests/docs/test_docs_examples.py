"""The docs' examples run: Python blocks, `$ bioloid ...` lines of console blocks, files.

The rules (docs/index.md): every ```python block runs (a page's blocks in order, one
namespace, an empty temporary folder) unless the line before it is ``<!-- not run: REASON
-->``; in a ```console block every ``$ bioloid`` line runs and must exit 0, or the code
given as ``# exit N``; an ``error:`` line shown after a command must match the command's
error up to a ``...``; a ```toml file=NAME block is written to NAME first.
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import pytest

from bioloid.cli.main import main

DOCS = Path(__file__).resolve().parents[2] / "docs"
PAGES = sorted(DOCS.glob("*.md"))
FENCE = re.compile(r"^(?P<indent>[ \t]*)(?P<ticks>`{3,})(?P<info>[^`]*)$")
NOT_RUN = re.compile(r"^\s*<!--\s*not run:\s*\S.*-->\s*$")
EXIT = re.compile(r"#\s*exit\s+(\d+)\s*$")


@dataclass(frozen=True)
class Block:
    info: str
    text: str
    line: int  # of the opening fence, 1-based
    not_run: bool


def blocks(page: Path) -> list[Block]:
    """The fenced blocks of a Markdown page (indented fences in lists included)."""
    lines = page.read_text(encoding="utf-8").splitlines()
    out: list[Block] = []
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, ticks, info = m["indent"], m["ticks"], m["info"].strip()
        prev = next((ln for ln in reversed(lines[:i]) if ln.strip()), "")
        body: list[str] = []
        j = i + 1
        while j < len(lines) and lines[j].strip() != ticks:
            ln = lines[j]
            body.append(ln[len(indent) :] if ln.startswith(indent) else ln.lstrip())
            j += 1
        if j == len(lines):
            raise AssertionError(f"{page.name}:{i + 1}: unclosed code fence")
        out.append(Block(info, "\n".join(body) + "\n", i + 1, bool(NOT_RUN.match(prev))))
        i = j + 1
    return out


def _runnable(page: Path) -> bool:
    return any(
        (b.info.split()[:1] == ["python"] and not b.not_run)
        or b.info.startswith("console")
        or b.info.startswith("toml file=")
        for b in blocks(page)
    )


def _run_console(page: Path, block: Block, capsys: pytest.CaptureFixture[str]) -> None:
    lines = block.text.splitlines()
    for k, line in enumerate(lines):
        if not line.startswith("$ bioloid"):
            continue
        where = f"{page.name}:{block.line + 1 + k}"
        m = EXIT.search(line)
        expected = int(m.group(1)) if m else 0
        argv = shlex.split(line[2:], comments=True)[1:]
        capsys.readouterr()
        rc = main(argv)
        out = capsys.readouterr()
        assert rc == expected, f"{where}: `{line[2:]}` exited {rc}, expected {expected}\n{out.err}"
        shown = []
        for follow in lines[k + 1 :]:
            if follow.startswith("$ "):
                break
            shown.append(follow)
        for want in (s for s in shown if s.startswith("error:")):
            prefix = want.split("...", 1)[0]
            assert out.err.startswith(prefix), f"{where}: error was {out.err!r}, doc shows {want!r}"
            assert out.err.count("\n") == 1, f"{where}: the error is not one line: {out.err!r}"


SLOW_PAGES = {"tutorial.md"}  # simulations, a video and a page: ~15 s on 2 cores


@pytest.mark.parametrize(
    "page",
    [
        pytest.param(p, marks=pytest.mark.slow) if p.name in SLOW_PAGES else p
        for p in PAGES
        if _runnable(p)
    ],
    ids=lambda p: p.name,
)
def test_examples_run(page: Path, tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": f"docs.{page.stem}"}
    for block in blocks(page):
        kind = block.info.split()[:1]
        if block.info.startswith("toml file="):
            name = block.info.split("=", 1)[1].strip()
            (tmp_path / name).write_text(block.text, encoding="utf-8")
        elif kind == ["python"] and not block.not_run:
            code = compile(block.text, f"{page.name}:{block.line + 1}", "exec")
            exec(code, namespace)
        elif kind == ["console"]:
            _run_console(page, block, capsys)


def test_docs_pages_link_to_pages_that_exist() -> None:
    missing = []
    for page in PAGES:
        for target in re.findall(r"\]\(([^)#\s]+\.md)(?:#[^)]*)?\)", page.read_text("utf-8")):
            if not (page.parent / target).exists():
                missing.append(f"{page.name} → {target}")
    assert not missing, f"links to missing pages: {missing}"


def test_every_command_is_in_the_cli_page() -> None:
    import typer

    from bioloid.cli.main import app

    def leaves(cmd, path=()):
        subs = getattr(cmd, "commands", None)
        if subs is None:
            yield " ".join(path)
            return
        for name, sub in subs.items():
            yield from leaves(sub, (*path, name))

    page = (DOCS / "cli.md").read_text(encoding="utf-8")
    absent = [c for c in leaves(typer.main.get_command(app)) if f"`bioloid {c}" not in page]
    assert not absent, f"docs/cli.md does not mention: {absent}"


def test_the_rules_are_kept_by_the_parser(tmp_path: Path) -> None:
    page = tmp_path / "p.md"
    page.write_text(
        "text\n\n```python\nx = 1\n```\n\n<!-- not run: needs a robot -->\n```python\nboom\n```\n"
        "\n* item\n\n  ```console\n  $ bioloid --version\n  ```\n",
        encoding="utf-8",
    )
    got = blocks(page)
    assert [(b.info, b.not_run, b.line) for b in got] == [
        ("python", False, 3),
        ("python", True, 8),
        ("console", False, 14),
    ]
    assert got[2].text == "$ bioloid --version\n"
