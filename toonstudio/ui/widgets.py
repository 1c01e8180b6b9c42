"""Small custom widgets: the top-down camera dial and the orbit preview."""
from __future__ import annotations

import math

from PySide6.QtCore import QPointF, QRectF, QSize, Qt, Signal
from PySide6.QtGui import QColor, QImage, QPainter, QPalette, QPen
from PySide6.QtWidgets import QSizePolicy, QWidget


def dial_position(angle_deg: float, radius: float) -> tuple[float, float]:
    """Where the camera of a view at angle_deg sits on the top-down dial, relative to its centre
    (screen x right = world x, screen y down = world -y). It looks along (-sin t, cos t)."""
    t = math.radians(angle_deg)
    return radius * math.sin(t), radius * math.cos(t)


def dial_angle(dx: float, dy: float) -> float:
    """The inverse of dial_position: the view angle (0..360) for an offset from the centre."""
    return math.degrees(math.atan2(dx, dy)) % 360.0


def spread_labels(angles, gap: float) -> list[float]:
    """Angles for labels beside `angles` (degrees, around a ring) with neighbours at least `gap`
    apart: labels closer than that are pushed apart, each by half the shortfall, until none is."""
    out = list(angles)
    gap = min(gap, 360.0 / max(1, len(out)))
    for _ in range(50):
        order = sorted(range(len(out)), key=lambda i: out[i] % 360.0)
        moved = False
        for a, b in zip(order, order[1:] + order[:1]):
            short = gap - (out[b] - out[a]) % 360.0
            if a != b and short > 1e-6:
                out[a] -= short / 2
                out[b] += short / 2
                moved = True
        if not moved:
            break
    return out


class AngleDial(QWidget):
    """Top-down map of the turn-around: a dot per view's camera, the current view filled, the
    reprojected angle as a hollow marker. Dragging moves the current view's camera."""

    #: new angle (degrees), drag serial
    angleDragged = Signal(float, int)
    angleReleased = Signal(int)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setToolTip("Where each view's camera sits, seen from above. Drag to turn the current view.")
        self.setMinimumSize(96, 96)
        self.setSizePolicy(QSizePolicy.Policy.Preferred, QSizePolicy.Policy.Preferred)
        self.angles: list[float] = []
        self.current = -1
        self.model_angle: float | None = None
        self._serial = 0
        self._dragging = False

    def sizeHint(self) -> QSize:  # noqa: N802
        return QSize(130, 130)

    def heightForWidth(self, w: int) -> int:  # noqa: N802
        return w

    def set_state(self, angles, current: int, model_angle: float | None) -> None:
        self.angles, self.current, self.model_angle = list(angles), current, model_angle
        self.update()

    def _geometry(self) -> tuple[QPointF, float]:
        side = min(self.width(), self.height())
        return QPointF(self.width() / 2, self.height() / 2), side / 2 - 12

    def paintEvent(self, event) -> None:  # noqa: N802
        p = QPainter(self)
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        pal = self.palette()
        c, r = self._geometry()
        text = pal.color(QPalette.ColorRole.WindowText)
        p.setPen(QPen(pal.color(QPalette.ColorRole.Mid), 1))
        p.setBrush(pal.color(QPalette.ColorRole.Base))
        p.drawEllipse(c, r, r)
        p.setBrush(text)
        p.drawEllipse(c, 3, 3)                        # the character, seen from above
        if self.model_angle is not None:
            dx, dy = dial_position(self.model_angle, r)
            p.setPen(QPen(QColor(255, 128, 0), 2))
            p.setBrush(Qt.BrushStyle.NoBrush)
            p.drawLine(c, c + QPointF(dx, dy))
            p.drawEllipse(c + QPointF(dx, dy), 6, 6)
        for i, a in enumerate(self.angles):
            dx, dy = dial_position(a, r)
            pos = c + QPointF(dx, dy)
            current = i == self.current
            p.setPen(QPen(text, 1))
            p.setBrush(QColor(220, 50, 50) if current else pal.color(QPalette.ColorRole.Button))
            p.drawEllipse(pos, 6 if current else 5, 6 if current else 5)
        p.setPen(QPen(text, 1))
        for i, rect in enumerate(self.label_rects()):
            p.drawText(rect, Qt.AlignmentFlag.AlignCenter, str(i + 1))
        p.end()

    def label_rects(self) -> list[QRectF]:
        """Where the views' numbers go, inside the ring beside their cameras, 16 px boxes pushed
        apart where two views are close."""
        c, r = self._geometry()
        inner = max(r - 15, 8.0)
        gap = math.degrees(2 * math.asin(min(1.0, 12 / inner)))     # centres 24 px apart: more than a diagonal
        rects = []
        for a in spread_labels(self.angles, gap):
            lx, ly = dial_position(a, inner)
            rects.append(QRectF(c.x() + lx - 8, c.y() + ly - 8, 16, 16))
        return rects

    def _angle_at(self, pos: QPointF) -> float:
        c, _ = self._geometry()
        return dial_angle(pos.x() - c.x(), pos.y() - c.y())

    def mousePressEvent(self, event) -> None:  # noqa: N802
        if event.button() == Qt.MouseButton.LeftButton and self.current >= 0:
            self._serial += 1
            self._dragging = True
            self._emit(event)

    def _emit(self, event) -> None:
        a = self._angle_at(event.position())
        step = 1.0 if event.modifiers() & Qt.KeyboardModifier.ShiftModifier else 5.0
        self.angleDragged.emit(round(a / step) * step % 360.0, self._serial)

    def mouseMoveEvent(self, event) -> None:  # noqa: N802
        if self._dragging:
            self._emit(event)

    def mouseReleaseEvent(self, event) -> None:  # noqa: N802
        if self._dragging:
            self._dragging = False
            self.angleReleased.emit(self._serial)


