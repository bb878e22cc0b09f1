"""Files written whole or not at all."""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

from orchestrator.errors import EnvironmentFault

__all__ = ["replaced_whole"]


@contextmanager
def replaced_whole(path, mode: str = "w", **options):
    """Write a hidden file beside `path` (``open`` `mode` and `options`), which replaces
    `path` when the block ends and is removed if the block raises, so that `path` is
    never seen half written. The file has mkstemp's private mode until the caller
    changes it (``os.fchmod``). A write the system refuses is an EnvironmentFault."""
    path = Path(path)
    try:
        handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise EnvironmentFault.writing(path, exc) from exc
    try:
        with os.fdopen(handle, mode, **options) as out:
            yield out
        os.replace(temporary, path)
    except OSError as exc:
        if exc.filename not in (None, temporary):
            raise  # about another file, one the block reads: not this write
        raise EnvironmentFault.writing(path, exc) from exc
    finally:
        Path(temporary).unlink(missing_ok=True)
