"""
Progress of counted work on stderr: refreshed in place on a terminal, plain lines otherwise.

stdout stays the command's result (tables, JSON), so ``sdbm sweep --json > f`` still shows
progress.
"""

from __future__ import annotations

import sys
import time


class Progress:
    """
    ``with Progress(total, "sweep") as p.

    ... p.step("fig7")`` -> ``sweep [3/8] fig7 (12 s)``.
    """

    def __init__(self, total: int, label: str, stream=None):
        self.total, self.label, self.n = total, label, 0
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.t0 = time.monotonic()

    def step(self, what: str) -> None:
        """Say that item ``what`` starts (the count is of items started)."""
        self.n += 1
        line = f'{self.label} [{self.n}/{self.total}] {what} ({time.monotonic() - self.t0:.0f} s)'
        if self.tty:
            self.stream.write('\r\033[K' + line)
        else:
            self.stream.write(line + '\n')
        self.stream.flush()

    def __enter__(self) -> 'Progress':
        return self

    def __exit__(self, *exc) -> None:
        if self.tty:
            self.stream.write(
                f'\r\033[K{self.label}: {self.n} done in {time.monotonic() - self.t0:.0f} s\n'
            )
            self.stream.flush()
