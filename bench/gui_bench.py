"""What drawing costs: one update against points and curves, and a sweep with the window open.

    QT_QPA_PLATFORM=offscreen python -m bench.gui_bench [--pairs 5] [--realtime-pairs 3]
        [--rig-process] [--profile]

Writes docs/bench/gui.md (its readings, after :data:`READINGS`, are kept). Costs are the
GUI thread's CPU time (``time.thread_time``, what the shared cores and the interpreter lock
give away) and its wall time, each update counted with the paint it causes: the update,
then Qt's events until the view has painted (and a few more, to count a second paint if one
follows).

1. One update against points (150, 1490, 14900 on one curve) and curves (the live plots'
   13 curves of 1490 points: M1, M2, |a2/a1|, M std, drive, SNR of 4 channels and the two
   +-std bands' edges), as the live sweep makes them: a *live tick* appends the
   :data:`TICK_POINTS` points measured since the last redraw (250 points/s redrawn at
   15 Hz) to curves growing to the size given, for the whole sweep; a *full* update sends
   all the points at once (the run-file viewer, a resize or range change repaints all).
   Against pyqtgraph's defaults as the window drew before: a ``PlotDataItem`` given every
   point so far at each tick, autorange on.
2. A 1490-point campaign sweep in fast mode on the simulated rig (virtual time: the sweep
   runs as fast as the interpreter allows), through the campaign's ``run_turn`` as
   ``effmass campaign turn`` runs it (progress bar to /dev/null), against the same sweep
   started from the operator's window in a Qt event loop, alternating in one run; the
   window's redraw rate, paints per redraw, GUI-thread CPU share, and the process's CPU
   time per sweep (all its threads; less disturbed by other work on the machine than the
   wall time).
3. ``--realtime-pairs N``: the same in real time with the realistic instrument timing
   (simulators/timing.py: the planning figures of shared/reference/instrument-timing.md),
   the operator's world, on a :data:`REALTIME_PLAN` sweep, in the same run as 2.
   ``--rig-process``: the emulators in a process of their own (simulators/rig_process.py),
   so their CPU does not share the interpreter with the window.
   ``--profile``: where the GUI thread's time goes during one more window sweep (cProfile).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QEvent, QEventLoop, QObject
from PySide6.QtWidgets import QApplication

from effmass.app.channels import SIGNAL_ROLES
from effmass.app.commands.wiring import simulated_session
from effmass.app.gui.append_items import AppendCurve
from effmass.app.gui.live_panel import EVENT_UNITS
from effmass.app.gui.main_window import OperatorWindow
from effmass.app.gui.pacing import GUI_CPU_SHARE
from effmass.app.gui.sweep_plots import SweepPlots, plain_axes
from effmass.app.plan import FrequencyPlan
from effmass.app.progress import ProgressBar
from effmass.simulators.control import ControlClient
from tests.gui.operator import prepared_campaign

OUT = Path(__file__).resolve().parent.parent / "docs" / "bench" / "gui.md"
REPEATS = 20                  # full updates per case
TICK_POINTS = 17              # points per live redraw: ~250 points/s at 15 Hz
FULL_PLAN = FrequencyPlan()   # 100 .. 14990 Hz in 10 Hz steps: 1490 points
#: Real time: 100 .. 14900 Hz in 100 Hz steps, 149 points (~10 s with realistic timing;
#: the 1490-point sweep takes minutes).
REALTIME_PLAN = FrequencyPlan(start_hz=100.0, stop_hz=14900.0, step_hz=100.0)
#: The line after which docs/bench/gui.md holds readings written by hand (kept).
READINGS = "<!-- Readings below are written by hand; bench/gui_bench.py keeps them. -->"
WINDOW_SIZE = (1400, 950)
TURNS_SPAN = 2.0              # cap turns the sweeps share, from 0.2 (press calibrated to 2.4)


class PaintCounter(QObject):
    """Counts the paint events of the widget it filters."""

    def __init__(self):
        super().__init__()
        self.paints = 0

    def eventFilter(self, watched, event) -> bool:
        if event.type() == QEvent.Type.Paint:
            self.paints += 1
        return False


def _settle(counter: PaintCounter) -> int:
    """Process events until the view painted, then a few more; the paints seen."""
    before = counter.paints
    for _ in range(100):
        QApplication.processEvents()
        if counter.paints > before:
            break
    for _ in range(3):
        QApplication.processEvents()
    return counter.paints - before


def _timed(update, counter) -> tuple[float, float, int]:
    """CPU and wall seconds of ``update()`` with the paint it causes, and the paints."""
    cpu, wall = time.thread_time(), time.perf_counter()
    update()
    paints = _settle(counter)
    return time.thread_time() - cpu, time.perf_counter() - wall, paints


def _view(widget) -> PaintCounter:
    widget.resize(*WINDOW_SIZE)
    widget.show()
    QApplication.processEvents()
    counter = PaintCounter()
    widget.viewport().installEventFilter(counter)
    _settle(counter)
    return counter


class _OneCurve:
    """One curve on one plot: the live plots' AppendCurve, or pyqtgraph's defaults."""

    def __init__(self, live: bool):
        self.widget = pg.GraphicsLayoutWidget()
        self.plot = self.widget.addPlot()
        plain_axes(self.plot, "M1 (kg)", "frequency (Hz)")
        self.live = live
        if live:
            self.curve = AppendCurve("#f0c040")
            self.plot.addItem(self.curve)
            self.plot.setRange(xRange=(100, 15000), yRange=(-1.5, 1.5), padding=0)
            self.plot.disableAutoRange()
        else:
            self.curve = self.plot.plot(pen="#f0c040")
        self.counter = _view(self.widget)

    def full(self, f, y):
        if self.live:
            self.curve.set_data(f, y)
        else:
            self.curve.setData(f, y)

    def tick(self, f, y, sl):
        if self.live:
            self.curve.append(f[sl], y[sl])
        else:
            self.curve.setData(f[:sl.stop], y[:sl.stop])


class _SweepPlots:
    """The live plots' 13 curves (SweepPlots as the Live sweep tab shows it)."""

    def __init__(self, n: int):
        self.widget = SweepPlots(EVENT_UNITS)
        self.widget.set_frequency_span(100.0, 14990.0)
        self.widget.begin_live()
        self.counter = _view(self.widget)
        rng = np.random.default_rng(1)
        f = np.linspace(100.0, 14990.0, n)
        self.data = dict(
            mass=(0.1 * np.sin(f / 1000) + 0.05j * np.cos(f / 800)) * (1 + 1e-3 * rng.random(n)),
            mass_std=1e-4 * (1 + rng.random(n)),
            snr_db={c: 40 + rng.random(n) for c in SIGNAL_ROLES},
            accel_ratio=1 + 0.01 * rng.random(n), drive_vpp=np.full(n, 0.5))

    def _part(self, sl):
        d = self.data
        return (d["mass"][sl], d["mass_std"][sl], {c: v[sl] for c, v in d["snr_db"].items()},
                d["accel_ratio"][sl], d["drive_vpp"][sl])

    def full(self, f, _y):
        self.widget.set_data(f, *self._part(slice(None)))

    def tick(self, f, _y, sl):
        self.widget.add_points(f[sl], *self._part(sl))


