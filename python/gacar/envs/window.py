"""A window that shows an environment's frames as it steps, for ``render_mode="human"``.

matplotlib, which gacar already needs, draws it with whichever interactive backend it
finds (TkAgg, QtAgg, GTK, macOS...), so human rendering adds no dependency. Where there
is no display (no ``DISPLAY`` on Linux, a server, a notebook's inline backend),
matplotlib falls back to a backend without windows: the window then warns once, when it
is made, that nothing will be shown, and shows nothing (the env still steps: a script
written on a desktop runs on a server, and Gymnasium's ``check_env``, which makes every
declared render mode, passes there). The window shows the env's own ``rgb_array``
frames, paced to the env's ``render_fps`` (real time: one step is 1/50 s).
"""

from __future__ import annotations

import time
import warnings
from typing import TYPE_CHECKING

import numpy as np

from gacar.errors import GacarWarning

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from matplotlib.image import AxesImage

_DPI = 100


class FrameWindow:
    """A window of ``size`` by ``size`` pixels titled ``title`` that shows frames at
    most ``fps`` a second; where matplotlib has no window to give, a
    :class:`~gacar.errors.GacarWarning` saying so and a window that is never open."""

    def __init__(self, size: int, fps: float, title: str) -> None:
        import matplotlib.pyplot as plt
        from matplotlib.backend_bases import FigureManagerBase

        self._figure: Figure | None = None
        self._interval = 1.0 / fps
        self._due = 0.0
        self._shown = False
        backend = plt.get_backend()  # resolves matplotlib's automatic choice
        figure = plt.figure(figsize=(size / _DPI, size / _DPI), dpi=_DPI)
        if type(figure.canvas.manager) is FigureManagerBase or "inline" in backend:
            plt.close(figure)
            warnings.warn(
                'render_mode="human" shows no window: matplotlib found no display to open '
                f"one on (its backend {backend!r} opens none; set DISPLAY, or MPLBACKEND to "
                'an interactive backend such as TkAgg); render_mode="rgb_array" gives the '
                "frames as arrays",
                GacarWarning,
                stacklevel=3,
            )
            return
        manager = figure.canvas.manager
        assert manager is not None  # pyplot's figures have one
        manager.set_window_title(title)
        axes = figure.add_axes((0.0, 0.0, 1.0, 1.0))
        axes.set_axis_off()
        self._figure = figure
        self._image: AxesImage = axes.imshow(np.zeros((size, size, 3), np.uint8))

    @property
    def image(self) -> np.ndarray:
        """The frame the window shows now."""
        return np.asarray(self._image.get_array())

    @property
    def is_open(self) -> bool:
        """Whether the window is open: not where there is no display, nor once closed
        (by the user too)."""
        import matplotlib.pyplot as plt

        return self._figure is not None and plt.fignum_exists(self._figure.number)

    def show(self, frame: np.ndarray) -> None:
        """Shows ``frame`` (``(size, size, 3)`` uint8), once the previous one has been
        shown for 1/fps s; nothing when the window is not open."""
        if self._figure is None or not self.is_open:
            return
        canvas = self._figure.canvas
        if not self._shown:
            self._figure.show()
            self._shown = True
        self._image.set_data(frame)
        canvas.draw_idle()
        # The window's events (a redraw, a resize, a close) handled while it waits.
        canvas.start_event_loop(max(self._due - time.perf_counter(), 1e-3))
        self._due = time.perf_counter() + self._interval

    def close(self) -> None:
        """Closes the window."""
        import matplotlib.pyplot as plt

        if self._figure is not None:
            plt.close(self._figure)
