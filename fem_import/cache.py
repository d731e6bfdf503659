"""What activemirror keeps in its cache, and pruning it.

The cache root (:func:`~activemirror.fem_import.mystran.cache_root`, ``$ACTIVEMIRROR_CACHE`` or
``~/.cache/activemirror``) holds one folder per kind: ``mystran/`` (one run folder per deck hash, see
:mod:`.mystran`) and ``plants/`` (reduced plants of the studies, one file each). Everything in it can be rebuilt;
it only saves time. An entry's *last use* is the modification time of its completion marker (touched on every
reuse) or, for plain files, of the file itself.

Pruning removes least recently used entries first. A MYSTRAN run folder is removed only while holding its lock
(:func:`.mystran.run_mystran` holds it while it runs), and one that is busy is skipped, so pruning never deletes
results another process is writing or reading.
"""

from __future__ import annotations

import fcntl
import logging
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from activemirror.errors import ConfigError

__all__ = ["CacheEntry", "cache_entries", "prune_cache", "touch_used", "run_lock_path", "CACHE_KINDS", "DONE_MARKER"]

logger = logging.getLogger(__name__)

#: Sub-folders of the cache root, one per kind of cached result.
CACHE_KINDS = ("mystran", "plants")
#: Completion marker of a MYSTRAN run folder (written last, atomically, by :func:`.mystran.run_mystran`).
DONE_MARKER = "activemirror-run.done"


def run_lock_path(folder: Path) -> Path:
    """Lock file of a MYSTRAN run folder (held by :func:`.mystran.run_mystran` while it looks up or runs)."""
    return folder.with_suffix(".lock")


@dataclass(frozen=True)
class CacheEntry:
    """One cached result.

    Attributes
    ----------
    kind : str
        One of :data:`CACHE_KINDS`.
    path : Path
        The run folder or file.
    size_bytes : int
    last_used : float
        POSIX time [s] of the last use (see module docstring).
    complete : bool
        False for a MYSTRAN folder without its completion marker (a failed or running deck).
    """

    kind: str
    path: Path
    size_bytes: int
    last_used: float
    complete: bool


def _tree_size(path: Path) -> int:
    if path.is_file():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file() and not p.is_symlink())


def _entry(kind: str, path: Path) -> CacheEntry:
    marker = path / DONE_MARKER
    if path.is_dir():
        complete = marker.is_file() if kind == "mystran" else True
        last_used = (marker if marker.is_file() else path).stat().st_mtime
    else:
        complete, last_used = True, path.stat().st_mtime
    return CacheEntry(kind=kind, path=path, size_bytes=_tree_size(path), last_used=last_used, complete=complete)


def cache_entries(root: Path) -> list[CacheEntry]:
    """Every cached result under ``root``, least recently used first (lock files are not entries)."""
    entries = []
    for kind in CACHE_KINDS:
        folder = root / kind
        if not folder.is_dir():
            continue
        for path in folder.iterdir():
            if path.suffix == ".lock" or path.name.endswith(".tmp"):
                continue
            entries.append(_entry(kind, path))
    return sorted(entries, key=lambda e: e.last_used)


def _remove(entry: CacheEntry) -> bool:
    """Remove one entry; a MYSTRAN folder only under its lock, skipped (False) if another process holds it."""
    if entry.kind != "mystran" or not entry.path.is_dir():
        entry.path.unlink() if entry.path.is_file() else shutil.rmtree(entry.path)
        return True
    lock = run_lock_path(entry.path)
    with open(lock, "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            logger.info("skipped %s: in use by another process", entry.path)
            return False
        try:
            shutil.rmtree(entry.path)
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
    lock.unlink(missing_ok=True)
    return True


def prune_cache(root: Path, *, max_bytes: int | None = None, older_than_s: float | None = None,
                incomplete: bool = False, dry_run: bool = False, now: float | None = None) -> list[CacheEntry]:
    """Remove cached results, least recently used first; return the entries removed (or, dry, to be removed).

    Parameters
    ----------
    root : Path
        Cache root.
    max_bytes : int, optional
        Remove the oldest entries until the rest takes at most this many bytes.
    older_than_s : float, optional
        Remove every entry last used more than this many seconds ago.
    incomplete : bool
        Also remove MYSTRAN folders without a completion marker (failed runs kept for inspection).
    dry_run : bool
        Only report what would be removed.
    now : float, optional
        Current POSIX time [s] (for tests); default ``time.time()``.

    Raises
    ------
    ConfigError
        If no criterion is given or one is negative.
    """
    if max_bytes is None and older_than_s is None and not incomplete:
        raise ConfigError("cache prune: give --max-gb, --older-than-days or --incomplete (nothing is removed otherwise)")
    for name, value in (("max size", max_bytes), ("age", older_than_s)):
        if value is not None and value < 0:
            raise ConfigError(f"cache prune: the {name} must be ≥ 0 (got {value})")
    now = time.time() if now is None else now
    entries = cache_entries(root)
    chosen = [e for e in entries if (older_than_s is not None and now - e.last_used > older_than_s)
              or (incomplete and not e.complete)]
    if max_bytes is not None:
        kept = [e for e in entries if e not in chosen]
        total = sum(e.size_bytes for e in kept)
        for e in kept:  # least recently used first
            if total <= max_bytes:
                break
            chosen.append(e)
            total -= e.size_bytes
    if dry_run:
        return chosen
    return [e for e in chosen if _remove(e)]


def touch_used(path: Path) -> None:
    """Mark a cached entry (a completion marker or a file) as used now."""
    try:
        os.utime(path)
    except OSError:  # read-only cache: the entry simply keeps its old date
        pass
