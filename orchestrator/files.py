"""Files: written whole or not at all, and told apart by their content."""

from __future__ import annotations

import hashlib
import os
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path

from orchestrator.errors import EnvironmentFault

__all__ = ["replaced_whole", "sha256"]


def sha256(path) -> str:
    """The sha256 of a file's content, hex."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


@contextmanager
def replaced_whole(path, mode: str = "w", **options):
    """Write a hidden file beside `path` (``open`` `mode` and `options`), which replaces
    `path` when the block ends and is removed if the block raises, so that `path` is
    never seen half written. A symbolic link stays a link: the file it points to is
    replaced. The file keeps the permissions of the one it replaces (a new one gets
    the umask's). A write the system refuses is an EnvironmentFault."""
    path = Path(path)
    target = Path(os.path.realpath(path))
    try:
        handle, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as exc:
        raise EnvironmentFault.writing(path, exc) from exc
    try:
        with os.fdopen(handle, mode, **options) as out:
            os.fchmod(out.fileno(), stat.S_IMODE(target.stat().st_mode) if target.exists() else 0o666 & ~_umask())
            yield out
        os.replace(temporary, target)
    except OSError as exc:
        if exc.filename not in (None, temporary):
            raise  # about another file, one the block reads: not this write
        raise EnvironmentFault.writing(path, exc) from exc
    finally:
        Path(temporary).unlink(missing_ok=True)


def _umask() -> int:
    mask = os.umask(0o022)  # reading the umask means setting it: set it straight back
    os.umask(mask)
    return mask
