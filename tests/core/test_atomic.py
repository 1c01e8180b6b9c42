"""Atomic writes: a missing folder is named in the error, never the temporary file."""
import pytest

from toonstudio.core.atomic import write_bytes_atomic, write_text_atomic


def test_a_missing_folder_is_named_and_nothing_is_left_behind(tmp_path):
    target = tmp_path / "no" / "such" / "view.png"
    with pytest.raises(FileNotFoundError) as err:
        write_bytes_atomic(target, b"x")
    assert str(err.value) == f"cannot write view.png: the folder {target.parent} does not exist"
    assert ".tmp" not in str(err.value)
    assert list(tmp_path.iterdir()) == []


def test_a_write_replaces_the_whole_file(tmp_path):
    target = tmp_path / "a.txt"
    write_text_atomic(target, "old, longer text")
    write_text_atomic(target, "new")
    assert target.read_text() == "new" and [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_a_set_of_files_is_written_all_or_none(tmp_path, monkeypatch):
    """A full disk on the third file of a set leaves the old set as it was, and no temporary
    files; the error names the file and the folder."""
    import errno
    import os

    from toonstudio.core.atomic import write_files_atomic

    old = {"model.glb": b"old glb", "model.obj": b"old obj", "report.json": b"old report", "model.json": b"old"}
    write_files_atomic(tmp_path, old)
    real_fsync, calls = os.fsync, []

    def full_disk_on_the_third(fd):
        calls.append(fd)
        if len(calls) == 3:
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", full_disk_on_the_third)
    new = {name: b"new " + data for name, data in old.items()}
    with pytest.raises(OSError, match=f"cannot write report.json in {tmp_path}: No space left on device"):
        write_files_atomic(tmp_path, new)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == old
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert write_files_atomic(tmp_path, new) == {name: tmp_path / name for name in new}
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == new
