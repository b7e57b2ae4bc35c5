"""A plain-text progress bar on stderr, shared by ``erg simulate``, ``erg run`` and ``erg campaign``."""

from __future__ import annotations

import sys
import time

__all__ = ["ProgressBar"]


class ProgressBar:
    """Redrawn in place on a terminal, one line per 10 % otherwise (so that CI logs stay
    readable). Called as ``bar(done, total)``.

    Args:
        total: the quantity the bar counts up to, in ``unit`` (e.g. simulated seconds).
        verb: what is counted ("simulated", "run", "episodes done").
        unit: the unit written after the count ("s"; "" for a plain count).
        digits: decimals of the count.
    """

    WIDTH = 30

    def __init__(self, total: float, verb: str = "simulated", unit: str = "s", digits: int = 2):
        self.total = total
        self.verb = verb
        self.unit = unit
        self.digits = digits
        self.tty = sys.stderr.isatty()
        self.start = time.perf_counter()
        self.last_decile = -1

    def __call__(self, done: int, total: int) -> None:
        frac = done / total if total else 1.0
        if not self.tty:
            decile = int(frac * 10)
            if decile == self.last_decile:
                return
            self.last_decile = decile
        filled = int(frac * self.WIDTH)
        unit = f" {self.unit}" if self.unit else ""
        line = (
            f"[{'#' * filled}{'.' * (self.WIDTH - filled)}] {frac:4.0%}  "
            f"{frac * self.total:{4 + self.digits}.{self.digits}f}/{self.total:g}{unit} {self.verb}  "
            f"{time.perf_counter() - self.start:6.1f} s elapsed"
        )
        end = "\n" if not self.tty or done == total else ""
        print(("\r" if self.tty else "") + line, end=end, file=sys.stderr, flush=True)
