"""Results folders, written whole or not at all.

A folder is written into a hidden sibling holding an INCOMPLETE marker and
renamed into place only once complete, so an interrupted run never leaves a
result that looks finished. An existing folder is replaced only if it looks
like results of the same kind (it holds one of their files), never a folder
of the user's.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Callable

from orchestrator.errors import ConfigError

__all__ = ["MARKER", "clear_previous", "write_folder"]

MARKER = "INCOMPLETE"


def _check_replaceable(out: Path, result_files: tuple[str, ...]) -> None:
    if not out.is_dir():
        raise ConfigError(f"--out {out}: is a file, not a results folder")
    files = (*result_files, MARKER)
    if any(out.iterdir()) and not any((out / name).exists() for name in files):
        raise ConfigError(f"--out {out}: exists and holds no {' or '.join(files)}, so it is not "
                          "a results folder; refusing to replace it (choose another --out)")


def clear_previous(out: Path, result_files: tuple[str, ...]) -> None:
    """Remove an earlier run's results so none outlive a failed new run (ConfigError,
    and nothing removed, if `out` does not look like results)."""
    out = Path(out)
    if out.exists():
        _check_replaceable(out, result_files)
        shutil.rmtree(out)


def write_folder(out: Path, write: Callable[[Path], list[str]], result_files: tuple[str, ...]) -> list[str]:
    """Call write(folder) on a hidden sibling of `out`, then put it in place of `out`;
    returns what write returned (the file names)."""
    out = Path(out)
    if out.exists():
        _check_replaceable(out, result_files)  # before any work, and again below
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot be created ({exc.strerror or exc})") from None
    partial = out.parent / f".{out.name}.partial-{os.getpid()}"
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir()
    (partial / MARKER).write_text("This folder is being written or its run was interrupted; "
                                  "its contents are not a complete result.\n")
    try:
        files = write(partial)
        (partial / MARKER).unlink()
        clear_previous(out, result_files)
        partial.rename(out)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return files
