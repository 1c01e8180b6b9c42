"""Issue 14 item 5 with real widgets: the export path, the 900 x 600 window, the dial's labels."""
from itertools import combinations

from tests.ui.conftest import wait_settled
from toonstudio.ui.export_dialog import ExportDialog
from toonstudio.ui.widgets import AngleDial


def test_the_export_path_field_shows_a_whole_path(qtbot):
    dlg = ExportDialog(None, ["shaded"], "shaded", "/home/artist/projects/bruno the bear/turnaround")
    qtbot.addWidget(dlg)
    dlg.show()
    qtbot.waitExposed(dlg)
    text = dlg.path.text()
    assert len(text) >= 50
    assert dlg.path.fontMetrics().horizontalAdvance(text) < dlg.path.contentsRect().width() - 8


def test_dial_labels_of_close_views_do_not_overlap(qtbot):
    dial = AngleDial()
    qtbot.addWidget(dial)
    dial.resize(130, 130)
    dial.set_state([0.0, 3.0, 6.0, 90.0, 358.0], 0, None)
    rects = dial.label_rects()
    assert len(rects) == 5
    for a, b in combinations(rects, 2):
        assert not a.intersects(b), (a, b)


def test_at_900_by_600_the_view_tabs_and_the_stroke_columns_are_whole(opened, qtbot):
    w = opened
    w.resize(900, 600)
    qtbot.waitUntil(lambda: w.centralWidget().width() >= w.viewbar.tabs.sizeHint().width(), timeout=2000)
    tabs = w.viewbar.tabs
    assert tabs.count() == 7
    for i in range(tabs.count()):       # every tab in sight, none behind the scroll buttons
        assert tabs.rect().contains(tabs.tabRect(i)), (tabs.tabText(i), tabs.tabRect(i), tabs.rect())
    header = w.strokes_panel.tree.header()
    for col in range(header.count()):
        assert header.sectionSize(col) >= header.sectionSizeHint(col), col
    wait_settled(qtbot, w)
