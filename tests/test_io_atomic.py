"""Atomic writes: a failing writer never leaves a complete-looking file behind."""

from __future__ import annotations

import pytest

from popbal.io import write_atomic, write_text_atomic


def test_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path) -> None:
    target = tmp_path / "summary.json"
    write_text_atomic(target, "old")

    def crashing_writer(path):
        path.write_text("half writ")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        write_atomic(target, crashing_writer)
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_new_file_is_readable_by_others(tmp_path) -> None:
    target = write_text_atomic(tmp_path / "a" / "b.txt", "text")
    assert target.read_text() == "text"
    assert target.stat().st_mode & 0o044  # not the 0600 of a raw temporary file
