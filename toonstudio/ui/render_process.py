"""Where GL actually runs: a render process with its own interpreter, its context made in its one thread.

Why a process and not only a thread: moderngl holds the GIL inside every GL call, and on llvmpipe a
single draw of a fine tessellation takes 100 to 300 ms. In a thread of the GUI process that stalls
the UI thread for as long. In a child process it stalls nothing: the GUI side (`ProcessBackend`,
driven by `RenderService`'s thread) only pickles the request and blocks on the pipe with the GIL
released. The context still belongs to exactly one thread, the child's main thread.

Protocol over a socket pair (multiprocessing Connection framing), one request in flight at a time:
    ("model", key, model)      keep a model (the child keeps the last MODELS_KEPT)
    ("delta", key, base, shell, parts)  the same for model `base` with parts {index: Part} replaced
                               and shell's other fields: a stroke that moved one part sends that part
    ("job", slot, key, job)    run job (its `model` field stripped) -> ("ok", result) | ("error", message)
                               | ("missing", key) when it no longer has that model; a job with
                               `draft` set on a model with parts it has not drawn yet first
                               answers ("early", its drafted() result)
    None                       exit
`InProcessBackend` runs the same jobs in the calling thread (TOONSTUDIO_RENDER_INPROCESS=1, tests).
"""
from __future__ import annotations

import atexit
import dataclasses
import hashlib
import os
import socket
import subprocess
import sys
import threading
import weakref
from collections import OrderedDict
from multiprocessing.connection import Connection

import numpy as np

MODELS_KEPT = 4


class RenderProcessDied(RuntimeError):
    """The render process exited (a GL crash); the next job starts a new one."""


def _describe(exc: BaseException) -> str:
    if isinstance(exc, (ValueError, OSError, RuntimeError)):
        return str(exc)
    return f"internal error ({type(exc).__name__}): {exc}"


def surface_key(surface) -> bytes:
    """A digest of everything that defines a NURBS surface."""
    h = hashlib.blake2b(digest_size=16)
    h.update(repr((surface.degree_u, surface.degree_v, surface.periodic_u, surface.periodic_v,
                   surface.shape)).encode())
    for a in (surface.knots_u, surface.knots_v, surface.control_points, surface.weights):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.digest()


def intern_surfaces(model, table: dict):
    """The model with each part's surface replaced by an equal one seen before, if any.

    Every model arrives here as a fresh unpickled copy, and the renderer's tessellation and
    contour caches are keyed by surface identity: without this, a stroke that changes one part
    would have every part tessellated again."""
    interned = {id(s) for s in table.values()}
    parts = []
    for part in model.parts:
        if id(part.surface) in interned:             # a part of a model received before
            parts.append(part)
            continue
        key = surface_key(part.surface)
        known = table.get(key)
        if known is None:
            table[key] = part.surface
        elif known is not part.surface:
            part = dataclasses.replace(part, surface=known)
        parts.append(part)
    return dataclasses.replace(model, parts=tuple(parts))


def serve(conn) -> None:
    """The render process's main loop."""
    try:
        os.nice(4)              # the UI process comes first when the cores are busy
    except OSError:
        pass
    import scipy.sparse  # noqa: F401  (a long-lived process: its grid products are CSR's, nurbs.basis.GATHER_LIMIT)

    from toonstudio.ui.render_jobs import RenderContext
    context = RenderContext()
    models: OrderedDict = OrderedDict()
    surfaces: dict = {}
    undrawn: dict = {}          # model key -> ids of its surfaces no job has drawn yet
    try:
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                return
            if msg is None:
                return
            if msg[0] in ("model", "delta"):
                if msg[0] == "model":
                    _, key, model = msg
                else:
                    _, key, base_key, shell, changed = msg
                    if base_key not in models:
                        models.pop(key, None)        # its job is answered "missing": all of it follows
                        continue
                    model = dataclasses.replace(shell, parts=tuple(
                        changed.get(i, p) for i, p in enumerate(models[base_key].parts)))
                known = {id(srf) for srf in surfaces.values()}
                models[key] = intern_surfaces(model, surfaces)
                undrawn[key] = {id(p.surface) for p in models[key].parts} - known
                models.move_to_end(key)
                while len(models) > MODELS_KEPT:
                    undrawn.pop(models.popitem(last=False)[0], None)
                live = {id(p.surface) for m in models.values() for p in m.parts}
                for k in [k for k, srf in surfaces.items() if id(srf) not in live]:
                    del surfaces[k]
                continue
            _, slot, key, job = msg
            if key is not None and key not in models:
                conn.send(("missing", key))
                continue
            try:
                if key is not None:
                    models.move_to_end(key)          # the same recency order as the GUI side's
                    job = dataclasses.replace(job, model=models[key])
                context.slot = slot
                if getattr(job, "draft", False) and undrawn.get(key):
                    conn.send(("early", dataclasses.replace(job.drafted()(context), draft=True)))
                result = job(context)
                undrawn.pop(key, None)
                conn.send(("ok", result))
            except Exception as exc:  # noqa: BLE001 - sent back as a message
                conn.send(("error", _describe(exc)))
    finally:
        context.close()


