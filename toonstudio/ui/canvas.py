"""The drawing canvas: one view's pixel frame, zoomable and pannable, with translucent layers over
the picture (the silhouette's tint, the pixels the other views carve away), the calibration
handles, the model's apparent contours, the mirror plane's line and the strokes (and their faint
mirrored copies) drawn on top.

Coordinates are the project's continuous pixel coordinates: pixel (c, r) covers [c, c+1) x [r, r+1).
The widget maps them with one transform (zoom, offset, then a horizontal flip while `mirrored` and
a turn by `rotation` degrees about the widget's centre: the display only, the project is untouched).
Wheel or Ctrl + trackpad scroll and a trackpad pinch zoom at the cursor; trackpad scroll,
middle-drag or space + drag pan; `fit()` frames the whole image. Mouse and pen (QTabletEvent) go
through the same press / move / release code; a pen's pressure and tilt are kept per point of a
contour or curve stroke, and with `stabiliser` > 0 the drawn line is smoothed as it is drawn
(`_stabilised`). Zoomed in, a sharper picture of the visible region (`set_detail`, made
at the display's resolution) is drawn over the frame's picture, which is shown scaled meanwhile.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PySide6.QtCore import QEvent, QPointF, QRectF, QSize, Qt, Signal
from PySide6.QtGui import (QColor, QImage, QInputDevice, QPainter, QPainterPath, QPalette, QPen, QPointingDevice,
                           QPolygonF, QTransform)
from PySide6.QtWidgets import QSizePolicy, QWidget

TOOLS = ("calibrate", "contour", "curve", "point", "pose", "rect", "regions")

AXIS_COLOR = QColor(220, 50, 50)
BASELINE_COLOR = QColor(40, 160, 70)
HEIGHT_COLOR = QColor(170, 60, 200)
CONTOUR_COLOR = QColor(255, 128, 0, 190)
STROKE_COLOR = QColor(20, 110, 255)
SELECTED_COLOR = QColor(0, 200, 230)
CURVE3D_COLOR = QColor(200, 40, 160)
PLANE_COLOR = QColor(0, 150, 140)
MIRRORED_COLOR = QColor(20, 110, 255, 90)     # a stroke's mirrored copy: faint
STALE_COLOR = QColor(190, 40, 40)             # the banner over a model a failed rebuild left
SILHOUETTE_COLOR = QColor(40, 140, 255, 90)   # the silhouette the model is built from
DISAGREEMENT_COLOR = QColor(230, 20, 20, 150)  # what the other views carve away from a drawing
HANDLE_TOLERANCE = 7.0      # screen pixels
#: the stabiliser's strongest setting: the drawn point is the mean of this many + 1 input positions
MAX_STABILISER = 20


@dataclass(frozen=True)
class CanvasStroke:
    """A stroke as the canvas draws it: points (N, 2) in this canvas's image frame."""

    id: str
    kind: str
    points: tuple
    selected: bool = False
    enabled: bool = True
    arrow: bool = False      # a point stroke: from -> to
    reprojected: bool = False  # a multiview curve's 3D curve, projected into this view
    mirrored: bool = False     # the mirror image of a stroke drawn at the mirrored angle


def _polyline(points, closed: bool = False) -> QPainterPath:
    path = QPainterPath()
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return path
    path.addPolygon(QPolygonF([QPointF(float(x), float(y)) for x, y in pts]))
    if closed:
        path.closeSubpath()
    return path


