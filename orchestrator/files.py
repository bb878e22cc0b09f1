"""Files written whole or not at all."""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

__all__ = ["replaced_whole"]


@contextmanager
def replaced_whole(path, mode: str = "w", **options):
    """Write a hidden file beside `path` (``open`` `mode` and `options`), which replaces
    `path` when the block ends and is removed if the block raises, so that `path` is
    never seen half written. The file has mkstemp's private mode until the caller
    changes it (``os.fchmod``)."""
    path = Path(path)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, mode, **options) as out:
            yield out
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
