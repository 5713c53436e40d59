"""``effmass figures CAMPAIGN --out DIR``: the analysis views of a campaign as PNG and SVG files."""

from __future__ import annotations

import os

from effmass.app.campaign import Campaign


def run(args) -> int:
    analysis = Campaign.open(args.campaign).analysis()
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")   # headless: draw offscreen
    from effmass.app.gui.app import qt_application
    from effmass.app.gui.figure_export import write_figures

    qt_application()
    for path in write_figures(analysis, args.out):
        print(path)
    return 0
