"""The one progress display of long commands: a tqdm bar on stderr with rate and ETA, shown only
when stderr is a terminal (so JSON and JUnit on stdout, and logs, stay clean)."""

import sys
import time
from typing import TextIO

from typing import Any

from tqdm import tqdm

__all__ = ["Progress"]


class Progress:
    """Callable ``progress(done, total, label="")``: ``done`` steps of ``total`` are finished,
    ``label`` names what runs now. :meth:`done` closes the bar with the elapsed time."""

    def __init__(self, unit: str = "step", stream: TextIO | None = None) -> None:
        self.stream = stream or sys.stderr
        self.live = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.unit = unit
        self.start = time.perf_counter()
        self.bar: tqdm[Any] | None = None

    def __call__(self, done: int, total: int, label: str = "") -> None:
        if not self.live:
            return
        if self.bar is None:
            self.bar = tqdm(total=total, unit=self.unit, file=self.stream, leave=False,
                            dynamic_ncols=True)
        if self.bar.total != total:
            self.bar.total = total
        self.bar.n = done
        self.bar.set_description_str(label, refresh=False)
        self.bar.refresh()

    def done(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        if self.live:
            self.stream.write(f"done in {time.perf_counter() - self.start:.1f} s\n")
