"""The console: permanent lines, and on a terminal one status line below them that is redrawn in place.

On a terminal the status line is written after a carriage return and erased to the end of the line (ANSI
``EL``), cut to the terminal's width so that it never wraps; a permanent line first erases it and then redraws it
below. A thread redraws it once a second, so that its clock moves while a long job runs. Elsewhere (a pipe, a
file) there is no status line: the handler writes its progress as permanent lines.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from typing import TextIO

__all__ = ["Console"]

_ERASE = "\r\x1b[K"
_COLORS = {"error": "\x1b[31m", "warning": "\x1b[33m"}
_RESET = "\x1b[0m"


class Console:
    """Lines on ``stream``; a status line (``status``, a function of nothing that gives its text) if ``tty``."""

    def __init__(self, stream: TextIO, tty: bool, color: bool):
        self.stream, self.tty, self.color = stream, tty, color and tty
        self._status: Callable[[], str] | None = None
        self._shown = False
        self.lock = threading.RLock()
        self._stop = threading.Event()
        self._ticker: threading.Thread | None = None

    def _width(self) -> int:
        try:
            return os.get_terminal_size(self.stream.fileno()).columns
        except (OSError, ValueError, AttributeError):
            return 80

    def _draw(self) -> None:
        if self.tty and self._status is not None:
            text = self._status()[: max(self._width() - 1, 10)]
            self.stream.write(_ERASE + text)
            self.stream.flush()
            self._shown = True

    def _erase(self) -> None:
        if self._shown:
            self.stream.write(_ERASE)
            self._shown = False

    def print(self, text: str, kind: str = "") -> None:
        """A permanent line (or lines); ``kind`` ``error`` or ``warning`` colours it on a terminal."""
        with self.lock:
            self._erase()
            if self.color and kind in _COLORS:
                text = _COLORS[kind] + text + _RESET
            self.stream.write(text + "\n")
            self._draw()
            self.stream.flush()

    def status(self, text: Callable[[], str] | None) -> None:
        """Show ``text()`` as the status line from now on (None: none), redrawn now and once a second."""
        with self.lock:
            self._status = text
            if text is None:
                self._erase()
                self.stream.flush()
                return
            self._draw()
        if self.tty and self._ticker is None:
            self._ticker = threading.Thread(target=self._tick, daemon=True, name="progress line")
            self._ticker.start()

    def refresh(self) -> None:
        with self.lock:
            self._draw()

    def _tick(self) -> None:
        while not self._stop.wait(1.0):
            self.refresh()

    def close(self) -> None:
        """Erase the status line and stop its thread."""
        self._stop.set()
        self.status(None)
