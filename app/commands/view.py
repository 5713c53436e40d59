"""``effmass view``: a run file's M1, M2 and quality against frequency, in a window."""

from __future__ import annotations

from effmass.app.storage.reader import read_run


def run(args) -> int:
    # A missing or damaged file is an operator's mistake: say so on the terminal before any
    # window (and its modal message box) appears.
    read_run(args.run)
    from effmass.app.gui.run_viewer import show_run_file

    show_run_file(args.run, follow=args.follow)
    return 0
