"""The rebuild worker: newer jobs supersede older ones, stale results never reach the UI."""
import threading
import time

from toonstudio import pipeline
from toonstudio.ui.render_service import RenderService
from toonstudio.ui.worker import RebuildWorker


class FakePipeline:
    """Stands in for pipeline.run: each job takes `seconds`, checking cancelled() as the real one does."""

    def __init__(self, seconds=0.3):
        self.seconds = seconds
        self.started = []
        self.thread_ids = set()

    def __call__(self, request, progress, cancelled, preview=None):
        self.started.append(request)
        self.thread_ids.add(threading.get_ident())
        t_end = time.perf_counter() + self.seconds
        k = 0
        while time.perf_counter() < t_end:
            if cancelled():
                raise pipeline.Cancelled()
            progress("parts", k / 10)
            k += 1
            time.sleep(0.01)
        if request == "bad":
            raise ValueError("views[1]: broken")
        return f"result of {request}"


def test_a_newer_submit_cancels_the_running_job_and_only_the_newest_result_arrives(qtbot):
    fake = FakePipeline()
    w = RebuildWorker(run_pipeline=fake)
    done, cancelled = [], []
    w.succeeded.connect(lambda gen, result, s: done.append((gen, result)))
    w.cancelled.connect(cancelled.append)
    w.start()
    try:
        g1 = w.submit("one")
        qtbot.waitUntil(lambda: len(fake.started) == 1, timeout=5000)
        t0 = time.perf_counter()
        g2 = w.submit("two")
        g3 = w.submit("three")            # "two" is superseded before it ever starts
        assert time.perf_counter() - t0 < 0.02, "submit never waits on the running job"
        qtbot.waitUntil(lambda: bool(done), timeout=5000)
        qtbot.wait(50)
        assert done == [(g3, "result of three")]
        assert g1 in cancelled
        assert fake.started == ["one", "three"]
        assert threading.get_ident() not in fake.thread_ids, "the pipeline ran off the GUI thread"
        assert w.is_current(g3) and not w.is_current(g2)
    finally:
        w.stop()


def test_errors_come_back_as_one_line(qtbot):
    w = RebuildWorker(run_pipeline=FakePipeline(0.05))
    w.start()
    try:
        with qtbot.waitSignal(w.failed, timeout=5000) as sig:
            w.submit("bad")
        assert sig.args[1] == "views[1]: broken"
    finally:
        w.stop()


def test_render_service_runs_jobs_in_its_own_thread_latest_per_slot(qtbot):
    from toonstudio.ui.render_process import InProcessBackend
    service = RenderService(backend_factory=InProcessBackend)
    seen = []
    service.done.connect(lambda slot, ticket, out: seen.append((slot, out)))
    gate = threading.Event()

    def slow(ctx):
        gate.wait(5)
        return ("slow", threading.get_ident())

    service.start()
    try:
        service.request("export", slow)
        qtbot.waitUntil(lambda: not service.idle() and service._running_slot == "export", timeout=5000)
        for k in range(5):
            service.request("canvas", lambda ctx, k=k: (k, threading.get_ident()))
        gate.set()
        qtbot.waitUntil(lambda: len(seen) == 2, timeout=5000)
        assert [s for s, _ in seen] == ["export", "canvas"]
        assert seen[1][1][0] == 4, "only the newest canvas request ran"
        assert seen[0][1][1] == seen[1][1][1] != threading.get_ident(), "one thread, not the GUI's"
    finally:
        service.stop()


class Interactive:
    """A request that wants its report in a second step, as the app's do."""
    report = False

    def __init__(self, name):
        self.name = name


def test_the_report_step_follows_the_model_and_a_superseded_one_is_dropped(qtbot):
    fake = FakePipeline(0.05)
    completing = []

    def slow_report(result, cancelled):
        completing.append(result)
        t_end = time.perf_counter() + 0.4
        while time.perf_counter() < t_end:
            if cancelled():
                raise pipeline.Cancelled()
            time.sleep(0.01)
        return result + " with report"

    w = RebuildWorker(run_pipeline=lambda r, p, c, _: fake(r.name, p, c), complete_report=slow_report)
    models, reports, cancelled = [], [], []
    w.succeeded.connect(lambda gen, result, s: models.append((gen, result)))
    w.reported.connect(lambda gen, result: reports.append((gen, result)))
    w.cancelled.connect(cancelled.append)
    w.start()
    try:
        g1 = w.submit(Interactive("one"))
        qtbot.waitUntil(lambda: bool(models), timeout=5000)
        qtbot.wait(300)
        assert models == [(g1, "result of one")] and not completing, "the report waits for the model's frame"
        w.model_shown(g1)
        qtbot.waitUntil(lambda: bool(completing), timeout=5000)
        assert not reports and w.busy, "the report step is part of the job"
        w.succeeded.connect(lambda gen, result, s: w.model_shown(gen))     # as the window does
        g2 = w.submit(Interactive("two"))            # supersedes the report step of "one"
        qtbot.waitUntil(lambda: bool(reports), timeout=5000)
        qtbot.wait(50)
        assert reports == [(g2, "result of two with report")]
        assert g1 in cancelled
        assert models == [(g1, "result of one"), (g2, "result of two")]
    finally:
        w.stop()


def test_a_job_still_solving_after_preview_after_s_hands_out_one_first_look(qtbot):
    """The model of a solve round is handed out once the job has run PREVIEW_AFTER_S, and only
    once; a job done sooner hands out none."""
    from toonstudio.ui import worker

    def rounds(request, progress, cancelled, preview):
        for k in range(request):                    # solve rounds of half the wait each
            time.sleep(worker.PREVIEW_AFTER_S / 2)
            preview(f"round {k + 1}")
        return f"{request} rounds"

    w = RebuildWorker(run_pipeline=rounds)
    events = []
    w.previewed.connect(lambda gen, model: events.append(("preview", gen, model)))
    w.succeeded.connect(lambda gen, result, s: events.append(("model", gen, result)))
    w.start()
    try:
        g = w.submit(6)
        qtbot.waitUntil(lambda: any(e[0] == "model" for e in events), timeout=5000)
        assert [e[0] for e in events] == ["preview", "model"] and events[0][1] == g
        assert events[0][2] in ("round 2", "round 3"), "the first round past PREVIEW_AFTER_S"
        events.clear()
        g = w.submit(1)
        qtbot.waitUntil(lambda: bool(events), timeout=5000)
        qtbot.wait(50)
        assert events == [("model", g, "1 rounds")]
    finally:
        w.stop()
