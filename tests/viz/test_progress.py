"""Progress bars: drawn on a terminal, silent in a pipe or under CI."""

from __future__ import annotations

import io
import sys

import pytest

from bioloid.viz.progress import progress, progress_enabled


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_quiet_in_a_pipe(capsys: pytest.CaptureFixture[str], monkeypatch) -> None:
    monkeypatch.delenv("CI", raising=False)
    assert not progress_enabled()  # pytest's capture is not a terminal
    items = list(progress((i * i for i in range(5)), "squares"))
    assert items == [0, 1, 4, 9, 16]
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""


def test_on_a_terminal_but_not_under_ci(monkeypatch) -> None:
    monkeypatch.setattr(sys, "stderr", _Tty())
    monkeypatch.delenv("CI", raising=False)
    assert progress_enabled()
    monkeypatch.setenv("CI", "true")
    assert not progress_enabled()


def test_bar_shows_description_and_count(monkeypatch) -> None:
    tty = _Tty()
    monkeypatch.setattr(sys, "stderr", tty)
    assert list(progress(range(3), "Monte Carlo", enabled=True)) == [0, 1, 2]
    text = tty.getvalue()
    assert "Monte Carlo" in text
    assert "3/3" in text
