"""What every picture shares: a headless matplotlib figure, its formats, an atomic save.

The plot modules (:mod:`bioloid.viz.trajectory_plot`, then :mod:`bioloid.viz.plots`, which
re-exports it) build on this module, so neither imports the other back;
:func:`check_format` is also the suffix check of the video and the HTML page.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from bioloid.errors import InputError
from bioloid.io import atomic_path

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["FIGURE_FORMATS", "check_format", "new_figure", "save_figure"]

FIGURE_FORMATS = (".png", ".pdf", ".svg")
"""The file suffixes :func:`save_figure` writes."""


def check_format(
    path: str | Path, formats: Sequence[str], kind: str, expected: str | None = None
) -> Path:
    """Refuse a file name whose suffix is not one of ``formats`` (case-insensitive).

    Parameters
    ----------
    path
        The file to be written.
    formats
        The suffixes accepted, with their dot (``".png"``).
    kind
        What the file is, for the message: ``figure``, ``video``, ``page``.
    expected
        What the message says is expected; default ``one of`` the formats.

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path` (its folder is not checked here).

    Raises
    ------
    InputError
        ``unsupported KIND format '.jpg' for PATH; expected ...``.
    """
    path = Path(path)
    if path.suffix.lower() not in formats:
        raise InputError(
            f"unsupported {kind} format {path.suffix or '(none)'!r} for {path}; "
            f"expected {expected or 'one of ' + ', '.join(formats)}"
        )
    return path


def new_figure(width: float, height: float) -> Figure:
    """A matplotlib figure of ``width`` × ``height`` inches, constrained layout, no pyplot.

    Parameters
    ----------
    width, height
        The size in inches.
    """
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def save_figure(fig: Figure, path: str | Path, *, dpi: int = 150) -> Path:
    """Save ``fig`` to ``path`` atomically; the suffix picks the format.

    Parameters
    ----------
    fig
        The figure.
    path
        The file: ``.png``, ``.pdf`` or ``.svg``.
    dpi
        Resolution of raster formats (dots per inch).

    Returns
    -------
    Path
        ``path``, written in full.

    Raises
    ------
    InputError
        A suffix not in :data:`FIGURE_FORMATS`, a folder that is missing or read-only.
        No partial file is left behind.
    """
    path = check_format(path, FIGURE_FORMATS, "figure")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lower()[1:], bbox_inches="tight")
    return path
