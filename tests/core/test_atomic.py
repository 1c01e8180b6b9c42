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