class Canvas(QWidget):
    #: which handle ('axis', 'baseline', 'height'), its new image coordinate, drag serial
    handleDragged = Signal(str, float, int)
    #: which handle, drag serial
    handleReleased = Signal(str, int)
    #: which handle, drag serial: the drag was cancelled, its handle goes back where it started
    handleCancelled = Signal(str, int)
    #: kind ('contour', 'curve', 'point', 'pose': a drag of the pose tool), payload: [[x, y], ...]
    #: or ([x, y], [x, y]) for 'point' and 'pose'
    strokeDrawn = Signal(str, object)
    #: a rectangle in image pixels (the model-sheet cutter)
    rectDrawn = Signal(QRectF)
    #: the pen's eraser end touched (or dragged over) this image position
    erased = Signal(float, float)
    #: the Regions tool clicked this image position; the keyboard modifiers (int)
    picked = Signal(float, float, int)
    #: image position under the cursor
    hovered = Signal(float, float)
    #: the view transform changed (zoom, pan, fit, resize)
    viewChanged = Signal()
    #: a paint ended (MainWindow runs the UI work that waits for a new frame to be on screen)
    painted = Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("canvas")
        self.setMouseTracking(True)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.setAttribute(Qt.WidgetAttribute.WA_TabletTracking, True)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Expanding)
        self.setMinimumSize(160, 120)
        self._picture = QImage()
        self._detail: tuple[QImage, QRectF, QPainterPath, QRectF] | None = None   # image, rect, outline, its rect
        self._frame = (512, 512)
        self._overlay: tuple[QImage, QTransform, float] | None = None
        self._layers: list[QImage] = []
        self._contours = QPainterPath()
        self._contour_list: list[np.ndarray] = []
        self._plane = QPainterPath()
        self._strokes: list[CanvasStroke] = []
        self._rects: list[QRectF] = []
        self._calibration: tuple[float, float, float | None] | None = None
        self._message = ""
        self.stale: str | None = None           # why the model shown is not the project's (a failed rebuild)
        self.rebuilding = False                 # an edit's model, or its full frame, is on its way
        self.tool = "calibrate"
        self.zoom = 1.0
        self.offset = QPointF(0, 0)
        self.mirrored = False
        self.rotation = 0.0                     # display degrees, clockwise
        self._fitted = True
        self._space = False
        self._pan_from: QPointF | None = None
        self._drag: tuple[str, float, int] | None = None   # handle, grab offset, serial
        self._drag_serial = 0
        self._live: list[QPointF] = []                      # stroke in progress (image coordinates)
        self._pressure: float | None = None                 # the pen's, during a tablet event
        self._live_pressure: list[float | None] = []        # per point of the stroke in progress
        #: the last contour or curve stroke's pen pressure per point (0..1), None if drawn with a mouse
        self.stroke_pressure: list[float] | None = None
        self._tilt: tuple[float, float] | None = None       # the pen's (x, y) tilt, degrees, if it has any
        self._live_tilt: list[tuple[float, float] | None] = []
        #: the last contour or curve stroke's pen tilt per point ([x, y] degrees), None without
        self.stroke_tilt: list[list[float]] | None = None
        #: how many earlier input positions each drawn point is averaged with (0: off)
        self.stabiliser = 0
        self._raw: list[QPointF] = []                       # the input positions of the stroke in progress
        self._erasing = False
        self._point_from: QPointF | None = None
        self._rect_from: QPointF | None = None

    # ---- content ---------------------------------------------------------------------------
    def sizeHint(self) -> QSize:  # noqa: N802
        return QSize(640, 560)

    def set_frame(self, width: int, height: int) -> None:
        """The image frame (pixels) the canvas shows; refits when it changes and the view was fitted."""
        if (width, height) != self._frame:
            self._frame = (int(width), int(height))
            if self._fitted:
                self.fit()
        self.update()

    def set_picture(self, image: QImage | None, size: tuple[int, int] | None = None) -> None:
        """The frame's picture, drawn over the frame (size: the frame, if not the picture's);
        another picture drops the detail picture (it showed the old one)."""
        image = image if image is not None else QImage()
        if image is not self._picture:
            self._detail = None
        self._picture = image
        if size is not None:
            self.set_frame(*size)
        elif not self._picture.isNull():
            self.set_frame(self._picture.width(), self._picture.height())
        self.update()

    def set_detail(self, image: QImage | None, rect: QRectF | None = None, contours=(), margin: float = 0.0) -> None:
        """A sharper picture of `rect` (image pixels) of the frame's picture, drawn over it, and
        the apparent contours there as finely (polylines (N, 2) in image pixels), shown instead of
        the frame's inside rect shrunk by `margin` (where the region's border cuts the outline)."""
        if image is None or image.isNull():
            self._detail = None
        else:
            path = QPainterPath()
            for c in contours:
                path.addPath(_polyline(c))
            self._detail = (image, QRectF(rect), path, QRectF(rect).adjusted(margin, margin, -margin, -margin))
        self.update()

    @property
    def detail_rect(self) -> QRectF | None:
        return None if self._detail is None else QRectF(self._detail[1])

    def visible_rect(self) -> QRectF:
        """The part of the image frame the widget shows, in image pixels."""
        seen = self.transform().inverted()[0].mapRect(QRectF(self.rect()))
        return seen.intersected(QRectF(0, 0, *self._frame))

    def set_overlay(self, image: QImage | None, transform: QTransform | None = None, opacity: float = 0.35) -> None:
        self._overlay = None if image is None or image.isNull() else (image, transform or QTransform(), opacity)
        self.update()

    def set_layers(self, images: list[QImage]) -> None:
        """Translucent images over the frame's picture, in the frame's pixels, bottom first."""
        self._layers = [i for i in images if not i.isNull()]
        self.update()

    def set_contours(self, contours) -> None:
        self._contour_list = list(contours)
        path = QPainterPath()
        for c in self._contour_list:
            path.addPath(_polyline(c))
        self._contours = path
        self.update()

    @property
    def contours(self) -> list[np.ndarray]:
        return self._contour_list

    def set_plane(self, lines) -> None:
        """The mirror plane's line in this view (polylines (N, 2) in image pixels; ui/symmetry.py)."""
        path = QPainterPath()
        for line in lines:
            path.addPath(_polyline(line))
        self._plane = path
        self.update()

    def set_strokes(self, strokes: list[CanvasStroke]) -> None:
        self._strokes = list(strokes)
        self.update()

    def set_rects(self, rects: list[QRectF]) -> None:
        self._rects = list(rects)
        self.update()

    def set_calibration(self, axis_x: float | None, baseline_y: float | None = None,
                        height_row: float | None = None) -> None:
        """Show the axis, the baseline and the height handle (None hides them)."""
        self._calibration = None if axis_x is None else (float(axis_x), float(baseline_y),
                                                         None if height_row is None else float(height_row))
        self.update()

    def set_message(self, text: str) -> None:
        self._message = text
        self.update()

    def set_model_state(self, stale: str | None, rebuilding: bool) -> None:
        """stale: the error of the rebuild that failed (the model shown is dimmed under a banner
        naming it, until a rebuild succeeds), or None; rebuilding: a "Rebuilding…" badge."""
        if (stale, rebuilding) != (self.stale, self.rebuilding):
            self.stale, self.rebuilding = stale, rebuilding
            self.update()

    def set_tool(self, tool: str) -> None:
        if tool not in TOOLS:
            raise ValueError(f"unknown tool {tool!r}")
        self.tool = tool
        self._live, self._point_from, self._rect_from = [], None, None
        self.setCursor(Qt.CursorShape.ArrowCursor if tool == "calibrate" else Qt.CursorShape.CrossCursor)
        self.update()

    # ---- view transform --------------------------------------------------------------------
    def transform(self) -> QTransform:
        return QTransform(self.zoom, 0, 0, self.zoom, self.offset.x(), self.offset.y()) * self._display()

    def _display(self) -> QTransform:
        """The display-only part of the transform: the mirror about the widget's middle, then the
        rotation about the widget's centre (widget pixels before -> after)."""
        t = QTransform(-1, 0, 0, 1, self.width(), 0) if self.mirrored else QTransform()
        if self.rotation:
            cx, cy = self.width() / 2, self.height() / 2
            t = t * QTransform().translate(cx, cy).rotate(self.rotation).translate(-cx, -cy)
        return t

    def _undisplay(self, p: QPointF) -> QPointF:
        """A widget position before the mirror and the rotation."""
        return self._display().inverted()[0].map(p)

    def to_image(self, p: QPointF) -> QPointF:
        p = self._undisplay(p)
        return QPointF((p.x() - self.offset.x()) / self.zoom, (p.y() - self.offset.y()) / self.zoom)

    def to_widget(self, p: QPointF) -> QPointF:
        return self._display().map(QPointF(p.x() * self.zoom + self.offset.x(), p.y() * self.zoom + self.offset.y()))

    def set_mirrored(self, on: bool) -> None:
        self.mirrored = on
        self.update()
        self.viewChanged.emit()

    def set_rotation(self, degrees: float) -> None:
        """Turn the display by `degrees` clockwise about the widget's centre (the project is untouched)."""
        self.rotation = float(degrees) % 360.0
        self.update()
        self.viewChanged.emit()

    def rotate_by(self, degrees: float) -> None:
        self.set_rotation(self.rotation + degrees)

    def fit(self) -> None:
        w, h = self._frame
        margin = 12
        avail_w, avail_h = max(1, self.width() - 2 * margin), max(1, self.height() - 2 * margin)
        self.zoom = max(1e-3, min(avail_w / w, avail_h / h))
        self.offset = QPointF((self.width() - w * self.zoom) / 2, (self.height() - h * self.zoom) / 2)
        self._fitted = True
        self.update()
        self.viewChanged.emit()

    def zoom_at(self, widget_pos: QPointF, factor: float) -> None:
        anchor = self.to_image(widget_pos)
        zoom = float(np.clip(self.zoom * factor, 0.05, 40.0))
        self.zoom = 1.0 if abs(zoom - 1.0) < 1e-9 else zoom     # Actual Pixels is 100 % exactly, not 0.9999999999999999
        widget_pos = self._undisplay(widget_pos)
        self.offset = QPointF(widget_pos.x() - anchor.x() * self.zoom, widget_pos.y() - anchor.y() * self.zoom)
        self._fitted = False
        self.update()
        self.viewChanged.emit()

    def pan(self, dx: float, dy: float) -> None:
        """Move the image by (dx, dy) widget pixels."""
        self.offset = self.offset + self._undisplay(QPointF(dx, dy)) - self._undisplay(QPointF(0, 0))
        self._fitted = False
        self.update()
        self.viewChanged.emit()

    def resizeEvent(self, event) -> None:  # noqa: N802
        if self._fitted:
            self.fit()
        else:
            self.viewChanged.emit()
        super().resizeEvent(event)

    def wheelEvent(self, event) -> None:  # noqa: N802
        pixels = event.pixelDelta()
        if not pixels.isNull() and not event.modifiers() & Qt.KeyboardModifier.ControlModifier:
            self.pan(pixels.x(), pixels.y())              # two fingers on a trackpad
        elif dy := event.angleDelta().y():
            self.zoom_at(event.position(), 2.0 ** (dy / 480.0))
        event.accept()

    def event(self, event) -> bool:
        if event.type() == QEvent.Type.NativeGesture and \
                event.gestureType() == Qt.NativeGestureType.ZoomNativeGesture:     # a trackpad pinch
            self.zoom_at(event.position(), 1.0 + event.value())
            return True
        return super().event(event)

    # ---- painting --------------------------------------------------------------------------
    def paintEvent(self, event) -> None:  # noqa: N802
        p = QPainter(self)
        pal = self.palette()
        p.fillRect(self.rect(), pal.color(QPalette.ColorRole.Window).darker(115))
        p.setRenderHint(QPainter.RenderHint.Antialiasing, True)
        p.setRenderHint(QPainter.RenderHint.SmoothPixmapTransform, self.zoom < 2.0)
        p.setTransform(self.transform())
        w, h = self._frame
        p.fillRect(QRectF(0, 0, w, h), QColor(255, 255, 255))
        if not self._picture.isNull():
            p.setOpacity(0.35 if self.stale else 1.0)
            p.drawImage(QRectF(0, 0, w, h), self._picture)
            p.setOpacity(1.0)
        if self._detail is not None:
            p.save()
            p.setRenderHint(QPainter.RenderHint.SmoothPixmapTransform, True)   # about 1:1 on screen
            p.drawImage(self._detail[1], self._detail[0])
            p.restore()
        if self._overlay is not None:
            image, transform, opacity = self._overlay
            p.save()
            p.setOpacity(opacity)
            p.setCompositionMode(QPainter.CompositionMode.CompositionMode_Multiply)   # white paper drops out
            p.setTransform(transform * self.transform())
            p.drawImage(0, 0, image)
            p.restore()
        for layer in self._layers:
            p.drawImage(QRectF(0, 0, w, h), layer)
        self._paint_contours(p)
        if not self._plane.isEmpty():
            p.setPen(self._pen(PLANE_COLOR, 1.5, Qt.PenStyle.DashDotLine))
            p.setBrush(Qt.BrushStyle.NoBrush)
            p.drawPath(self._plane)
        self._paint_strokes(p)
        self._paint_calibration(p)
        self._paint_rects(p)
        p.resetTransform()
        if self._message:
            self._label(p, self._message, Qt.AlignmentFlag.AlignBottom, pal.color(QPalette.ColorRole.Window),
                        pal.color(QPalette.ColorRole.WindowText))
        if self.stale:
            self._label(p, f"Out of date: the last edit did not rebuild. {self.stale}", Qt.AlignmentFlag.AlignTop,
                        STALE_COLOR, QColor(255, 255, 255))
        elif self.rebuilding:
            self._label(p, "Rebuilding…", Qt.AlignmentFlag.AlignTop | Qt.AlignmentFlag.AlignRight,
                        pal.color(QPalette.ColorRole.Window), pal.color(QPalette.ColorRole.WindowText))
        p.end()
        self.painted.emit()

    def _label(self, p: QPainter, text: str, where, background: QColor, color: QColor) -> None:
        """Text on a box of its own at the canvas's edge (`where`): legible over the white paper
        in the dark theme and the light one alike."""
        flags = Qt.AlignmentFlag.AlignHCenter | Qt.TextFlag.TextWordWrap
        box = p.boundingRect(self.rect().adjusted(16, 12, -16, -12), int(flags), text).adjusted(-8, -4, 8, 4)
        box.moveTop(4) if where & Qt.AlignmentFlag.AlignTop else box.moveBottom(self.height() - 5)
        if where & Qt.AlignmentFlag.AlignRight:
            box.moveRight(self.width() - 5)
        p.setPen(Qt.PenStyle.NoPen)
        p.setBrush(background)
        p.drawRoundedRect(box, 4, 4)
        p.setPen(color)
        p.drawText(box, int(flags | Qt.AlignmentFlag.AlignVCenter), text)

    @staticmethod
    def _pen(color: QColor, width: float, style=Qt.PenStyle.SolidLine) -> QPen:
        pen = QPen(color, width, style, Qt.PenCapStyle.RoundCap, Qt.PenJoinStyle.RoundJoin)
        pen.setCosmetic(True)        # widths in screen pixels at any zoom
        return pen

    def _paint_contours(self, p: QPainter) -> None:
        if self._contours.isEmpty():
            return
        p.setPen(self._pen(CONTOUR_COLOR, 1.3))
        p.setBrush(Qt.BrushStyle.NoBrush)
        if self._detail is None or self._detail[2].isEmpty():
            p.drawPath(self._contours)
            return
        inner = self._detail[3]
        outside = QPainterPath()
        outside.addRect(QRectF(-1e5, -1e5, 2e5, 2e5))
        outside.addRect(inner)                            # odd-even fill: everything but `inner`
        p.save()
        p.setClipPath(outside)
        p.drawPath(self._contours)
        p.setClipRect(inner)
        p.drawPath(self._detail[2])
        p.restore()

    def _paint_strokes(self, p: QPainter) -> None:
        p.setBrush(Qt.BrushStyle.NoBrush)
        for s in self._strokes:
            if s.reprojected:
                p.setPen(self._pen(CURVE3D_COLOR, 2.0, Qt.PenStyle.DotLine))
                p.drawPath(_polyline(s.points))
                continue
            color = MIRRORED_COLOR if s.mirrored else SELECTED_COLOR if s.selected else STROKE_COLOR
            style = Qt.PenStyle.SolidLine if s.enabled else Qt.PenStyle.DashLine
            p.setPen(self._pen(color, 3.5 if s.selected else 2.5, style))
            if s.arrow and len(s.points) == 2:
                self._arrow(p, QPointF(*s.points[0]), QPointF(*s.points[1]))
            else:
                p.drawPath(_polyline(s.points))
        if len(self._live) > 1:
            p.setPen(self._pen(STROKE_COLOR, 2.5))
            p.drawPolyline(QPolygonF(self._live))
        if self._point_from is not None and self._live:
            p.setPen(self._pen(STROKE_COLOR, 2.5))
            self._arrow(p, self._point_from, self._live[-1])

    def _arrow(self, p: QPainter, a: QPointF, b: QPointF) -> None:
        p.drawLine(a, b)
        r = 4.0 / self.zoom
        p.drawEllipse(a, r, r)
        d = np.array([b.x() - a.x(), b.y() - a.y()])
        n = float(np.hypot(*d))
        if n > 1e-9:
            d = d / n * (9.0 / self.zoom)
            for ang in (0.45, -0.45):
                c, s = np.cos(ang), np.sin(ang)
                q = QPointF(b.x() - (c * d[0] - s * d[1]), b.y() - (s * d[0] + c * d[1]))
                p.drawLine(b, q)

    def _paint_calibration(self, p: QPainter) -> None:
        if self._calibration is None:
            return
        axis, base, height = self._calibration
        w, h = self._frame
        span = 4000.0
        p.setPen(self._pen(AXIS_COLOR, 1.5))
        p.drawLine(QPointF(axis, -span), QPointF(axis, h + span))
        p.setPen(self._pen(BASELINE_COLOR, 1.5))
        p.drawLine(QPointF(-span, base), QPointF(w + span, base))
        if height is not None:
            p.setPen(self._pen(HEIGHT_COLOR, 1.2, Qt.PenStyle.DashLine))
            p.drawLine(QPointF(-span, height), QPointF(w + span, height))
            p.setPen(self._pen(HEIGHT_COLOR, 1.5))
            p.setBrush(HEIGHT_COLOR.lighter(150))
            r = 5.0 / self.zoom
            p.drawRect(QRectF(axis - r, height - r, 2 * r, 2 * r))
            p.setBrush(Qt.BrushStyle.NoBrush)

    def _paint_rects(self, p: QPainter) -> None:
        rects = list(self._rects)
        if self._rect_from is not None and self._live:
            rects.append(QRectF(self._rect_from, self._live[-1]).normalized())
        for k, r in enumerate(rects):
            p.setPen(self._pen(STROKE_COLOR, 2))
            p.setBrush(QColor(20, 110, 255, 30))
            p.drawRect(r)
            p.drawText(r.topLeft() + QPointF(4 / self.zoom, 14 / self.zoom), str(k + 1))
        p.setBrush(Qt.BrushStyle.NoBrush)

    # ---- input -----------------------------------------------------------------------------
    def handle_at(self, widget_pos: QPointF) -> str | None:
        """Which calibration handle is under a widget position, if any."""
        if self._calibration is None or self.tool != "calibrate":
            return None
        axis, base, height = self._calibration
        ip = self.to_image(widget_pos)       # image pixels x zoom = screen pixels at any mirror or rotation
        dx, dy = abs(ip.x() - axis) * self.zoom, None if height is None else abs(ip.y() - height) * self.zoom
        if dy is not None and dx <= HANDLE_TOLERANCE + 3 and dy <= HANDLE_TOLERANCE + 3:
            return "height"
        if abs(ip.y() - base) * self.zoom <= HANDLE_TOLERANCE:
            return "baseline"
        if dx <= HANDLE_TOLERANCE:
            return "axis"
        if dy is not None and dy <= HANDLE_TOLERANCE:
            return "height"
        return None

    def _handle_value(self, which: str) -> float:
        axis, base, height = self._calibration
        return {"axis": axis, "baseline": base, "height": height}[which]

    @staticmethod
    def _coordinate(which: str, image_pos: QPointF) -> float:
        return image_pos.x() if which == "axis" else image_pos.y()

    def _press(self, pos: QPointF, button, modifiers) -> bool:
        self.setFocus(Qt.FocusReason.MouseFocusReason)
        if button == Qt.MouseButton.MiddleButton or (button == Qt.MouseButton.LeftButton and self._space):
            self._pan_from = pos
            self.setCursor(Qt.CursorShape.ClosedHandCursor)
            return True
        if button != Qt.MouseButton.LeftButton:
            return False
        ip = self.to_image(pos)
        if self.tool == "calibrate":
            which = self.handle_at(pos)
            if which is None:                 # empty paper: drag it around
                self._pan_from = pos
                self.setCursor(Qt.CursorShape.ClosedHandCursor)
                return True
            self._drag_serial += 1
            self._drag = (which, self._handle_value(which) - self._coordinate(which, ip), self._drag_serial)
            return True
        if self.tool == "regions":
            self.picked.emit(ip.x(), ip.y(), int(modifiers.value if hasattr(modifiers, "value") else modifiers))
            return True
        if self.tool in ("contour", "curve"):
            self._live, self._live_pressure, self._live_tilt, self._raw = [ip], [self._pressure], [self._tilt], [ip]
        elif self.tool in ("point", "pose"):
            self._point_from, self._live = ip, [ip]
        elif self.tool == "rect":
            self._rect_from, self._live = ip, [ip]
        self.update()
        return True

    def _move(self, pos: QPointF) -> None:
        if self._pan_from is not None:
            d = pos - self._pan_from
            self._pan_from = pos
            self.pan(d.x(), d.y())
            return
        ip = self.to_image(pos)
        self.hovered.emit(ip.x(), ip.y())
        if self._drag is not None:
            which, grab, serial = self._drag
            self.handleDragged.emit(which, self._coordinate(which, ip) + grab, serial)
            return
        if self._live:
            if self.tool in ("point", "pose", "rect"):
                self._live = [self._live[0], ip]
            else:
                last = self._raw[-1]
                if (abs(ip.x() - last.x()) + abs(ip.y() - last.y())) * self.zoom >= 1.0:
                    self._raw.append(ip)
                    self._live.append(self._stabilised())
                    self._live_pressure.append(self._pressure)
                    self._live_tilt.append(self._tilt)
            self.update()
            return
        if self.tool == "calibrate":
            which = self.handle_at(pos)
            shape = {"axis": Qt.CursorShape.SplitHCursor, "baseline": Qt.CursorShape.SplitVCursor,
                     "height": Qt.CursorShape.SizeVerCursor}.get(which, Qt.CursorShape.ArrowCursor)
            if not self._space:
                self.setCursor(shape)

    def _release(self, pos: QPointF, button) -> None:
        if self._pan_from is not None and button in (Qt.MouseButton.MiddleButton, Qt.MouseButton.LeftButton):
            self._pan_from = None
            self.setCursor(Qt.CursorShape.OpenHandCursor if self._space else
                           (Qt.CursorShape.ArrowCursor if self.tool == "calibrate" else Qt.CursorShape.CrossCursor))
            return
        if button != Qt.MouseButton.LeftButton:
            return
        if self._drag is not None:
            which, _, serial = self._drag
            self._drag = None
            self.handleReleased.emit(which, serial)
            return
        if not self._live:
            return
        ip = self.to_image(pos)
        if self.tool in ("contour", "curve"):
            if self.stabiliser > 0:
                self._catch_up(ip)
            if (abs(ip.x() - self._live[-1].x()) + abs(ip.y() - self._live[-1].y())) > 1e-9:
                self._live.append(ip)
                self._live_pressure.append(self._pressure)
                self._live_tilt.append(self._tilt)
            points = [[round(q.x(), 2), round(q.y(), 2)] for q in self._live]
            pressure, tilt = self._live_pressure, self._live_tilt
            self.stroke_pressure = None if None in pressure else [round(float(v), 3) for v in pressure]
            self.stroke_tilt = None if None in tilt else [[round(float(x), 2), round(float(y), 2)] for x, y in tilt]
            self._live, self._live_pressure, self._live_tilt, self._raw = [], [], [], []
            self.update()
            if len(points) >= 2:
                self.strokeDrawn.emit(self.tool, points)
        elif self.tool in ("point", "pose"):
            a = self._point_from
            self._point_from, self._live = None, []
            self.update()
            if (abs(ip.x() - a.x()) + abs(ip.y() - a.y())) * self.zoom >= 2:
                self.strokeDrawn.emit(self.tool, ([round(a.x(), 2), round(a.y(), 2)],
                                                [round(ip.x(), 2), round(ip.y(), 2)]))
        elif self.tool == "rect":
            a = self._rect_from
            self._rect_from, self._live = None, []
            r = QRectF(a, ip).normalized()
            self.update()
            if r.width() * self.zoom >= 4 and r.height() * self.zoom >= 4:
                self.rectDrawn.emit(r)

    def _stabilised(self) -> QPointF:
        """The point to draw for the newest input position: the mean of it and the `stabiliser`
        positions before it (Krita's weighted smoothing, with equal weights), so that the line
        lags a little behind the pen and the hand's jitter averages out."""
        n = min(int(self.stabiliser), MAX_STABILISER)
        if n <= 0:
            return self._raw[-1]
        window = self._raw[-(n + 1):]
        return QPointF(sum(q.x() for q in window) / len(window), sum(q.y() for q in window) / len(window))

    def _catch_up(self, end: QPointF) -> None:
        """On release at `end`, the stabilised line catches up with the pen: the mean of ever
        fewer of the last input positions, down to `end` itself (each with the pressure and tilt
        of the last point drawn)."""
        last = self._raw[-1]
        if (abs(end.x() - last.x()) + abs(end.y() - last.y())) > 1e-9:
            self._raw.append(end)
        n = min(int(self.stabiliser), MAX_STABILISER, len(self._raw) - 1)
        for k in range(n, 0, -1):
            window = self._raw[-k:]
            self._live.append(QPointF(sum(q.x() for q in window) / k, sum(q.y() for q in window) / k))
            self._live_pressure.append(self._live_pressure[-1])
            self._live_tilt.append(self._live_tilt[-1])

    def cancel_live(self) -> None:
        """Drop the stroke in progress; a handle drag ends with handleCancelled (Esc)."""
        drag, self._drag = self._drag, None
        self._live, self._point_from, self._rect_from = [], None, None
        self.update()
        if drag is not None:
            self.handleCancelled.emit(drag[0], drag[2])

    def mousePressEvent(self, event) -> None:  # noqa: N802
        if not self._press(event.position(), event.button(), event.modifiers()):
            super().mousePressEvent(event)

    def mouseMoveEvent(self, event) -> None:  # noqa: N802
        self._move(event.position())

    def mouseReleaseEvent(self, event) -> None:  # noqa: N802
        self._release(event.position(), event.button())

    def tabletEvent(self, event) -> None:  # noqa: N802
        t = event.type()
        if event.pointerType() == QPointingDevice.PointerType.Eraser:     # the pen turned over
            if t == event.Type.TabletPress:
                self._erasing = True
            elif t == event.Type.TabletRelease:
                self._erasing = False
            if self._erasing:
                ip = self.to_image(event.position())
                self.erased.emit(ip.x(), ip.y())
            event.accept()
            return
        self._pressure = event.pressure()
        device = event.pointingDevice()
        has_tilt = device is not None and bool(device.capabilities() & QInputDevice.Capability.XTilt)
        self._tilt = (event.xTilt(), event.yTilt()) if has_tilt else None
        if t == event.Type.TabletPress:
            self._press(event.position(), event.button(), event.modifiers())
        elif t == event.Type.TabletMove:
            self._move(event.position())
        elif t == event.Type.TabletRelease:
            self._release(event.position(), event.button())
        self._pressure = self._tilt = None
        event.accept()          # no synthesized mouse events: the pen is handled once

    def stroke_at(self, image_pos: QPointF, tolerance: float = HANDLE_TOLERANCE) -> str | None:
        """The id of the nearest stroke drawn in this frame (not a mirrored or reprojected copy)
        within `tolerance` screen pixels of an image position, if any."""
        best, best_d = None, tolerance / self.zoom
        q = np.array([image_pos.x(), image_pos.y()])
        for s in self._strokes:
            if s.mirrored or s.reprojected or s.id == "pending" or not s.points:
                continue
            pts = np.asarray(s.points, dtype=float).reshape(-1, 2)
            a, b = pts[:-1], pts[1:]
            if len(pts) == 1:
                a = b = pts
            ab = b - a
            t = np.clip(((q - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0.0, 1.0)
            d = float(np.hypot(*(a + t[:, None] * ab - q).T).min())
            if d <= best_d:
                best, best_d = s.id, d
        return best

    def keyPressEvent(self, event) -> None:  # noqa: N802
        if event.key() == Qt.Key.Key_Space and not event.isAutoRepeat():
            self._space = True
            self.setCursor(Qt.CursorShape.OpenHandCursor)
            event.accept()
            return
        if event.key() == Qt.Key.Key_Escape and (self._live or self._drag):
            self.cancel_live()
            event.accept()
            return
        super().keyPressEvent(event)

    def keyReleaseEvent(self, event) -> None:  # noqa: N802
        if event.key() == Qt.Key.Key_Space and not event.isAutoRepeat():
            self._space = False
            self.setCursor(Qt.CursorShape.ArrowCursor if self.tool == "calibrate" else Qt.CursorShape.CrossCursor)
            event.accept()
            return
        super().keyReleaseEvent(event)
