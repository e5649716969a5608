"""matplotlib set up once: figures drawn by the Agg canvas (no display needed), saved as PNG.

matplotlib is imported only when a figure is made, so that ``import gacar`` never loads it.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure


def new_figure(**options: Any) -> Figure:
    """A figure with its Agg canvas (``figure.canvas``); ``options`` go to ``Figure``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(**options)
    FigureCanvasAgg(figure)
    return figure


@contextmanager
def png(path: str | Path, layout: str = "tight", **options: Any) -> Iterator[Figure]:
    """A new figure to draw on, written to ``path`` as a PNG when the block ends."""
    figure = new_figure(layout=layout, **options)
    yield figure
    figure.savefig(path, format="png")


def legend(*axes: Axes, loc: str) -> None:
    """One legend on the first of ``axes`` for the lines of all of them (twin axes)."""
    lines = [line for ax in axes for line in ax.get_lines()]
    axes[0].legend(lines, [line.get_label() for line in lines], loc=loc)
