"""A sweep's point stores: ``<store>/<sweep>/<digest>.jsonl``, one JSON line per finished
point (flushed and fsync'ed). The digest covers everything a point's value depends on
except the point itself (the study kind says what), so each combination of settings keeps
its own file: changing a setting and changing it back finds the first file again. Its
first line repeats the digest; each record holds its point's key (its values as canonical
JSON) and its result or its error. A line that is not a point's record is ignored (its
point runs again); a restart starts the file afresh. The ``KEPT`` most recently used
stores of a sweep are kept. A store of the earlier layout, ``<store>/<sweep>.jsonl``, is
moved into the sweep's folder under its own digest when the sweep is next opened."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from orchestrator.errors import EnvironmentFault

__all__ = ["PointStore", "point_key", "digest", "open_store", "STORE_VERSION", "KEPT"]


#: Bumped whenever stored records would no longer mean what they did (2: unstable exact points
#: are infeasible, no longer stored with criteria).
STORE_VERSION = 2

#: How many stores (settings) of one sweep are kept, the most recently used.
KEPT = 16


def digest(described: dict) -> str:
    """A hex digest of what a sweep's points depend on (a JSON-able description), with the store's version."""
    text = json.dumps({"version": STORE_VERSION, **described}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def point_key(point: dict) -> str:
    """A point's identity: its values as canonical JSON (floats in full precision)."""
    return json.dumps({k: (float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v)
                       for k, v in sorted(point.items())}, sort_keys=True)


def _well_formed(record) -> bool:
    """Whether a stored line is a point's record: its key, and its result (done) or its error (failed)."""
    if not isinstance(record, dict) or not isinstance(record.get("key"), str):
        return False
    if record.get("status") == "done":
        return "result" in record  # any JSON value: what a result is, is the task's
    return record.get("status") == "failed" and isinstance(record.get("error"), str)


def open_store(folder: Path, name: str, digest: str, restart: bool = False) -> "PointStore":
    """The point store of sweep `name` under settings `digest`, in `folder` (see the module doc)."""
    sweep = Path(folder) / name
    sweep.mkdir(parents=True, exist_ok=True)
    earlier = Path(folder) / f"{name}.jsonl"
    if earlier.is_file():
        found = _header(earlier.read_bytes().split(b"\n", 1)[0]).get("digest")
        os.replace(earlier, sweep / f"{found if isinstance(found, str) and found.isalnum() else 'earlier'}.jsonl")
    store = PointStore(sweep / f"{digest}.jsonl", digest, restart)
    stores = sorted(sweep.glob("*.jsonl"), key=lambda p: p.stat().st_mtime, reverse=True)
    for old in stores[KEPT:]:
        if old != store.path:
            old.unlink(missing_ok=True)
    return store


def _header(line: bytes) -> dict:
    try:
        header = json.loads(line.decode("utf-8", errors="replace"))
    except json.JSONDecodeError:
        return {}
    return header if isinstance(header, dict) else {}


class PointStore:
    """The append-only record of a sweep's finished points (see the module doc)."""

    def __init__(self, path: Path | None, digest: str, restart: bool = False):
        self.path, self.digest, self.records = path, digest, {}
        self.added: set[str] = set()  # the keys recorded since it was opened (run now, failed ones again included)
        self.note = ""
        self._file = None
        if path is None:
            return
        try:
            self._open(path, restart)
        except OSError as exc:
            raise EnvironmentFault.writing(path, exc) from exc

    def _open(self, path: Path, restart: bool) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        matched = False
        if path.exists() and not restart:
            matched = self._load(path)
        elif restart and path.exists():
            self.note = "restarted: the stored points were discarded"
        if not matched:
            temporary = path.with_name(f".{path.name}.new-{os.getpid()}")
            temporary.write_text(json.dumps({"digest": self.digest, "version": STORE_VERSION}) + "\n",
                                 encoding="utf-8")
            os.replace(temporary, path)
            self.records = {}
        self._file = open(path, "a", encoding="utf-8")
        os.utime(path)  # used now: what `open_store` keeps the most recent of

    def _load(self, path: Path) -> bool:
        data = path.read_bytes()
        if data and not data.endswith(b"\n"):  # a line cut short by a kill: drop it
            data = data[:data.rfind(b"\n") + 1]
            with open(path, "r+b") as out:
                out.truncate(len(data))
        lines = data.decode("utf-8", errors="replace").splitlines()
        if _header(data.split(b"\n", 1)[0]).get("digest") != self.digest:
            self.note = ("the stored points were made under other settings (system, simulation, FMUs or "
                         "code): starting afresh")
            return False
        ignored = 0
        for line in lines[1:]:
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                record = None
            if _well_formed(record):
                self.records[record["key"]] = record
            else:
                ignored += 1
        if ignored:
            self.note = f"{ignored} stored record(s) not readable as points were ignored: their points run again"
        return True

    def add(self, records: list[dict]) -> None:
        for record in records:
            self.records[record["key"]] = record
            self.added.add(record["key"])
        if self._file is not None:
            try:  # a line cut short here (a full disk) is dropped when the store is next opened
                self._file.write("".join(json.dumps(r) + "\n" for r in records))
                self._file.flush()
                os.fsync(self._file.fileno())
            except OSError as exc:
                raise EnvironmentFault.writing(self.path, exc) from exc

    def close(self):
        if self._file is not None:
            try:
                self._file.close()
            except OSError:  # only what a failed `add` left buffered, and that failure was raised
                pass
            self._file = None
