"""A tqdm bar of a simulation's macro steps, driven by the master's progress
callback (the master itself prints nothing)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager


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