def _update_costs(n_points: int, make) -> dict:
    f = np.linspace(100.0, 14990.0, n_points)
    y = np.sin(f / 1000.0) + 1e-3 * np.random.default_rng(0).standard_normal(n_points)
    view = make()
    ticks = [_timed(lambda sl=slice(s, s + TICK_POINTS): view.tick(f, y, sl), view.counter)
             for s in range(0, n_points, TICK_POINTS)]
    fulls = [_timed(lambda: view.full(f, y), view.counter) for _ in range(REPEATS)]
    view.widget.close()

    def summary(rows):
        cpu = 1e3 * np.array([r[0] for r in rows])
        wall = 1e3 * np.array([r[1] for r in rows])
        paints = np.array([r[2] for r in rows])
        return {"cpu": float(np.median(cpu)), "cpu90": float(np.percentile(cpu, 90)),
                "wall": float(np.median(wall)), "paints": float(paints.mean())}
    return {"tick": summary(ticks), "full": summary(fulls), "ticks": len(ticks)}


def _sweep_cli(campaign, rig, hands, turns) -> dict:
    hands.cap_turns = turns
    cpu, start = time.process_time(), time.perf_counter()
    with open(os.devnull, "w") as sink:
        entry = campaign.run_turn(rig, turns, progress=ProgressBar(stream=sink))
    assert entry.status == "completed", entry
    return {"wall": time.perf_counter() - start, "process_cpu": time.process_time() - cpu}


