"""The command line's progress bars (tqdm, on stderr): a simulation's macro steps, driven
by the master's progress callback, a large file's bytes as it is read (the measurements
of identify-road), and a sweep's points, driven by the study's executor (neither the
master, the readers nor the study print anything themselves)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
import sys
from contextlib import contextmanager

__all__ = ["step_bar", "read_bar", "SweepBar"]


@contextmanager
def step_bar(enabled: bool = True) -> Iterator[Callable[[int, int], None] | None]:
    """Yield a progress(done, total) callback for `simulate` that draws a bar
    (None when not enabled); the bar is closed on leaving, also when the run fails."""
    if not enabled:
        yield None
        return
    from tqdm import tqdm  # imported only when a bar is asked for
    bars = []

    def progress(done: int, total: int) -> None:
        if not bars:
            bars.append(tqdm(total=total, unit="step", unit_scale=True, leave=False, disable=None))  # off off-terminal
        bars[0].update(done - bars[0].n)

    try:
        yield progress
    finally:
        for bar in bars:
            bar.close()


@contextmanager
def read_bar(enabled: bool = True) -> Iterator[Callable[[int, int], None] | None]:
    """Yield a progress(bytes read, size) callback for a file reader that draws a bar once a
    read lasts over a second (None when not enabled); closed on leaving."""
    if not enabled:
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(total=0, unit="B", unit_scale=True, unit_divisor=1024, desc="reading", leave=False,
               disable=None, delay=1.0, file=sys.stderr)  # off off-terminal; short reads show nothing

    def progress(done: int, size: int) -> None:
        bar.total = size
        bar.update(done - bar.n)

    try:
        yield progress
    finally:
        bar.close()


class SweepBar:
    """A sweep's points as a bar (study.execute.Progress): done, failed, and the rate."""

    def start(self, name: str, total: int, done: int, failed: int) -> None:
        from tqdm import tqdm  # imported only when a bar is drawn

        self.failed = failed
        self.bar = tqdm(total=total, initial=done, desc=f"sweep {name}", unit="pt", file=sys.stderr,
                        dynamic_ncols=True, smoothing=0.1)
        self.bar.set_postfix(failed=failed, refresh=False)

    def advance(self, failed: bool) -> None:
        self.failed += failed
        self.bar.set_postfix(failed=self.failed, refresh=False)
        self.bar.update(1)

    def finish(self) -> None:
        self.bar.close()