def _has_model(job) -> bool:
    return dataclasses.is_dataclass(job) and getattr(job, "model", None) is not None


def _reattach(result, model):
    if dataclasses.is_dataclass(result) and hasattr(result, "model") and result.model is None:
        return dataclasses.replace(result, model=model)
    return result


class InProcessBackend:
    def __init__(self):
        from toonstudio.ui.render_jobs import RenderContext
        self.context = RenderContext()

    def run(self, slot: str, job, early=None):
        """Run job here (no draft frames)."""
        self.context.slot = slot
        result = job(self.context)
        return _reattach(result, getattr(job, "model", None))

    def close(self) -> None:
        self.context.close()


class ProcessBackend:
    """The GUI side of the render process. Use from one thread (RenderService's).

    The child is `python -m toonstudio.ui.render_process FD`, talking over a socket pair: unlike
    multiprocessing's spawn it never re-runs the parent's main script, so a script without an
    `if __name__ == "__main__"` guard can open the app too."""

    def __init__(self):
        self.proc = None
        self.conn = None
        self._sent: OrderedDict = OrderedDict()  # key -> weakref to the model the child holds
        self._start()

    def _start(self) -> None:
        ours, theirs = socket.socketpair()
        env = dict(os.environ)
        env.setdefault("QT_QPA_PLATFORM", "offscreen")
        self.proc = subprocess.Popen([sys.executable, "-m", "toonstudio.ui.render_process", str(theirs.fileno())],
                                     pass_fds=[theirs.fileno()], env=env, stdin=subprocess.DEVNULL)
        theirs.close()
        self.conn = Connection(ours.detach())
        self._sent.clear()

    def _alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def _send_model(self, model, whole: bool = False) -> object:
        key = id(model)
        ref = self._sent.get(key)
        if ref is None or ref() is not model:
            base = None if whole else self._delta_base(model)
            if base is None:
                self.conn.send(("model", key, model))
            else:
                changed = {i: p for i, (p, q) in enumerate(zip(model.parts, base[1].parts)) if p is not q}
                self.conn.send(("delta", key, base[0], dataclasses.replace(model, parts=()), changed))
            self._sent[key] = weakref.ref(model)
        self._sent.move_to_end(key)
        while len(self._sent) > MODELS_KEPT:
            self._sent.popitem(last=False)
        return key

    def _delta_base(self, model):
        """(key, model) of the newest model the child holds that shares parts with `model`
        (the same Part objects, as the pipeline's strokes leave the parts they do not move)."""
        ids = {id(p) for p in model.parts}
        for key in reversed(self._sent):
            sent = self._sent[key]()
            if sent is not None and len(sent.parts) == len(model.parts) and any(id(p) in ids for p in sent.parts):
                return key, sent
        return None

    def run(self, slot: str, job, early=None):
        """The job's result; a draft frame that comes first goes to early(result), if given."""
        if not self._alive():
            self._start()
        model = getattr(job, "model", None) if _has_model(job) else None
        try:
            key = self._send_model(model) if model is not None else None
            stripped = dataclasses.replace(job, model=None) if key is not None else job
            self.conn.send(("job", slot, key, stripped))
            status, value = self._answer(model, early)
            if status == "missing":                  # the child let it go: send it again
                self._sent.pop(key, None)
                self._send_model(model, whole=True)
                self.conn.send(("job", slot, key, stripped))
                status, value = self._answer(model, early)
        except (EOFError, OSError, BrokenPipeError):
            code = self.proc.poll() if self.proc is not None else None
            self.proc = None
            raise RenderProcessDied(f"the render process stopped (exit code {code}); it restarts with "
                                    "the next render") from None
        if status == "error":
            raise RuntimeError(value)
        return _reattach(value, model)

    def _answer(self, model, early):
        status, value = self.conn.recv()
        while status == "early":
            if early is not None:
                early(_reattach(value, model))
            status, value = self.conn.recv()
        return status, value

    def close(self) -> None:
        if self.proc is None:
            return
        try:
            self.conn.send(None)
        except OSError:
            pass
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            self.proc.terminate()
            self.proc.wait(2)
        self.conn.close()
        self.proc = None


class SharedBackend:
    """One render process for the whole application: every window's RenderService uses it, one
    job at a time, so a model already sent (and its tessellation) serves every window. The
    process lives until the application exits."""

    _lock = threading.Lock()
    _backend: ProcessBackend | None = None

    def run(self, slot: str, job, early=None):
        with SharedBackend._lock:
            if SharedBackend._backend is None:
                SharedBackend._backend = ProcessBackend()
                atexit.register(SharedBackend.shutdown)
            return SharedBackend._backend.run(slot, job, early)

    def close(self) -> None:
        """Nothing to do: the shared process outlives any one window."""

    @classmethod
    def shutdown(cls) -> None:
        with cls._lock:
            if cls._backend is not None:
                cls._backend.close()
                cls._backend = None


def make_backend():
    if os.environ.get("TOONSTUDIO_RENDER_INPROCESS") == "1":
        return InProcessBackend()
    return SharedBackend()


if __name__ == "__main__":
    serve(Connection(int(sys.argv[1])))
