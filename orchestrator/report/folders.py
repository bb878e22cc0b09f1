"""Results folders that cannot destroy anything else, and survive any failed run.

A folder this tool writes carries MARKER, a JSON file naming the tool, the
format and the files it wrote. An existing `out` is replaced only if it holds
that marker and nothing but the files the marker lists; any other existing
path (a user's folder, the current folder, a file) is refused, so nothing of
the user's is ever removed.

The new result is written into a hidden sibling `.NAME.partial-PID` (holding
an INCOMPLETE note, never the marker) and swapped in only once complete: the
old folder is renamed to `.NAME.previous-PID`, the new one renamed in, then
the old one's listed files removed. A run that fails, is interrupted or killed
therefore leaves the previous result exactly as it was; the hidden siblings of
a killed run are cleaned (or, if killed mid-swap, the old result put back) by
`prepare` at the next start.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Callable

from orchestrator.errors import ConfigError, EnvironmentFault

__all__ = ["MARKER", "INCOMPLETE", "prepare", "write_folder"]

MARKER = ".suspension-cosim-results"
INCOMPLETE = "INCOMPLETE"
_TOOL, _FORMAT = "suspension-cosim", 1


def _listed_files(out: Path) -> list[str] | None:
    """The files the marker of `out` lists, or None if `out` has no valid marker of this tool."""
    marker = out / MARKER
    if marker.is_symlink() or not marker.is_file():
        return None
    try:
        content = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not isinstance(content, dict) or content.get("tool") != _TOOL:
        return None
    files = content.get("files")
    if not isinstance(files, list) or not all(isinstance(f, str) and f and "/" not in f and f not in (".", "..")
                                              for f in files):
        return None
    return files


def _check_replaceable(out: Path, shown: Path) -> list[str]:
    """The files to remove when replacing an existing `out`; ConfigError (named as the user
    gave it, `shown`) if `out` is anything but a results folder of this tool holding only them."""
    if not out.is_dir():
        raise ConfigError(f"--out {shown}: is a file, not a results folder; choose another --out")
    here = Path.cwd().resolve()
    if here == out or out in here.parents:
        raise ConfigError(f"--out {shown}: is the current folder or holds it; choose another --out")
    files = _listed_files(out)
    if files is None:
        raise ConfigError(f"--out {shown}: exists and is not a results folder of this tool (no {MARKER} "
                          "marker); choose another --out")
    # Refused rather than kept: the user decides what happens to a file this tool did not write.
    foreign = sorted(p.name for p in out.iterdir() if p.name not in {*files, MARKER} or p.is_dir())
    if foreign:
        raise ConfigError(f"--out {shown}: holds {', '.join(foreign)}, which this tool did not write; "
                          "move it away or choose another --out")
    return files


def _remove_results(folder: Path, files: list[str]) -> None:
    """Remove the listed files and the marker of a results folder, then the folder if it is empty."""
    try:
        for name in (*files, MARKER):
            (folder / name).unlink(missing_ok=True)
        folder.rmdir()
    except OSError:
        pass  # e.g. something else appeared in it: kept, never removed with it


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's process
    return True


def _clean_after_killed_runs(out: Path) -> None:
    """Remove the hidden partial folders of runs that were killed, and put back a previous
    result moved aside by a run killed in the middle of its swap."""
    for sibling in out.parent.iterdir():  # not glob: a name may hold [ or *
        if not sibling.name.startswith(f".{out.name}."):
            continue
        kind, _, pid = sibling.name[len(out.name) + 2:].rpartition("-")
        if kind not in ("partial", "previous") or not pid.isdigit() or _alive(int(pid)) or not sibling.is_dir():
            continue
        if kind == "partial":
            shutil.rmtree(sibling, ignore_errors=True)
        elif not out.exists():
            sibling.rename(out)
        else:
            files = _listed_files(sibling)
            if files is not None:
                _remove_results(sibling, files)


def prepare(out: Path) -> None:
    """Check, before any work, that `out` can be written and, if it exists, replaced
    (ConfigError or EnvironmentFault if not); clean what killed runs left beside it."""
    shown, out = Path(out), Path(out).resolve()
    try:
        if out.exists() or out.is_symlink():
            _check_replaceable(out, shown)
        if out.parent.is_file():
            raise ConfigError(f"--out {shown}: {shown.parent} is a file, not a folder; choose another --out")
        out.parent.mkdir(parents=True, exist_ok=True)
        _clean_after_killed_runs(out)
        probe = _partial(out)  # the folder this run will write, made and removed: the parent takes writes
        shutil.rmtree(probe, ignore_errors=True)
        probe.mkdir()
        probe.rmdir()
    except OSError as exc:
        raise EnvironmentFault.writing(shown, exc) from exc


def _partial(out: Path) -> Path:
    return out.parent / f".{out.name}.partial-{os.getpid()}"


def write_folder(out: Path, write: Callable[[Path], list[str]]) -> list[str]:
    """Call write(folder) on a hidden sibling of `out`, then swap it in place of `out`;
    returns what write returned (the file names). On any failure `out` is as it was."""
    prepare(out)
    shown, out = Path(out), Path(out).resolve()
    partial = _partial(out)
    try:
        partial.mkdir()
        try:
            (partial / INCOMPLETE).write_text("This folder is being written or its run was interrupted; "
                                              "its contents are not a complete result.\n")
            files = write(partial)
            (partial / INCOMPLETE).unlink()
            (partial / MARKER).write_text(json.dumps({"tool": _TOOL, "format": _FORMAT, "files": files}) + "\n",
                                          encoding="utf-8")
            _swap_in(partial, out, shown)
        except BaseException:
            shutil.rmtree(partial, ignore_errors=True)
            raise
    except OSError as exc:
        raise EnvironmentFault.writing(shown, exc) from exc
    return files


def _swap_in(partial: Path, out: Path, shown: Path) -> None:
    """Rename `partial` to `out`; an existing `out` is moved aside first, put back if the
    rename fails, and its listed files removed once the new folder is in place."""
    if not (out.exists() or out.is_symlink()):
        partial.rename(out)
        return
    old_files = _check_replaceable(out, shown)  # again: the run may have taken long
    aside = out.parent / f".{out.name}.previous-{os.getpid()}"
    out.rename(aside)
    try:
        partial.rename(out)
    except BaseException:
        aside.rename(out)
        raise
    _remove_results(aside, old_files)
