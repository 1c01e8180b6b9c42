"""Recovery files (io/recovery.py): told apart by a session id and a lock that dies with its process,
never by a pid, so a new session that gets a crashed one's pid still offers (and keeps) its work."""
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from toonstudio.io.project import Project, View
from toonstudio.io.recovery import RecoverySession, find_recoveries, remove_recovery

PROJECT = Project("bruno", (View("front.png", 0.0, 10.0, 20.0), View("side.png", 90.0, 10.0, 20.0)))

CRASHING = textwrap.dedent("""
    import os, sys, time
    from toonstudio.io.project import Project, View
    from toonstudio.io.recovery import RecoverySession
    s = RecoverySession(sys.argv[1])
    s.write(Project("bruno", (View("front.png", 0.0, 301.5, 20.0), View("side.png", 90.0, 1.0, 2.0))), None)
    print(os.getpid(), flush=True)
    time.sleep(60)                                   # until killed: the crash
""")

NEXT_SESSION = textwrap.dedent("""
    import os, sys
    from toonstudio.io.project import Project, View
    from toonstudio.io.recovery import RecoverySession, find_recoveries
    s = RecoverySession(sys.argv[1])
    s.write(Project("new", (View("a.png", 0.0, 1.0, 2.0), View("b.png", 90.0, 1.0, 2.0))), None)
    found = find_recoveries(sys.argv[1])
    s.discard()                                      # this session saves and exits cleanly
    print(os.getpid(), [r.project.views[0].axis_x for r in found], flush=True)
""")


def _crash(folder, prefix=()) -> int:
    """Run a session that writes its recovery file, SIGKILL it (with `prefix`'s processes: one
    process group) and return the pid it had."""
    child = subprocess.Popen([*prefix, sys.executable, "-c", CRASHING, str(folder)], stdout=subprocess.PIPE,
                             text=True, start_new_session=True)
    try:
        pid = int(child.stdout.readline())
    finally:
        os.killpg(child.pid, signal.SIGKILL)
        child.wait(10)
    deadline = time.monotonic() + 10                 # the process in a namespace dies a moment later
    while not find_recoveries(folder) and time.monotonic() < deadline:
        time.sleep(0.02)
    return pid


def test_a_live_session_is_not_offered_and_a_killed_one_is(tmp_path):
    child = subprocess.Popen([sys.executable, "-c", CRASHING, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        child.stdout.readline()
        assert find_recoveries(tmp_path) == [], "a running session's file is its own"
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(10)
    [found] = find_recoveries(tmp_path)
    assert found.project.views[0].axis_x == 301.5


def test_a_new_session_with_the_crashed_sessions_pid_offers_its_file_and_keeps_it(tmp_path, monkeypatch):
    """The pid is forced to be reused: this process takes the dead child's pid."""
    dead = _crash(tmp_path)
    monkeypatch.setattr(os, "getpid", lambda: dead)
    session = RecoverySession(tmp_path)
    session.write(PROJECT, None)
    [found] = find_recoveries(tmp_path)
    assert found.project.views[0].axis_x == 301.5
    session.discard()                                # a save, or a clean exit, of the new session
    assert [r.file for r in find_recoveries(tmp_path)] == [found.file], "the crashed session's work stays"


@pytest.mark.skipif(shutil.which("unshare") is None or subprocess.run(
    ["unshare", "--pid", "--fork", "true"], capture_output=True).returncode != 0,
    reason="needs unshare --pid (PID namespaces)")
def test_pid_namespaces_give_every_session_pid_1_and_the_work_is_still_offered(tmp_path):
    ns = ("unshare", "--pid", "--fork")
    assert _crash(tmp_path, ns) == 1
    out = subprocess.run([*ns, sys.executable, "-c", NEXT_SESSION, str(tmp_path)], capture_output=True,
                         text=True, timeout=60)
    assert out.stdout.split(maxsplit=1) == ["1", "[301.5]\n"], out.stderr
    assert [r.project.views[0].axis_x for r in find_recoveries(tmp_path)] == [301.5]


def test_a_second_crash_after_restore_still_offers_the_work(tmp_path):
    """Restore in a child that is killed before its first autosave: the work is offered again."""
    _crash(tmp_path)
    restore = textwrap.dedent("""
        import sys, time
        from toonstudio.io.recovery import RecoverySession, find_recoveries
        s = RecoverySession(sys.argv[1])
        [rec] = find_recoveries(sys.argv[1])
        s.adopt(rec)
        print("restored", flush=True)
        time.sleep(60)
    """)
    child = subprocess.Popen([sys.executable, "-c", restore, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline() == "restored\n"
        assert find_recoveries(tmp_path) == []
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(10)
    assert [r.project.views[0].axis_x for r in find_recoveries(tmp_path)] == [301.5]


def test_the_next_autosave_replaces_the_adopted_file(tmp_path):
    _crash(tmp_path)
    [rec] = find_recoveries(tmp_path)
    s = RecoverySession(tmp_path)
    s.adopt(rec)
    s.write(PROJECT, None)
    assert not rec.file.exists() and sorted(p.name for p in tmp_path.iterdir()) == [
        s.file.name, s.file.with_suffix(".lock").name]
    s.discard()
    assert list(tmp_path.iterdir()) == []


def test_discarding_an_orphan_removes_it(tmp_path):
    _crash(tmp_path)
    [rec] = find_recoveries(tmp_path)
    remove_recovery(rec)
    assert list(tmp_path.iterdir()) == []
