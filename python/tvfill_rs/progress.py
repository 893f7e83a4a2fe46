"""Progress of a job on stderr, stage by stage: tqdm's bars on a terminal, plain lines
elsewhere (a pipe or a log file gets one line when a stage starts and one when it ends),
nothing when quiet."""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import IO, Any


class Progress:
    """Where a job reports its stages. ``Progress(False)`` reports nothing."""

    def __init__(self, enabled: bool = True, stream: IO[str] | None = None) -> None:
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.terminal = bool(getattr(self.stream, "isatty", lambda: False)())

    @staticmethod
    def of(progress: bool | Progress) -> Progress:
        """`progress` itself, or a new one, on or off."""
        return progress if isinstance(progress, Progress) else Progress(bool(progress))

    def line(self, text: str) -> None:
        print(f"tvfill: {text}", file=self.stream, flush=True)

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """A stage without steps of its own (reading, the field, detection, writing)."""
        if not self.enabled:
            yield
            return
        start = time.perf_counter()
        if self.terminal:
            from tqdm import tqdm

            with tqdm(desc=name, total=None, bar_format="{desc}: {elapsed}", file=self.stream, leave=True):
                yield
            return
        self.line(f"{name} ...")
        yield
        self.line(f"{name}: done in {time.perf_counter() - start:.1f} s")

    def steps(self, name: str, total: int, unit: str) -> Steps:
        """A stage of `total` steps (the holes), each reported with `Steps.done`."""
        return Steps(self, name, total, unit)


class Steps:
    """The steps of one stage: a tqdm bar on a terminal, a line per step elsewhere."""

    def __init__(self, progress: Progress, name: str, total: int, unit: str) -> None:
        self.progress, self.name, self.total, self.unit = progress, name, total, unit
        self.count = 0
        self.bar: Any = None
        if progress.enabled and progress.terminal:
            from tqdm import tqdm

            self.bar = tqdm(desc=name, total=total, unit=unit, file=progress.stream)

    def done(self, note: str) -> None:
        self.count += 1
        if self.bar is not None:
            self.bar.set_postfix_str(note, refresh=False)
            self.bar.update(1)
        elif self.progress.enabled:
            self.progress.line(f"{self.name}: {self.count}/{self.total} {self.unit}s ({note})")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
