"""What drawing costs: one redraw against points and curves, and a sweep with the window open.

    QT_QPA_PLATFORM=offscreen python -m bench.gui_bench      # writes docs/bench/gui.md

1. One update (``setData`` of every curve and one paint of the view, forced with
   ``viewport().repaint()``) of the live plots' curves as :mod:`app.gui.sweep_plots` makes them (clip to
   view, peak downsampling, no finite check, hand-set y range) against pyqtgraph's defaults
   (autorange on), for 150, 1490 and 14900 points on one curve and for 13 curves of 1490
   points (a campaign's runs), medians of :data:`REPEATS`.
2. A 1490-point campaign sweep in fast mode on the simulated rig, through the campaign's
   ``run_turn`` as ``effmass campaign turn`` runs it (progress bar to /dev/null), against
   the same sweep started from the operator's window, alternating in one run; and the
   redraw rate the window reached.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np
import pyqtgraph as pg
from PySide6.QtWidgets import QApplication

from effmass.app.commands.wiring import simulated_session
from effmass.app.gui.main_window import OperatorWindow
from effmass.app.gui.sweep_plots import fast_curve, plain_axes
from effmass.app.plan import FrequencyPlan
from effmass.app.progress import ProgressBar
from effmass.simulators.control import ControlClient
from tests.gui.operator import prepared_campaign

OUT = Path(__file__).resolve().parent.parent / "docs" / "bench" / "gui.md"
REPEATS = 30
SWEEPS = 3          # of each kind, alternating
FULL_PLAN = FrequencyPlan()   # 100 .. 14990 Hz in 10 Hz steps: 1490 points


def _update_cost_ms(n_points: int, n_curves: int, fast: bool) -> float:
    widget = pg.GraphicsLayoutWidget()
    widget.resize(900, 500)
    plot = widget.addPlot()
    plain_axes(plot, "M1 (kg)", "frequency (Hz)")
    if fast:
        curves = [fast_curve(plot, "#f0c040") for _ in range(n_curves)]
        plot.setRange(xRange=(100, 15000), yRange=(-1.5, 1.5), padding=0)
        plot.disableAutoRange()
    else:
        curves = [plot.plot(pen="#f0c040") for _ in range(n_curves)]
    widget.show()
    QApplication.processEvents()
    f = np.linspace(100.0, 15000.0, n_points)
    rng = np.random.default_rng(0)
    times = []
    for _ in range(REPEATS):
        ys = [np.sin(f / 1000.0 + k) + 1e-3 * rng.standard_normal(n_points)
              for k in range(n_curves)]
        start = time.perf_counter()
        for curve, y in zip(curves, ys):
            curve.setData(f, y)
        widget.viewport().repaint()   # the view paints its viewport, not itself
        times.append(time.perf_counter() - start)
    widget.close()
    return 1e3 * statistics.median(times)


def _sweep_cli(campaign, rig, hands, turns) -> float:
    hands.cap_turns = turns
    start = time.perf_counter()
    with open(os.devnull, "w") as sink:
        entry = campaign.run_turn(rig, turns, progress=ProgressBar(stream=sink))
    assert entry.status == "completed", entry
    return time.perf_counter() - start


def _sweep_window(window, turns) -> tuple[float, float]:
    panel = window.campaign_panel
    panel.open_campaign(panel.campaign.folder)
    panel.turns.edit.setText(f"{turns:g}")
    done = []
    window.worker.finished.connect(done.append)
    redraws = window.redraws
    start = time.perf_counter()
    window.start_sweep()
    while not done:
        QApplication.processEvents()
        time.sleep(0.001)
    wall = time.perf_counter() - start
    window.worker.finished.disconnect(done.append)
    assert done[0].status == "completed", done[0]
    return wall, (window.redraws - redraws) / wall


def main() -> None:
    app = pg.mkQApp("effmass-bench")
    rows = []
    for n_points, n_curves in ((150, 1), (1490, 1), (14900, 1), (1490, 13)):
        rows.append((n_points, n_curves, _update_cost_ms(n_points, n_curves, True),
                     _update_cost_ms(n_points, n_curves, False)))
    cli, gui, rates = [], [], []
    with tempfile.TemporaryDirectory() as tmp, \
            simulated_session(Path(tmp) / "rig", preset="tungsten", fast=True, seed=0) as (
                sim, hands, rig):
        campaign = prepared_campaign(Path(tmp) / "campaign", sim, rig, FULL_PLAN)
        with ControlClient.from_address(sim.resources["control"]) as hand:
            window = OperatorWindow(rig, set_cap_turns=lambda t: setattr(hand, "cap_turns", t))
            window.show()
            window.campaign_panel.open_campaign(campaign.folder)
            turns = 0.2
            for _ in range(SWEEPS):
                turns += 0.1
                cli.append(_sweep_cli(window.campaign_panel.campaign, rig, hands, turns))
                turns += 0.1
                wall, rate = _sweep_window(window, turns)
                gui.append(wall)
                rates.append(rate)
            window.close()
    app.processEvents()
    ratio = statistics.median(gui) / statistics.median(cli)
    lines = [
        "# GUI drawing cost and the sweep with the window open",
        "",
        "Command: `QT_QPA_PLATFORM=offscreen python -m bench.gui_bench` (one run; 2 shared "
        "cores, other work running).",
        "",
        "## One update: setData of every curve + one forced paint (median of "
        f"{REPEATS})",
        "",
        "| points x curves | live plots' curves (clip, peak downsampling, no finite check, "
        "fixed y range) | pyqtgraph defaults (autorange) |",
        "| --- | --- | --- |",
    ]
    lines += [f"| {n} x {c} | {fast:.2f} ms | {plain:.2f} ms |" for n, c, fast, plain in rows]
    lines += [
        "",
        f"## A {FULL_PLAN.n_points}-point campaign sweep, fast mode, alternating CLI / window "
        f"({SWEEPS} each)",
        "",
        "| | wall times (s) | median (s) |",
        "| --- | --- | --- |",
        f"| CLI (`campaign.run_turn`, progress bar) | {', '.join(f'{t:.2f}' for t in cli)} | "
        f"{statistics.median(cli):.2f} |",
        f"| operator window (same run_turn on its worker) | {', '.join(f'{t:.2f}' for t in gui)}"
        f" | {statistics.median(gui):.2f} |",
        "",
        f"Window / CLI: {ratio:.3f} ({100 * (ratio - 1):+.1f} %); target at most +5 %.",
        f"Redraw rate reached during the window's sweeps: "
        f"{', '.join(f'{r:.1f}' for r in rates)} Hz (asked: at most 30 Hz, less when a frame "
        "takes more than 10 % of the GUI thread).",
        "",
    ]
    OUT.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
