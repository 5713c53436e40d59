"""``effmass figures CAMPAIGN --out DIR [--damping free|proportional] [--hidden-modes]``: the
analysis views of a campaign as PNG and SVG files, analysed as ``effmass analyze`` would with the
same ``--damping`` and ``--hidden-modes``."""

from __future__ import annotations

import os

from effmass.app.campaign import Campaign
from effmass.app.commands.arguments import fit_options_from_args


def run(args) -> int:
    analysis = Campaign.open(args.campaign).analysis(fit_options_from_args(args))
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")   # headless: draw offscreen
    from effmass.app.gui.app import qt_application
    from effmass.app.gui.figure_export import write_figures

    qt_application()
    for path in write_figures(analysis, args.out):
        print(path)
    return 0
