"""Render the app icon's PNG sizes from toonstudio/data/icons/toonstudio.svg (Qt's SVG renderer).

Run `QT_QPA_PLATFORM=offscreen python packaging/make_icons.py` after editing the SVG; the PNGs are
committed, so neither a build nor an install needs this.
"""
from pathlib import Path

from PySide6.QtCore import Qt
from PySide6.QtGui import QGuiApplication, QImage, QPainter
from PySide6.QtSvg import QSvgRenderer

from toonstudio.resources import ICON_SIZES, icon_path


def main() -> None:
    app = QGuiApplication([])              # noqa: F841 - QPainter needs the application
    svg = QSvgRenderer(str(icon_path()))
    for size in ICON_SIZES:
        image = QImage(size, size, QImage.Format.Format_ARGB32)
        image.fill(Qt.GlobalColor.transparent)
        painter = QPainter(image)
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        svg.render(painter)
        painter.end()
        image.save(str(icon_path(size)))
        print(f"wrote {icon_path(size)}")


if __name__ == "__main__":
    main()
