"""Atomic writes: a missing folder is named in the error, never the temporary file."""
import errno
import os
import signal
import stat
import subprocess
import sys
import textwrap

import pytest

from toonstudio.core.atomic import OutputFolder, make_folder, write_bytes_atomic, write_text_atomic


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


OLD = {"model.glb": b"old glb", "model.obj": b"old obj", "report.json": b"old report", "model.json": b"old"}
NEW = {name: b"new " + data for name, data in OLD.items()}


def _write(folder, contents):
    with OutputFolder(folder) as out:
        return out.write(contents)


def _files(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


def test_a_set_of_files_is_written_all_or_none(tmp_path, monkeypatch):
    """A full disk on the third file of a set leaves the old set as it was, and no temporary
    files; the error names the file and the folder."""
    out = tmp_path / "out"
    _write(out, OLD)
    real_fsync, calls = os.fsync, []

    def full_disk_on_the_third(fd):
        calls.append(fd)
        if len(calls) == 3:
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", full_disk_on_the_third)
    with pytest.raises(OSError, match=f"cannot write report.json in {out}: No space left on device"):
        _write(out, NEW)
    assert _files(out) == OLD and sorted(p.name for p in tmp_path.iterdir()) == [".out.lock", "out"]
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert _write(out, NEW) == {name: out / name for name in NEW}
    assert _files(out) == NEW


def test_files_and_folders_that_are_not_in_the_set_are_kept_with_the_folders_mode(tmp_path):
    """A render into DIR/renders, then DIR reconstructed again: refused (it "held a folder"). The
    folder's mode stays (a private 2770 became 755)."""
    out = tmp_path / "out"
    _write(out, OLD)
    (out / "mask_0.0.png").write_bytes(b"a render")
    _write(out, NEW)
    assert _files(out) == {**NEW, "mask_0.0.png": b"a render"}
    (out / "renders" / "deep").mkdir(parents=True)
    (out / "renders" / "deep" / "r.png").write_bytes(b"deep")
    os.chmod(out, 0o2770)
    _write(out, OLD)
    assert _files(out) == {**OLD, "mask_0.0.png": b"a render"}
    assert (out / "renders" / "deep" / "r.png").read_bytes() == b"deep"
    assert stat.S_IMODE(os.stat(out).st_mode) == 0o2770
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.lock", "out"]


def test_a_linked_output_folder_is_written_through_its_link(tmp_path):
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to("real")
    _write(tmp_path / "link", OLD)
    assert (tmp_path / "link").is_symlink() and _files(tmp_path / "real") == OLD


def test_a_second_writer_is_refused_while_the_first_holds_the_folder(tmp_path):
    out = tmp_path / "out"
    child = subprocess.Popen([sys.executable, "-c", textwrap.dedent("""
        import sys, time
        from toonstudio.core.atomic import OutputFolder
        with OutputFolder(sys.argv[1]):
            print("locked", flush=True)
            time.sleep(60)
    """), str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline() == "locked\n"
        with pytest.raises(OSError, match=f"another toonstudio is writing {out}"):
            _write(out, NEW)
    finally:
        child.kill()
        child.wait(10)
    _write(out, NEW)
    assert _files(out) == NEW


KILLED = textwrap.dedent("""
    import os, signal, sys
    from toonstudio.core import atomic

    kill_at, after = int(sys.argv[2]), sys.argv[3] == "after"
    calls = [0]

    def counted(real):
        def call(*args):
            calls[0] += 1
            if calls[0] == kill_at and not after:
                os.kill(os.getpid(), signal.SIGKILL)
            out = real(*args)
            if calls[0] == kill_at and after:
                os.kill(os.getpid(), signal.SIGKILL)
            return out
        return call

    os.fsync, os.rename = counted(os.fsync), counted(os.rename)
    atomic._exchange = counted(atomic._exchange if sys.argv[4] == "exchange" else lambda a, b: False)
    with atomic.OutputFolder(sys.argv[1]) as out:
        out.write({name: b"new " + name.encode() for name in ("model.glb", "model.obj", "report.json", "model.json")})
    print(calls[0])
""")


@pytest.mark.parametrize("swap", ["exchange", "two renames"])
def test_a_kill_at_any_rename_or_fsync_leaves_one_whole_set(tmp_path, swap):
    """SIGKILL before and after each fsync, rename and exchange of a set being written: the
    folder holds the old set or the new one, never a mix, and no temporaries; the next writer
    removes the staged files beside it (and, without the exchange, puts the old set back if the
    kill came between the two renames)."""
    out = tmp_path / "out"
    old = {name: b"old " + name.encode() for name in OLD}
    new = {name: b"new " + name.encode() for name in OLD}
    seen, k = set(), 1
    while True:
        results = []
        for when in ("before", "after"):
            _write(out, old)
            (out / "renders").mkdir(exist_ok=True)     # a folder in it, moved across at each write
            (out / "renders" / "r.png").write_bytes(b"render")
            run = subprocess.run([sys.executable, "-c", KILLED, str(out), str(k), when, swap],
                                 capture_output=True, text=True, timeout=60)
            if run.returncode == 0:
                results.append("done")
                continue
            assert run.returncode == -signal.SIGKILL, run.stderr
            if swap == "exchange":
                assert _files(out) in (old, new), f"killed {when} call {k}"
            with OutputFolder(out):          # the next run cleans up
                pass
            found = _files(out)
            assert found in (old, new), f"killed {when} call {k}"
            assert (out / "renders" / "r.png").read_bytes() == b"render", f"killed {when} call {k}"
            assert sorted(p.name for p in tmp_path.iterdir()) == [".out.lock", "out"]
            seen.add("new" if found == new else "old")
        if results == ["done", "done"]:
            break
        k += 1
    assert k > 6 and seen == {"old", "new"}


def test_a_pipe_or_a_folder_is_not_replaced_by_a_file(tmp_path):
    """Renaming over /dev/null made it a file (as root); a pipe stands for it here."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(OSError, match="it is a device, pipe or socket, not a file"):
        write_bytes_atomic(fifo, b"x")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    (tmp_path / "folder").mkdir()
    with pytest.raises(IsADirectoryError, match="folder: it is a folder"):
        write_bytes_atomic(tmp_path / "folder", b"x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder", "pipe"]        # no temporaries


def test_owned_files_of_an_earlier_set_go_and_a_file_in_the_way_is_named(tmp_path):
    out = tmp_path / "out"
    with OutputFolder(out) as folder:
        folder.write({"model.json": b"1", "consistency_0.png": b"a", "consistency_8.png": b"b"})
    (out / "notes.txt").write_text("mine")
    with OutputFolder(out) as folder:
        folder.write({"model.json": b"2", "consistency_0.png": b"c"}, owned=("consistency_*.png",))
    assert sorted(p.name for p in out.iterdir()) == ["consistency_0.png", "model.json", "notes.txt"]
    (tmp_path / "afile").write_text("")
    for make in (make_folder, lambda f: OutputFolder(f).__enter__()):
        with pytest.raises(OSError) as err:
            make(tmp_path / "afile" / "sub")
        assert str(err.value) == f"cannot write {tmp_path}/afile/sub: {tmp_path}/afile is a file, not a folder"
        assert err.value.errno in (errno.EEXIST, errno.ENOTDIR)           # the system call's own


def test_the_current_folder_is_refused_however_it_is_written(tmp_path, monkeypatch):
    """`--out ../here` from inside `here` replaced the folder the shell stood in."""
    (tmp_path / "here").mkdir()
    monkeypatch.chdir(tmp_path / "here")
    for given, said in (("../here", "is the current folder"), ("..", "holds the current folder"), (".", "is")):
        with pytest.raises(OSError, match=said):
            OutputFolder(given).__enter__()
    assert (tmp_path / "here").is_dir() and list(tmp_path.iterdir()) == [tmp_path / "here"]
