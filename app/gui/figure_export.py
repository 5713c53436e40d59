"""The analysis views written as files: PNG (pyqtgraph's image exporter) and SVG per view.

The SVG is Qt's own (``QSvgGenerator`` rendering the scene): pyqtgraph's SVG exporter fails
on the path syntax of Qt 6.12 ("not enough values to unpack" in its coordinate rewrite).

No display is needed: with none, Qt's offscreen platform draws them (``effmass figures``
chooses it before Qt starts).
"""

from __future__ import annotations

from pathlib import Path

from pyqtgraph.exporters import ImageExporter
from PySide6.QtCore import QRectF, QSize
from PySide6.QtGui import QPainter
from PySide6.QtSvg import QSvgGenerator
from PySide6.QtWidgets import QApplication

from effmass.app.errors import StorageError
from effmass.app.gui.analysis_views import FIGURES

#: Pixel width of the PNG files (the SVG files are vector graphics).
PNG_WIDTH_PX = 1600


def write_figures(analysis, out_dir) -> list[Path]:
    """Write every view of :data:`~app.gui.analysis_views.FIGURES` as ``<name>.png`` and
    ``<name>.svg`` into ``out_dir`` (created); returns the files written.

    Raises
    ------
    StorageError
        ``out_dir`` cannot be created or written.
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StorageError(f"cannot create {out} ({exc.strerror}); choose a writable --out "
                           "folder") from None
    written = []
    for name, make in FIGURES.items():
        widget = make(analysis)
        widget.show()
        QApplication.processEvents()   # lay the plots out before the scene is drawn
        png = ImageExporter(widget.scene())
        png.parameters()["width"] = PNG_WIDTH_PX
        path = out / f"{name}.png"
        _checked(path, png.export, str(path))
        written.append(path)
        path = out / f"{name}.svg"
        _checked(path, _write_svg, widget, path, name)
        written.append(path)
        widget.close()
        widget.deleteLater()
    return written


def _write_svg(widget, path: Path, title: str) -> None:
    scene = widget.scene()
    rect = scene.itemsBoundingRect() if scene.sceneRect().isEmpty() else scene.sceneRect()
    svg = QSvgGenerator()
    svg.setFileName(str(path))
    svg.setSize(QSize(int(rect.width()), int(rect.height())))
    svg.setViewBox(QRectF(0, 0, rect.width(), rect.height()))
    svg.setTitle(f"effmass: {title}")
    painter = QPainter(svg)
    try:
        scene.render(painter, QRectF(0, 0, rect.width(), rect.height()), rect)
    finally:
        painter.end()


def _checked(path: Path, write, *args) -> None:
    """``write(*args)`` writing ``path``, then make sure it is there (StorageError otherwise)."""
    try:
        write(*args)
    except OSError as exc:
        raise StorageError(f"cannot write {path} ({exc.strerror}); choose a writable --out "
                           "folder") from None
    if not path.exists() or path.stat().st_size == 0:
        raise StorageError(f"{path} was not written; check the free space and permissions "
                           "of the --out folder")
