"""Pruning the cache (fem_import/cache.py): least recently used first, never a run another process holds.

The expected removals are worked out by hand from the sizes and dates the test gives each entry.
"""

from __future__ import annotations

import fcntl
import os

import pytest

from activemirror.errors import ConfigError
from activemirror.fem_import.cache import cache_entries, prune_cache

DAY_S = 86400.0
NOW = 1.0e9


def _run_folder(root, name, size, age_days, complete=True):
    folder = root / "mystran" / name
    folder.mkdir(parents=True)
    (folder / "model.F06").write_bytes(b"x" * size)
    marker = folder / ("activemirror-run.done" if complete else "model.ERR")
    marker.write_text("1.0\n")
    os.utime(marker, (NOW - age_days * DAY_S,) * 2)
    os.utime(folder, (NOW - age_days * DAY_S,) * 2)
    return folder


def _plant_file(root, name, size, age_days):
    path = root / "plants" / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"p" * size)
    os.utime(path, (NOW - age_days * DAY_S,) * 2)
    return path


@pytest.fixture
def cache(tmp_path):
    old = _run_folder(tmp_path, "old-aaaa", 1000, age_days=30)
    mid = _plant_file(tmp_path, "ffrf-1.pkl", 500, age_days=10)
    new = _run_folder(tmp_path, "new-bbbb", 2000, age_days=1)
    failed = _run_folder(tmp_path, "bad-cccc", 10, age_days=2, complete=False)
    (tmp_path / "mystran" / "new-bbbb.lock").write_text("")
    return tmp_path, {"old": old, "mid": mid, "new": new, "failed": failed}


def test_entries_are_listed_oldest_first_without_lock_files(cache):
    root, p = cache
    entries = cache_entries(root)
    assert [e.path for e in entries] == [p["old"], p["mid"], p["failed"], p["new"]]
    assert [e.complete for e in entries] == [True, True, False, True]
    assert entries[0].size_bytes == 1000 + len("1.0\n")


def test_size_limit_removes_the_least_recently_used_first(cache):
    root, p = cache
    # sizes: old 1004, mid 500, failed 14, new 2004; keeping ≤ 2100 bytes must drop old and mid (3522 → 2518 → 2018)
    removed = prune_cache(root, max_bytes=2100, now=NOW)
    assert [e.path for e in removed] == [p["old"], p["mid"]]
    assert not p["old"].exists() and not p["mid"].exists()
    assert p["new"].exists() and p["failed"].exists()


def test_age_and_incomplete_criteria(cache):
    root, p = cache
    dry = prune_cache(root, older_than_s=5 * DAY_S, incomplete=True, dry_run=True, now=NOW)
    assert {e.path for e in dry} == {p["old"], p["mid"], p["failed"]}
    assert all(path.exists() for path in p.values()), "a dry run removes nothing"
    prune_cache(root, older_than_s=5 * DAY_S, incomplete=True, now=NOW)
    assert [e.path for e in cache_entries(root)] == [p["new"]]


def test_a_run_held_by_another_process_is_skipped(cache):
    root, p = cache
    with open(p["old"].with_suffix(".lock"), "a") as handle:  # what run_mystran holds while it runs
        fcntl.flock(handle, fcntl.LOCK_EX)
        removed = prune_cache(root, older_than_s=5 * DAY_S, now=NOW)
    assert [e.path for e in removed] == [p["mid"]]
    assert p["old"].exists()


def test_prune_without_a_criterion_or_with_a_negative_one_is_refused(cache):
    root, _ = cache
    with pytest.raises(ConfigError, match="--max-gb"):
        prune_cache(root)
    with pytest.raises(ConfigError, match="≥ 0"):
        prune_cache(root, max_bytes=-1)


def test_cache_cli_info_and_dry_run(cache, monkeypatch, capsys):
    from activemirror.cli import main

    root, _ = cache
    monkeypatch.setenv("ACTIVEMIRROR_CACHE", str(root))
    assert main(["cache", "info"]) == 0
    out = capsys.readouterr().out
    assert "mystran" in out and "3 entries" in out and "(1 incomplete)" in out
    assert main(["cache", "prune", "--incomplete", "--dry-run"]) == 0
    assert "would remove 1 entries" in capsys.readouterr().out
    assert main(["cache", "prune"]) == 2
