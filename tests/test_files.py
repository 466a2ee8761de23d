"""Outputs are written whole or not at all."""

from __future__ import annotations

import pytest

from handpinch.files import atomic_binary, write_atomic


def test_an_interrupted_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "results.npz"
    write_atomic(target, "old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_binary(target) as fh:
            fh.write(b"half of the new")
            raise KeyboardInterrupt
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["results.npz"]


def test_a_completed_write_replaces_the_file(tmp_path):
    target = tmp_path / "sub" / "results.json"
    write_atomic(target, "one")
    write_atomic(target, "two")
    assert target.read_text() == "two"
    assert [p.name for p in target.parent.iterdir()] == ["results.json"]
