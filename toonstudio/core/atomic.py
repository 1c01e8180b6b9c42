"""Atomic writes: a reader sees the old file (or set of files) or the whole new one, never a mix.

One file is written beside its target, flushed to disk and renamed over it. A set of files (a
reconstruction's model.json, model.glb, model.obj and report.json) is a folder: `OutputFolder`
writes the new set into a fresh sibling folder and swaps it in with one `renameat2(...,
RENAME_EXCHANGE)`, so a kill at any moment leaves the old set or the new one; a lock on the
folder keeps two runs apart, and the next run removes what a killed one left.
"""
from __future__ import annotations

import ctypes
import errno
import fcntl
import fnmatch
import os
import shutil
import stat
import tempfile
import uuid
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

_UMASK = os.umask(0o022)  # read once at import: os.umask can only be read by setting it
os.umask(_UMASK)


def _fsync_folder(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def make_folder(folder: str | os.PathLike) -> Path:
    """An output folder, made with its parents where missing; an error names it and says why."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _folder_error(folder, exc) from None
    return folder


def _folder_error(folder: Path, exc: OSError) -> OSError:
    """An error making or writing `folder`, naming it (and a file in the way) in place of the path
    the system call saw (a parent, a lock file)."""
    blocking = next((p for p in (folder, *folder.parents) if p.exists() and not p.is_dir()), None)
    reason = f"{blocking} is a file, not a folder" if blocking else exc.strerror
    return _error(exc.errno, f"cannot write {folder}: {reason}")


def _error(code: int | None, message: str) -> OSError:
    """OSError(message) with its errno set: the message is read without "[Errno 17]" before it."""
    error = OSError(message)
    error.errno = code
    return error


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write `data` to a temporary file beside `path`, flush it to disk, then rename it over
    `path`. An error names the file and the folder, never the temporary file."""
    path = Path(path)
    folder, name = path.parent, path.name
    if not folder.is_dir():              # name the folder, not a temporary file
        raise FileNotFoundError(f"cannot write {name}: the folder {folder} does not exist")
    check_replaceable(path)
    tmp = None
    try:
        try:
            fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".tmp")
            os.fchmod(fd, 0o666 & ~_UMASK)
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            raise _error(exc.errno, f"cannot write {name} in {folder}: {exc.strerror}") from None
        os.replace(tmp, path)
    except BaseException:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        raise


def check_replaceable(path: Path) -> None:
    """Raise for a `path` that exists and is not a regular file: renaming over it would replace a
    device (/dev/null), a pipe or a socket with a file, and cannot replace a folder."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return
    if stat.S_ISDIR(mode):
        raise IsADirectoryError(f"cannot write {path}: it is a folder")
    if not stat.S_ISREG(mode):
        raise OSError(f"cannot write {path}: it is a device, pipe or socket, not a file")


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    write_bytes_atomic(path, text.encode("utf-8"))


@contextmanager
def staged_files(folder: str | os.PathLike, prefix: str) -> Iterator[Path]:
    """A fresh hidden folder `.<prefix>-*.staged` in `folder` to write a sequence of files into
    (a turntable's frames): when the block ends, they are renamed into `folder`; on an error they
    are removed, so a render that fails at frame 38 leaves no frames. The staging folder is
    flock'd while in use; the next call removes those that no live process holds (a kill's)."""
    folder = Path(folder)
    for old in folder.glob(f".{prefix}-*.staged"):
        fd = os.open(old, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            shutil.rmtree(old, ignore_errors=True)
        except BlockingIOError:
            pass                                # another run's, still writing
        finally:
            os.close(fd)
    stage = Path(tempfile.mkdtemp(dir=folder, prefix=f".{prefix}-", suffix=".staged"))
    fd = os.open(stage, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield stage
        for p in sorted(stage.iterdir()):
            os.replace(p, folder / p.name)
        _fsync_folder(folder)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
        os.close(fd)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE). False where the system or
    the file system cannot."""
    renameat2 = getattr(ctypes.CDLL(None, use_errno=True), "renameat2", None)
    if renameat2 is None:
        return False
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(b))


