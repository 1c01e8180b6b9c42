"""#17.2: a turntable is written as a whole: one that fails at a frame leaves no frames, and the
frames of a killed run are removed by the next one."""
import numpy as np
import pytest

from tests.render.render_shapes import nurbs_sphere, one_part_model
from toonstudio.render.turntable import render_turntable

MODEL = one_part_model([nurbs_sphere(1.0, (0.3, 0, 1.4))], width=32, height=32, axis_x=16, baseline_y=30, scale=10)


class FailingRenderer:
    """Renders grey frames and fails at frame `fail_at` (a lost GL context, a full disk...)."""

    def __init__(self, fail_at: int):
        self.fail_at, self.calls = fail_at, 0

    def render(self, model, camera, mode, transparent):
        self.calls += 1
        if self.calls == self.fail_at:
            raise RuntimeError("the GPU went away")
        return np.full((camera.height, camera.width, 3), 128, np.uint8)


@pytest.mark.parametrize("video", ["gif", "none"])
def test_a_turntable_that_fails_at_a_frame_leaves_nothing(tmp_path, video):
    (tmp_path / "mask_0.0.png").write_bytes(b"an earlier render")
    with pytest.raises(RuntimeError, match="GPU"):
        render_turntable(FailingRenderer(fail_at=5), MODEL, 8, tmp_path, "shaded", video=video)
    assert [p.name for p in tmp_path.iterdir()] == ["mask_0.0.png"]
    result = render_turntable(FailingRenderer(fail_at=0), MODEL, 8, tmp_path, "shaded", video=video)
    assert all(p.exists() for p in result["frames"]) and len(list(tmp_path.iterdir())) == 9 + (video == "gif")


def test_a_killed_runs_staged_frames_go_at_the_next_run(tmp_path):
    stale = tmp_path / ".shaded_turntable-x1y2.staged"
    stale.mkdir()
    (stale / "shaded_turntable_000.png").write_bytes(b"half a turntable")
    render_turntable(FailingRenderer(fail_at=0), MODEL, 2, tmp_path, "shaded", video="none")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shaded_turntable_000.png", "shaded_turntable_001.png"]


def test_turntable_0_is_about_the_frame_count(tmp_path, cli):
    run = cli("render", tmp_path / "model.json", "--turntable", "0", "--out", tmp_path / "r")
    assert run.returncode == 2 and "--turntable: the number of frames" in run.stderr and "--angles" not in run.stderr


def test_renders_at_several_angles_are_written_all_or_none(tmp_path, cli, monkeypatch):
    """A failure (or Ctrl-C) at the third angle of `render --angles` leaves none of its images."""
    from toonstudio.io.model_json import save_model
    from toonstudio.render import model_views

    save_model(MODEL, tmp_path / "model.json")
    failing = FailingRenderer(fail_at=3)
    monkeypatch.setattr(model_views.ModelRenderer, "render", lambda self, *a: failing.render(*a))
    run = cli("render", tmp_path / "model.json", "--angles", "0,30,60,90", "--mode", "shaded", "--out", tmp_path / "r")
    assert run.returncode == 1 and "GPU" in run.stderr and "wrote" not in run.stdout
    assert list((tmp_path / "r").iterdir()) == []
    failing.fail_at = 0
    run = cli("render", tmp_path / "model.json", "--angles", "0,30", "--mode", "shaded", "--out", tmp_path / "r")
    assert run.returncode == 0 and sorted(p.name for p in (tmp_path / "r").iterdir()) == ["shaded_0.0.png", "shaded_30.0.png"]
