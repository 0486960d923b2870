"""Progress on stderr, fit for a terminal and for a log.

On a terminal a bar is redrawn in place (tqdm's carriage returns) and ends with a
newline. In a log file or a pipe carriage returns would run the updates together
into one garbled line, so there each update is a whole line: at the start, at every
tenth of the total and at the end.
"""

from __future__ import annotations

import sys
from typing import Any, Iterable, TextIO

from tqdm import tqdm

__all__ = ["LOG_STEPS", "progress_bar", "RunProgress"]

#: A bar written to a log writes a line at every 1 / LOG_STEPS of its total.
LOG_STEPS = 10


class _LogBar(tqdm):
    """A tqdm bar that writes whole lines, never a carriage return: at each 1 / LOG_STEPS of its total, and its last state."""

    def __init__(self, *args, **kwargs):
        self._written = None  # (step, n) of the last line written
        super().__init__(*args, **kwargs)

    def _step(self) -> int:
        return int(self.n * LOG_STEPS / self.total) if self.total else 0

    def display(self, msg=None, pos=None) -> bool:
        if msg is not None:  # tqdm clearing its line: a log keeps its lines
            return False
        if self._written is None or self._step() != self._written[0]:
            self._write_line()
        return True

    def _write_line(self) -> None:
        self._written = (self._step(), self.n)
        self.fp.write(f"{self}\n")
        self.fp.flush()

    def close(self) -> None:
        if not self.disable and (self._written is None or self._written[1] != self.n):
            self._write_line()
        self.leave = False  # the last line is written: tqdm's own ending would add an empty one
        super().close()


def progress_bar(iterable: Iterable | None = None, *, enabled: bool = True, file: TextIO | None = None, **options: Any) -> tqdm:
    """A tqdm progress bar on ``file`` (default stderr): redrawn in place on a terminal, whole lines in a log.

    Args:
        iterable: what the bar iterates over, as tqdm's.
        enabled: False makes a bar that writes nothing.
        file: where the bar is written (default stderr).
        options: tqdm's other options (total, desc, unit, bar_format, ...).
    """
    file = sys.stderr if file is None else file
    terminal = getattr(file, "isatty", lambda: False)()
    return (tqdm if terminal else _LogBar)(iterable, file=file, disable=not enabled, **options)


class RunProgress:
    """The ``progress(t, t_end)`` callback of a run [s] (:func:`~cybhand_drake.simulation.simulate`) as a bar.

    The bar opens at the run's first check, so a run refused before it starts leaves
    no line; :meth:`close` (or leaving the ``with`` block) ends it.

    Args:
        what: the bar's label, e.g. "simulating".
        enabled: False writes nothing.
    """

    FORMAT = "{desc} {n:6.2f} / {total:.2f} s"

    def __init__(self, what: str, enabled: bool = True, file=None):
        self._what, self._enabled, self._file = what, enabled, file
        self._bar = None

    def __call__(self, t: float, t_end: float) -> None:
        if self._bar is None:
            self._bar = progress_bar(total=t_end, desc=self._what, bar_format=self.FORMAT, enabled=self._enabled,
                                     file=self._file)  # fmt: skip
        self._bar.update(t - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> "RunProgress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