class OrbitPreview(QWidget):
    """The shaded model, turned by dragging. The image comes from the render thread."""

    #: yaw (degrees), elevation (degrees)
    orbitChanged = Signal(float, float)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setToolTip("Shaded preview. Drag to turn the model; double-click to reset.")
        self.setMinimumSize(120, 120)
        self.yaw, self.elevation = 30.0, 15.0
        self.image = QImage()
        self._last: QPointF | None = None
        self.message = "No model yet"

    def sizeHint(self) -> QSize:  # noqa: N802
        return QSize(220, 220)

    def render_size(self) -> tuple[int, int]:
        """Pixels to render at for this widget (high-DPI aware)."""
        dpr = self.devicePixelRatioF()
        return max(32, round(self.width() * dpr)), max(32, round(self.height() * dpr))

    def set_image(self, image: QImage) -> None:
        image.setDevicePixelRatio(self.devicePixelRatioF())
        self.image = image
        self.update()

    def paintEvent(self, event) -> None:  # noqa: N802
        p = QPainter(self)
        pal = self.palette()
        p.fillRect(self.rect(), pal.color(QPalette.ColorRole.Base))
        if not self.image.isNull():
            size = self.image.deviceIndependentSize()
            x, y = (self.width() - size.width()) / 2, (self.height() - size.height()) / 2
            p.drawImage(QPointF(x, y), self.image)
        else:
            p.setPen(pal.color(QPalette.ColorRole.PlaceholderText))
            p.drawText(self.rect(), Qt.AlignmentFlag.AlignCenter, self.message)
        p.setPen(pal.color(QPalette.ColorRole.PlaceholderText))
        p.drawText(self.rect().adjusted(6, 4, -6, -4), Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignBottom,
                   f"{self.yaw % 360:.0f}°, {self.elevation:+.0f}°")
        p.end()

    def mousePressEvent(self, event) -> None:  # noqa: N802
        if event.button() == Qt.MouseButton.LeftButton:
            self._last = event.position()

    def mouseMoveEvent(self, event) -> None:  # noqa: N802
        if self._last is None:
            return
        d = event.position() - self._last
        self._last = event.position()
        self.yaw = (self.yaw - 0.6 * d.x()) % 360.0
        self.elevation = max(-80.0, min(80.0, self.elevation + 0.6 * d.y()))
        self.update()
        self.orbitChanged.emit(self.yaw, self.elevation)

    def mouseReleaseEvent(self, event) -> None:  # noqa: N802
        self._last = None

    def mouseDoubleClickEvent(self, event) -> None:  # noqa: N802
        self.yaw, self.elevation = 30.0, 15.0
        self.orbitChanged.emit(self.yaw, self.elevation)

    def resizeEvent(self, event) -> None:  # noqa: N802
        super().resizeEvent(event)
        self.orbitChanged.emit(self.yaw, self.elevation)