def _sweep_window(window, counter, turns, profile=None) -> dict:
    panel = window.campaign_panel
    panel.open_campaign(panel.campaign.folder)
    panel.turns.edit.setText(f"{turns:g}")
    # A sweep that cannot start (a turn count beyond the cap map) would leave the loop
    # waiting for ever.
    assert not window.start_blocker(), window.start_blocker()
    done = []
    loop = QEventLoop()

    def finished(result):
        done.append(result)
        loop.quit()
    window.worker.finished.connect(finished)
    redraws, paints = window.redraws, counter.paints
    cpu, start, process = time.thread_time(), time.perf_counter(), time.process_time()
    if profile is not None:
        profile.enable()
    window.start_sweep()
    loop.exec()
    if profile is not None:
        profile.disable()
    wall, cpu = time.perf_counter() - start, time.thread_time() - cpu
    process = time.process_time() - process
    window.worker.finished.disconnect(finished)
    assert done[0].status == "completed", done[0]
    redraws = window.redraws - redraws
    return {"wall": wall, "rate": redraws / wall, "cpu_share": cpu / wall, "process_cpu": process,
            "paints_per_redraw": (counter.paints - paints) / max(redraws, 1)}


def _sweeps(pairs: int, profile: bool, *, fast: bool = True, plan: FrequencyPlan = FULL_PLAN,
            process: bool = False):
    cli, gui = [], []
    stats = None
    with tempfile.TemporaryDirectory() as tmp, \
            simulated_session(Path(tmp) / "rig", process=process, preset="tungsten", fast=fast,
                              seed=0, timing="realistic") as (sim, hands, rig):
        campaign = prepared_campaign(Path(tmp) / "campaign", sim, rig, plan)
        with ControlClient.from_address(sim.resources["control"]) as hand:
            window = OperatorWindow(rig, hands=hand)
            window.resize(*WINDOW_SIZE)
            window.show()
            counter = PaintCounter()
            window.live.plots.viewport().installEventFilter(counter)
            window.campaign_panel.open_campaign(campaign.folder)
            step = min(0.1, TURNS_SPAN / (2 * pairs + 1))
            turns = 0.2
            for _ in range(pairs):
                turns += step
                cli.append(_sweep_cli(window.campaign_panel.campaign, rig, hands, turns))
                turns += step
                gui.append(_sweep_window(window, counter, turns))
            if profile:
                stats = cProfile.Profile()
                turns += step
                _sweep_window(window, counter, turns, stats)
            redraw_hz = 1.0 / window._pacer.min_interval_s
            window.close()
    return cli, gui, redraw_hz, stats