class OutputFolder:
    """A folder that holds one set of files, replaced as a whole.

    `with OutputFolder(path) as out: out.write({name: bytes})`. Entering takes an exclusive lock
    (`fcntl.flock` on `.<name>.lock` beside the folder; a second writer gets an error at once) and
    removes what a killed writer left; `write` stages the set in `.<name>.new-*`, fsyncs it and
    swaps it in. Files in the folder that are not in the set (renders, notes) are kept: they are
    hard-linked into the new folder, and folders in it (a render's) are renamed into it just
    before the swap (a kill in between: the next run moves them back). The new folder keeps the
    old one's mode and group. Where the exchange is not supported, the old folder is renamed
    aside first, and a run killed between the two renames has its old set put back by the next
    one. A symbolic link is followed: the set goes into the folder it names.
    """

    def __init__(self, folder: str | os.PathLike):
        self.folder = Path(os.path.realpath(folder))       # `--out ../here` is here; a link, its folder
        self.parent = self.folder.parent
        self._lock: int | None = None

    def _sibling(self, kind: str) -> Path:
        return self.parent / f".{self.folder.name}.{kind}"

    def __enter__(self) -> "OutputFolder":
        if self.folder.exists() and not self.folder.is_dir():
            raise NotADirectoryError(f"{self.folder} is a file, not a folder")
        cwd, folder = Path.cwd().resolve(), self.folder.resolve()
        if cwd.is_relative_to(folder):
            where = "is" if cwd == folder else "holds"
            raise OSError(f"{self.folder} {where} the current folder, and it is replaced as a whole: "
                          "write into another folder")
        try:
            self.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self._sibling("lock"), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:                  # name the folder asked for, not a lock file
            raise _folder_error(self.folder, exc) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise BlockingIOError(f"another toonstudio is writing {self.folder}; "
                                  "wait for it to finish or choose another folder") from None
        self._lock = fd
        self._clean()
        return self

    def __exit__(self, *exc) -> None:
        if not self.folder.exists():            # nothing was written: leave no lock file either
            self._sibling("lock").unlink(missing_ok=True)
        os.close(self._lock)
        self._lock = None

    def _clean(self) -> None:
        """Remove a killed writer's leftovers (under the lock): staged sets, and the old set
        moved aside, which goes back if the new one never arrived."""
        for old in self.parent.glob(f".{self.folder.name}.old-*"):
            if self.folder.exists():
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.rename(old, self.folder)
        for new in self.parent.glob(f".{self.folder.name}.new-*"):
            for inner in (p for p in new.iterdir() if p.is_dir() and not p.is_symlink()):
                if self.folder.is_dir() and not (self.folder / inner.name).exists():
                    os.rename(inner, self.folder / inner.name)     # moved in, then the kill: back home
            shutil.rmtree(new, ignore_errors=True)
        if self.folder.is_dir():
            for tmp in self.folder.glob(".*.tmp"):    # an older toonstudio's temporaries
                tmp.unlink(missing_ok=True)

    def write(self, contents: dict[str, bytes], owned: tuple[str, ...] = ()) -> dict[str, Path]:
        """Replace the folder's set by `contents` ({file name: bytes}), all or nothing: an error
        or a kill leaves the old set. Files matching an `owned` pattern (fnmatch) belong to the
        set too: those not in it go (an earlier run's consistency image of a view it no longer
        has). Returns {name: path}. Errors name the file and the folder."""
        if self._lock is None:
            raise RuntimeError("OutputFolder.write outside its `with` block")
        kept = [p for p in self.folder.iterdir()
                if p.name not in contents and not any(fnmatch.fnmatchcase(p.name, o) for o in owned)] \
            if self.folder.is_dir() else []
        inner = [p for p in kept if p.is_dir() and not p.is_symlink()]   # renders/: moved across
        staged = Path(tempfile.mkdtemp(dir=self.parent, prefix=f".{self.folder.name}.new-"))
        moved, swapped = [], False
        try:
            self._same_mode(staged)
            for name, data in contents.items():
                try:
                    with open(staged / name, "xb") as fh:
                        os.fchmod(fh.fileno(), 0o666 & ~_UMASK)
                        fh.write(data)
                        fh.flush()
                        os.fsync(fh.fileno())
                except OSError as exc:
                    raise _error(exc.errno, f"cannot write {name} in {self.folder}: {exc.strerror}") from None
            for p in kept:
                if p.is_symlink():
                    os.symlink(os.readlink(p), staged / p.name)
                elif p not in inner:
                    os.link(p, staged / p.name)
            _fsync_folder(staged)
            for p in inner:                           # a kill from here to the swap: _clean moves them back
                os.rename(p, staged / p.name)
                moved.append(p)
            self._swap(staged)
            swapped = True
            _fsync_folder(self.parent)
        finally:
            if not swapped:
                for p in moved:
                    os.rename(staged / p.name, p)
            shutil.rmtree(staged, ignore_errors=True)     # the old set, after the swap
        return {name: self.folder / name for name in contents}

    def _same_mode(self, staged: Path) -> None:
        """The staged folder gets the folder's mode and group (a private 2770 stays so), or for a
        new folder the umask's."""
        if not self.folder.is_dir():
            os.chmod(staged, 0o777 & ~_UMASK)
            return
        st = os.stat(self.folder)
        try:
            os.chown(staged, -1, st.st_gid)
        except OSError:
            pass                                      # not a group of ours: the mode still holds
        os.chmod(staged, stat.S_IMODE(st.st_mode))

    def _swap(self, staged: Path) -> None:
        if not self.folder.exists():
            os.rename(staged, self.folder)
        elif not _exchange(staged, self.folder):
            aside = self._sibling(f"old-{uuid.uuid4().hex[:8]}")
            os.rename(self.folder, aside)
            os.rename(staged, self.folder)
            os.rename(aside, staged)          # removed with the staging folder
