"""Atomic writes: the target holds the old content or the new, never a part; no temporary file stays."""

from __future__ import annotations

import os

import pytest

from core.files import atomic_write_bytes, atomic_write_text


def test_writes_create_folders_and_leave_no_temporary_file(tmp_path):
    atomic_write_text(tmp_path / "a" / "b.txt", "one")
    atomic_write_bytes(tmp_path / "a" / "c.bin", b"\x00\x01")
    assert (tmp_path / "a" / "b.txt").read_text() == "one" and (tmp_path / "a" / "c.bin").read_bytes() == b"\x00\x01"
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["b.txt", "c.bin"]


def test_a_failed_rename_keeps_the_old_content(tmp_path, monkeypatch):
    target = tmp_path / "t.txt"
    atomic_write_text(target, "old")

    def crash(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError, match="disk full"):
        atomic_write_text(target, "new")
    assert target.read_text() == "old"