def _cost_table(rows) -> list[str]:
    lines = ["| points x curves | drawing | live tick: CPU median (p90) | wall | paints | "
             "full update: CPU median | wall | paints |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for label, kind, r in rows:
        t, f = r["tick"], r["full"]
        lines.append(f"| {label} | {kind} | {t['cpu']:.2f} ms ({t['cpu90']:.2f}) | "
                     f"{t['wall']:.2f} ms | {t['paints']:.2f} | {f['cpu']:.2f} ms | "
                     f"{f['wall']:.2f} ms | {f['paints']:.2f} |")
    return lines


def _join(rows, key, form) -> str:
    return ", ".join(form.format(r[key]) for r in rows)


def _sweep_section(title: str, cli, gui, redraw_hz: float) -> list[str]:
    """The table and figures of CLI/window sweep pairs."""
    walls, cli_walls = [g["wall"] for g in gui], [c["wall"] for c in cli]
    ratio = statistics.median(walls) / statistics.median(cli_walls)
    pair_ratios = [g / c for g, c in zip(walls, cli_walls)]
    cpu_ratio = (statistics.median(g["process_cpu"] for g in gui)
                 / statistics.median(c["process_cpu"] for c in cli))
    return [
        f"## {title} ({len(gui)} pairs)",
        "",
        "| | wall times (s) | median (s) | process CPU per sweep (s) | median (s) |",
        "| --- | --- | --- | --- | --- |",
        f"| CLI (`campaign.run_turn`, progress bar) | {_join(cli, 'wall', '{:.2f}')} | "
        f"{statistics.median(cli_walls):.2f} | {_join(cli, 'process_cpu', '{:.2f}')} | "
        f"{statistics.median(c['process_cpu'] for c in cli):.2f} |",
        f"| operator window (same run_turn on its worker) | {_join(gui, 'wall', '{:.2f}')} | "
        f"{statistics.median(walls):.2f} | {_join(gui, 'process_cpu', '{:.2f}')} | "
        f"{statistics.median(g['process_cpu'] for g in gui):.2f} |",
        "",
        f"Window / CLI (medians of the wall times): {ratio:.3f} ({100 * (ratio - 1):+.1f} %); "
        f"per pair {', '.join(f'{r:.3f}' for r in pair_ratios)} (spread "
        f"{min(pair_ratios):.3f} .. {max(pair_ratios):.3f}); target at most +5 %. "
        f"Process CPU, window / CLI (medians): {cpu_ratio:.3f}.",
        "",
        f"Redraw rate reached during the window's sweeps (configured at most {redraw_hz:g} Hz, "
        f"less when frames would take more than {GUI_CPU_SHARE:.0%} of the wall time): "
        f"{_join(gui, 'rate', '{:.1f}')} Hz; paints of the live plots per redraw: "
        f"{_join(gui, 'paints_per_redraw', '{:.2f}')}; the GUI thread's CPU share of the "
        f"sweep's wall time: {_join(gui, 'cpu_share', '{:.1%}')}.",
        "",
    ]


def _kept_readings() -> list[str]:
    """The hand-written readings of docs/bench/gui.md (from :data:`READINGS` on)."""
    text = OUT.read_text() if OUT.exists() else ""
    return text[text.index(READINGS):].splitlines() if READINGS in text else [READINGS]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=5, help="CLI/window sweep pairs, fast mode")
    parser.add_argument("--realtime-pairs", type=int, default=0,
                        help="CLI/window sweep pairs in real time with realistic timing")
    parser.add_argument("--rig-process", action="store_true",
                        help="the simulated rig in a process of its own")
    parser.add_argument("--profile", action="store_true",
                        help="profile the GUI thread during one more window sweep")
    args = parser.parse_args()
    app = pg.mkQApp("effmass-bench")
    rows = []
    for n in (150, 1490, 14900):
        rows.append((f"{n} x 1", "live plots", _update_costs(n, lambda: _OneCurve(True))))
        rows.append((f"{n} x 1", "pyqtgraph defaults", _update_costs(n, lambda: _OneCurve(False))))
    rows.append(("1490 x 13", "live plots (SweepPlots)",
                 _update_costs(1490, lambda: _SweepPlots(1490))))
    cli, gui, redraw_hz, stats = _sweeps(args.pairs, args.profile, process=args.rig_process)
    app.processEvents()
    where = "its own process" if args.rig_process else "the bench's process"
    command = " ".join(["python -m bench.gui_bench", f"--pairs {args.pairs}"]
                       + [f"--realtime-pairs {args.realtime_pairs}"] * bool(args.realtime_pairs)
                       + ["--rig-process"] * args.rig_process)
    lines = [
        "# GUI drawing cost and the sweep with the window open",
        "",
        f"Command: `QT_QPA_PLATFORM=offscreen OPENBLAS_NUM_THREADS=1 {command}` (one run, "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; 2 cores shared with "
        f"other work, load average {os.getloadavg()[0]:.1f} at the end of the fast-mode "
        f"sweeps). Window {WINDOW_SIZE[0]} x {WINDOW_SIZE[1]} px, offscreen (software) "
        f"rendering; simulated rig in {where}.",
        "",
        "## One update, with the paint it causes",
        "",
        f"Live tick: {TICK_POINTS} new points appended per update until the curves hold the "
        f"points given (1490 points: {rows[2][2]['ticks']} ticks); full: all points sent at "
        f"once (median of {REPEATS}). CPU: the GUI thread's; paints: per update.",
        "",
    ]
    lines += _cost_table(rows)
    lines += [""]
    lines += _sweep_section(f"A {FULL_PLAN.n_points}-point campaign sweep, fast mode (virtual "
                            "time), alternating CLI / window", cli, gui, redraw_hz)
    if args.realtime_pairs:
        cli, gui, redraw_hz, _ = _sweeps(args.realtime_pairs, False, fast=False,
                                         plan=REALTIME_PLAN, process=args.rig_process)
        lines += _sweep_section(
            f"A {REALTIME_PLAN.n_points}-point campaign sweep in real time, realistic "
            "instrument timing, alternating CLI / window", cli, gui, redraw_hz)
    if stats is not None:
        text = io.StringIO()
        pstats.Stats(stats, stream=text).sort_stats("tottime").print_stats(15)
        print(text.getvalue())
    OUT.write_text("\n".join(lines + _kept_readings()) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
