"""Progress bars for long work: a rich bar on a terminal, silence in a pipe or under CI.

The rule is the command line's (``bioloid.cli.common.progress_enabled``): a bar only when
standard error is an interactive terminal and ``CI`` is not set. It is restated here because
``viz`` sits below ``cli`` in the layers and may not import from it.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator, Sized
from typing import TypeVar

T = TypeVar("T")

__all__ = ["progress", "progress_enabled"]


def progress_enabled() -> bool:
    """Whether a progress bar should be drawn: stderr is a terminal and ``CI`` is unset."""
    return sys.stderr.isatty() and not os.environ.get("CI")


def progress(
    iterable: Iterable[T],
    description: str,
    *,
    total: int | None = None,
    enabled: bool | None = None,
) -> Iterator[T]:
    """Iterate over ``iterable``, drawing a progress bar on a terminal.

    Parameters
    ----------
    iterable
        The work items; they are yielded unchanged and in order.
    description
        What is being done, shown left of the bar (e.g. ``"Monte Carlo"``).
    total
        Number of items, when ``iterable`` has no ``len()`` (a generator); without it the
        bar shows a spinner and a count.
    enabled
        Force the bar on or off; ``None`` (the default) asks :func:`progress_enabled`.

    Yields
    ------
    T
        The items of ``iterable``.

    Examples
    --------
    >>> sum(progress(range(4), "adding", enabled=False))
    6
    """
    if enabled is None:
        enabled = progress_enabled()
    if not enabled:
        yield from iterable
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        SpinnerColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    if total is None and isinstance(iterable, Sized):
        total = len(iterable)
    columns = (
        SpinnerColumn(),
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    from rich.console import Console

    with Progress(*columns, console=Console(stderr=True), transient=False) as bar:
        task = bar.add_task(description, total=total)
        for item in iterable:
            yield item
            bar.advance(task)
