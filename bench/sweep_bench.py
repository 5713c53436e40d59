"""Sweep benchmarks against the emulated rig; figures go to docs/bench/sweep.md.

    python -m bench.sweep_bench efficiency   # real-time emulators: efficiency, overhead/step
    python -m bench.sweep_bench pareto       # fast mode: settle/measure cycles vs error of M
    python -m bench.sweep_bench full         # fast mode: one standard 1490-point sweep
    python -m bench.sweep_bench modes        # fast mode, per-step and block acquisition
                                             # against both timing profiles, in one run
    python -m bench.sweep_bench report       # rewrite sweep.md from the stored results

Each command stores its numbers in docs/bench/sweep_results.json and rewrites sweep.md,
so the benchmarks can be re-run one at a time. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import platform
import tempfile
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from effmass.app.commands.wiring import open_rig
from effmass.app.events import PointMeasured
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.runner import SweepRunner
from effmass.simulators.control import ControlClient
from effmass.simulators.launcher import SimulatedRig
from effmass.simulators.rig_process import RigProcess

OUT = Path(__file__).resolve().parents[1] / "docs" / "bench"
RESULTS = OUT / "sweep_results.json"
STANDARD = FrequencyPlan()
# Efficiency: short runs of 10 Hz steps at spread-out frequencies, like the standard plan.
EFFICIENCY_STARTS_HZ = (100, 1000, 3000, 6000, 9000, 12000, 14890)
EFFICIENCY_POINTS = 16
# Pareto: the standard plan on the loose tungsten sample, whose sharpest modes (Q up to 70
# below 1.5 kHz, as the paper's Q = 1/(xi f) implies) set the settle the sweep needs.
PARETO_PLAN = STANDARD
SETTLE_CYCLES = (5, 10, 20, 40, 80)
MEASURE_CYCLES = (5, 10, 20)
BANDS_HZ = ((100, 1500), (1500, 5000), (5000, 15000))


CHOICE = """**Defaults chosen: 10 settle cycles, 10 measure cycles, adaptive settle on** (the
knee of the front). Reasons: (1) the error with fixed settles is transient-bound, not
noise-bound, below 40 settle cycles: it sits below 1.5 kHz, where the paper's damping law
Q = 1/(xi f) makes the modes sharp (Q = 70 at 700 Hz needs ~150 cycles to decay to 1e-3)
while the broad modes above 5 kHz are settled after 10 cycles (the >5 kHz column is noise
only and shrinks with measure cycles alone). A fixed settle long enough for the sharp modes
(80 cycles) costs 47 s per sweep. (2) Adaptive settle spends the extra time only where it
is needed: the two halves of each record must agree on M within 0.1 % or twice their
noise, otherwise the point is recorded again at a steady drive (up to settle_max_s =
0.5 s). At 10+10 cycles it reaches 0.11 g rms in 12.7 s, the error fixed settles reach only
at 40 cycles and 26 s; 20+10 adaptive buys 0.09 g for 4.5 s more. (3) Measure cycles beyond
10 mainly cut noise, whose share is already small (median z 0.93 against 0.83 for pure
noise); 5 measure cycles make the halves test too noisy to catch the transients (0.28 g)."""


NOTES = """- The efficiency target 0.9 is not met against these emulators: 0.70-0.78 in repeated
  runs, varying with the load of the shared 2-core machine (other engineers' tests ran at
  the same time; load average about 3). Above 5 kHz a step's physics is only 1.3-3 ms,
  and most of what is left is instrument traffic in the same Python process as the
  runner: the digitizer emulator synthesises each record after the record window (0.45-1.45
  ms per record, timed directly), and a transfer costs two messages per channel
  (`:WAVeform:SOURce` write + `:WAVeform:DATA?`). The runner already hides fetch and fit
  behind the next step's settle (generator moved right after `digitize`), keeps one
  timebase for neighbouring frequencies (record_quantum) and arms the scope one cycle early
  so that the sync-trigger wait counts as settling.
- Software overhead of the runner (one least-squares solve for all channels, M and its
  standard error, level loop, halves check, quality, events) is 0.5-1.4 ms per step, under
  the 2 ms target.
- Round trips per record (defaults): *OPC? after :DIGitize, one DATA? per channel, and in
  fast mode one *OPC? to the generator so that its FREQ write is in effect before the
  virtual time moves (without it a FREQ could land after the settle, inside the next
  record: seen as random points with 5-15 dB SNR on every channel). record_quantum = 0.05
  needs set_record and the preamble queries only every few steps (12 -> 6.5 round trips).
- Merging `:WAVeform:SOURce CHANnel<n>;:WAVeform:DATA?` and `:DIGitize ...;*OPC?` into single
  messages in drivers/digitizer.py would save four sends per record."""


MODES_NOTES = """- `before`: the per-step runner and drivers as they were when the timing profiles landed
  (commit 589cd2d, same command); `per-step`: `--acquisition step` now, with
  `:DIGitize ...;*OPC?` and `:WAVeform:SOURce CHANnel<n>;DATA?` as single messages (4 messages
  fewer per record); `block`: the default block acquisition (app/blocks.py).
- Per-step against `realistic` is bound by the instruments: about 70 ms per step (the
  scope's 20-60 ms :DIGitize arm/complete [E], three transfers of 2-5 ms [E], round trips)
  on steps whose physics is 1.3-20 ms; combining messages saves only the processing of the
  writes, which are not waited for. No per-step pattern reaches 0.6 with these figures.
- `block before (00943c1)`: block acquisition as it was before the changes of this table's
  `block` row, the same command on main at 00943c1 run right before it (one session; the
  totals are simulated time, which the machine's load does not change). What changed
  (app/runner.py, app/blocks.py): segments that clip or whose halves disagree are measured
  again together in a further list per set of channel ranges (unsettled ones with the settle a
  record taken again would have had, doubled each round up to settle_max_s), where the list
  and single-point costs measured so far in the run say a list costs less (on `ideal`, where a
  point on its own costs nothing but its physics, they are measured on their own); the next
  block settles one record longer where more than a third of a block's segments were not
  settled (at most two, shrinking once under a tenth); a planned block spans up to 1.5x in
  frequency and is ended where the rig's gain slope measured on the last block predicts more
  than 2 dB of level drift at its one drive (which is centred on the block); the segmented
  setup is one message and the error queue is read once per list; a point's warnings are
  published with it, the block's points in plan order, and the runner waits for the
  subscribers to hold them (the run file has flushed them: `BlockMeasured`, `EventBus.drain`,
  tests/app/test_blocks.py) before the next block starts.
- Block mode against `realistic`: 39.0 -> 27.9 s (efficiency 0.259 -> 0.363), 4.2x faster than
  per-step; 0.72 round trips per record. Where its time goes is the breakdown table: the
  dwells take 14.5 s for 10.4 s of plan physics (one dwell per list, set by its lowest
  frequency; the extra settle of the blocks near the sharp modes; the longer settles of the
  points measured again), the 60 list starts with their 50 ms delay 3.3 s, the transfers
  2.6 s (2.4 MB at 4 MB/s is 0.6 s of it, the rest 4 channels x (2-5 ms + a round trip + the
  preamble's round trip) per list), :DIGitize complete 1.2 s, 22 points measured on their
  own 3.1 s.
- Target 0.9 not met, and not reachable on this profile: the block floor (the plan split
  by the same dynamic programme with the profile's mean fixed cost of a list, 106 ms, and of a
  point on its own, 66 ms, every point passing at once, no level drift, no software time) is
  14.4 s, efficiency 0.70 (one dwell per list of at most 128 points, set by its lowest
  frequency, wastes time on its higher ones; below 1.5 kHz a 10 Hz step is 0.7-10 % of the
  frequency). Above the floor the rest is the physics of the sample: on the loose tungsten
  preset many points below 4 kHz are not settled after the plan's 10 cycles (the sharp
  modes), so the plan's adaptive settle takes more time than its 10 + 10 cycles; per-step on
  `ideal`, which charges nothing but physics, records 1766 times for 1490 points and takes
  12.8 s (efficiency 0.79), the most any mode reaches with these settings on this sample
  while the physics-bound time stays the plan's 10 + 10 cycles per step (10.12 s).
- Per-step against `realistic` stays 116.6 s (0.087): the per-step floor on the profile's mean
  figures is 104.6 s (0.097): every step pays the :DIGitize arm (10-30 ms [E]) and complete
  (10-30 ms [E]) and, where the next settle is shorter than them, the transfers (4 channels x
  (2-5 ms [E] + a 1-3 ms round trip [E]) + the bytes): 63 ms per step on steps whose physics
  averages 6.8 ms. The new per-step target 0.6 would need under 4.5 ms of instrument time
  per step; no per-step pattern reaches it with these figures (6.54 round trips per record:
  *OPC? to the generator, :DIGitize...;*OPC?, a DATA? per channel, the preamble and record
  setup every few steps).
- Against `ideal`, block mode is 18.7 -> 19.4 s (per-step 12.8 s): with no instrument
  overhead to save, the dwell waste and the 50 ms list start delay remain; the blocks are
  planned with the realistic profile's overheads (app/blocks.py). Its rms error 0.139 g
  against 0.101 g before is one point: 1460 Hz, 2.8 g off (its own std 0.83 g, z = 3.4);
  without it 0.118 g. Against `realistic` the error is 0.101 g (before 0.104 g), rms std
  0.062 g (0.065 g).
- `effmass demo --out DIR` (fast mode, realistic profile, block acquisition) printed
  "demo done: acquisition 49.4 s, total 54.4 s" (56.1 s wall with start-up, load average
  about 5); with `--acquisition step` "total 211.2 s" (load average about 9). Profiled
  (cProfile of one standard sweep): half of the runner thread's wall time is spent in
  `select` waiting for replies, i.e. for the emulators' threads in the same interpreter
  (plant synthesis, SCPI handling). That wait is the emulators' work, not the GIL: the
  runner and the emulators take turns (each waits for the other's reply), so a rig in its
  own process runs no faster; on this 2-core VM it is slower, a reply to another process
  costing more than one to a thread of this process (section 5)."""


class _Points:
    def __init__(self):
        self.points = []

    def __call__(self, event):
        if isinstance(event, PointMeasured):
            self.points.append(event)


def _sweep(sim, rig, plan, settings):
    """Run one plan; return the points, the summary and the round trips per record."""
    got = _Points()
    runner = SweepRunner(rig, plan, settings, cup_mass=sim.plant.cup_mass_kg, clock=rig.clock,
                         subscribers=[got])
    before = rig.round_trips()
    t_virtual = sim.clock.now()
    summary = runner.run()
    trips = (rig.round_trips() - before) / summary.timing.records
    return got.points, summary, trips, sim.clock.now() - t_virtual


#: Where `_open` starts the simulated rig: in this process, or in its own
#: (simulators/rig_process.py); `rig_placement` sets it for the runs of a block.
RIG_PROCESS = False


@contextlib.contextmanager
def rig_placement(process: bool):
    """Run the benchmarks of the block with the simulated rig in its own process (True)."""
    global RIG_PROCESS
    before, RIG_PROCESS = RIG_PROCESS, bool(process)
    try:
        yield
    finally:
        RIG_PROCESS = before


class _RigInItsProcess:
    """A `RigProcess` as the benchmarks see a `SimulatedRig`: ``plant`` is one built from the
    same preset and seed (its truth and cup mass are the child's: the cap stays loose here
    and ``true_mass`` draws no noise), ``clock`` the child's virtual time over its control
    port."""

    def __init__(self, directory: str, **options) -> None:
        self.process = RigProcess(config_dir=directory, **options).start()
        self.plant = SimulatedRig(**options).plant
        self.clock = ControlClient.from_address(self.process.resources["control"])

    def stop(self) -> None:
        self.clock.close()
        self.process.stop()


def _open(fast: bool, directory: str, seed: int = 0, timing: str = "realistic"):
    options = {"preset": "tungsten", "fast": fast, "seed": seed, "timing": timing}
    if RIG_PROCESS:
        sim = _RigInItsProcess(directory, **options)
        return sim, open_rig(sim.process.config_path)
    sim = SimulatedRig(**options).start()
    rig = open_rig(sim.write_config(directory))
    return sim, rig


def _plant_ms(sim, settings: SweepSettings) -> float:
    """Time the emulator spends synthesising one record (it does so after the record window,
    inside the digitizer's *OPC?, so in real time it adds to every step)."""
    record = settings.record(8000.0)
    t0 = sim.clock.now()
    start = time.perf_counter()
    for _ in range(50):
        sim.plant.acquire(t0, record.points, record.duration_s / record.points)
    return (time.perf_counter() - start) / 50 * 1e3


def efficiency(settings: SweepSettings) -> dict:
    """Real-time emulators: per-step overhead over the physics-bound settle + measure time.

    Per step k -> k+1 the physics needs ``measure_s(f_k) + settle_s(f_k+1)`` (whole cycles,
    without record rounding); the rest of the time between record starts is overhead. The
    overhead measured at each start frequency is interpolated over the standard plan.
    """
    rows = []
    with tempfile.TemporaryDirectory() as d:
        sim, rig = _open(False, d)
        try:
            exact = replace(settings, record_quantum=0.0)
            for f0 in EFFICIENCY_STARTS_HZ:
                plan = FrequencyPlan(f0, f0 + 10.0 * (EFFICIENCY_POINTS - 1), 10.0)
                points, summary, trips, _ = _sweep(sim, rig, plan, settings)
                t = np.array([p.time_s for p in points])
                f = np.array([p.frequency_hz for p in points])
                clean = np.array([p.quality.retries == 0 for p in points])
                steps = clean[1:] & clean[:-1]
                steps[0] = False  # the first step still carries the initial levelling
                physics = exact.measure_s(f[:-1]) + exact.settle_s(f[1:])
                overhead = np.diff(t) - physics
                tm = summary.timing
                rows.append({
                    "f_hz": float(f0), "steps": int(steps.sum()),
                    "physics_ms": float(np.mean(physics[steps]) * 1e3),
                    "overhead_ms": float(np.median(overhead[steps]) * 1e3),
                    "overhead_mean_ms": float(np.mean(overhead[steps]) * 1e3),
                    "software_ms": tm.software_s / tm.records * 1e3,
                    "io_ms": tm.io_s / tm.records * 1e3,
                    "digitize_overhead_ms": (tm.record_s - tm.signal_s) / tm.records * 1e3,
                    "round_trips": trips})
            plant_ms = _plant_ms(sim, settings)
        finally:
            rig.close()
            sim.stop()
    fs = STANDARD.frequencies()
    physics = settings.settle_s(fs) + replace(settings, record_quantum=0.0).measure_s(fs)
    starts = [r["f_hz"] for r in rows]

    def overhead_s(key):
        return float(np.sum(np.interp(fs, starts, [r[key] for r in rows]))) / 1e3

    over, over_mean = overhead_s("overhead_ms"), overhead_s("overhead_mean_ms")
    cap = physics.sum() / (physics.sum() + plant_ms / 1e3 * fs.size)
    return {"rows": rows, "physics_s": float(physics.sum()), "overhead_s": over,
            "plant_ms": plant_ms, "plant_cap": float(cap),
            "efficiency": float(physics.sum() / (physics.sum() + over)),
            "efficiency_mean": float(physics.sum() / (physics.sum() + over_mean)),
            "software_ms": float(np.mean([r["software_ms"] for r in rows])),
            "io_ms": float(np.mean([r["io_ms"] for r in rows]))}


def pareto(base: SweepSettings) -> dict:
    """Fast mode: error of M against the truth for settle/measure cycle choices."""
    runs = []
    combos = [(s, m, False) for s in SETTLE_CYCLES for m in MEASURE_CYCLES]
    combos += [(s, m, True) for s in (10, 20) for m in (5, 10)]
    with tempfile.TemporaryDirectory() as d:
        sim, rig = _open(True, d)
        try:
            for settle, measure, adaptive in combos:
                settings = replace(base, settle_cycles=settle, measure_cycles=measure,
                                   adaptive_settle=adaptive, monitor_drive=False,
                                   record_quantum=0.05)
                points, summary, _, virtual = _sweep(sim, rig, PARETO_PLAN, settings)
                f, err, std = _against_truth(sim, points)
                standard = virtual
                bands = [float(np.sqrt(np.mean(err[(f >= lo) & (f < hi)] ** 2)) * 1e3)
                         for lo, hi in BANDS_HZ]
                runs.append({"settle_cycles": settle, "measure_cycles": measure,
                             "adaptive": adaptive, "standard_plan_s": standard,
                             "rms_error_g": float(np.sqrt(np.mean(err**2)) * 1e3),
                             "band_rms_g": bands,
                             "p95_error_g": float(np.percentile(err, 95) * 1e3),
                             "median_z": float(np.median(err / std)),
                             "retries": int(sum(p.quality.retries for p in points))})
        finally:
            rig.close()
            sim.stop()
    return {"plan": asdict(PARETO_PLAN), "runs": runs}


def _against_truth(sim, points):
    """The points' frequencies, errors ``|M - M_true|`` and mass std, kg (arrays)."""
    f = np.array([p.frequency_hz for p in points])
    err = np.abs(np.array([p.mass for p in points]) - sim.plant.true_mass(f))
    return f, err, np.array([p.mass_std for p in points])


def _standard_sweep(settings: SweepSettings, timing: str = "realistic") -> dict:
    """One standard sweep on a fast rig of ``timing``: its points and summary, round trips
    per record, virtual and wall time (s), and the points' errors and std (kg)."""
    with tempfile.TemporaryDirectory() as d:
        sim, rig = _open(True, d, timing=timing)
        try:
            t = time.perf_counter()
            points, summary, trips, virtual = _sweep(sim, rig, STANDARD, settings)
            wall = time.perf_counter() - t
            _, err, std = _against_truth(sim, points)
        finally:
            rig.close()
            sim.stop()
    return {"points": points, "summary": summary, "trips": trips, "virtual_s": virtual,
            "wall_s": wall, "err": err, "std": std}


def full(settings: SweepSettings) -> dict:
    """Fast mode: one standard 1490-point sweep, timed."""
    run = _standard_sweep(settings)
    n, wall, err, tm = len(run["points"]), run["wall_s"], run["err"], run["summary"].timing
    return {"points": n, "wall_s": wall, "virtual_s": run["virtual_s"],
            "per_step_ms": wall / n * 1e3, "records": tm.records,
            "io_ms": tm.io_s / tm.records * 1e3,
            "digitize_ms": tm.record_s / tm.records * 1e3,
            "clock_ms": tm.waiting_s / tm.records * 1e3,
            "software_ms": tm.software_s / tm.records * 1e3,
            "round_trips": run["trips"], "rms_error_g": float(np.sqrt(np.mean(err**2)) * 1e3)}


def modes(settings: SweepSettings) -> dict:
    """Fast mode, each acquisition mode and timing profile: the standard sweep's total
    (virtual) time against its physics-bound time (whole settle + measure cycles per point),
    round trips, error; {mode: {profile: figures}}.

    The emulators charge their profile in virtual time, so the total is what the sweep would
    take on instruments with those figures, less the runner's own software time (given
    separately as wall time per step).
    """
    return {label: _modes_of(replace(settings, acquisition=acquisition))
            for label, acquisition in (("per-step", "step"), ("block", "block"))}


def _modes_of(settings: SweepSettings) -> dict:
    out = {}
    fs = STANDARD.frequencies()
    exact = replace(settings, record_quantum=0.0)
    physics = float(np.sum(exact.settle_s(fs) + exact.measure_s(fs)))
    for timing in ("realistic", "ideal"):
        run = _standard_sweep(settings, timing)
        virtual, err, std, tm = run["virtual_s"], run["err"], run["std"], run["summary"].timing
        out[timing] = {"blocks": asdict(tm.blocks), "points": len(run["points"]), "virtual_s": virtual,
                       "physics_s": physics,
                       "efficiency": physics / virtual, "round_trips": run["trips"],
                       "records": tm.records, "wall_s": run["wall_s"],
                       "software_ms": tm.software_s / tm.records * 1e3,
                       "rms_error_g": float(np.sqrt(np.mean(err**2)) * 1e3),
                       "rms_std_g": float(np.sqrt(np.mean(std**2)) * 1e3)}
    return out


def floors(settings: SweepSettings, n_channels: int = 4) -> dict:
    """The least time the standard plan can take on each timing profile's mean figures
    (simulators/timing.py), no point failing, no level drift, no software time, s.

    Per step: a record costs the :DIGitize arm + the record + complete; the transfers (the
    fixed cost, a round trip and the bytes per channel) and the *OPC? to the generator
    overlap the next point's settle, so a step is arm + measure + complete + max(settle,
    transfers). Block: the plan split by app.blocks.plan_blocks with the profile's fixed
    cost of a list (start delay, list start and error queue round trips, complete,
    preamble + data round trip and fixed cost per channel) and of a point on its own (the
    per-step cost), the points' dwells and the bytes of every segment.
    """
    from effmass.app.blocks import LIST_START_DELAY_S, plan_blocks
    from effmass.simulators.timing import PROFILES

    f = STANDARD.frequencies()
    exact = replace(settings, record_quantum=0.0)
    physics = float(np.sum(exact.settle_s(f) + exact.measure_s(f)))
    out = {}
    for name in ("realistic", "ideal"):
        p = PROFILES[name]

        def mean(span):
            return (span.low_s + span.high_s) / 2

        rtt, rate = mean(p.round_trip), p.transfer_bytes_per_s
        points = np.array([settings.record(x).points for x in f])
        transfers = n_channels * (mean(p.transfer_fixed) + rtt) + \
            n_channels * 2 * points / rate + rtt
        step = mean(p.digitize_arm) + mean(p.digitize_complete) + rtt
        per_step = float(np.sum(step + exact.measure_s(f) + np.maximum(exact.settle_s(f),
                                                                       transfers)))
        fixed_list = (LIST_START_DELAY_S + mean(p.digitize_complete) + 3 * rtt
                      + n_channels * (mean(p.transfer_fixed) + 2 * rtt))
        single = float(np.mean(step + transfers))
        blocks = plan_blocks(f, settings, block_overhead_s=fixed_list, step_overhead_s=single)
        total, lists = 0.0, 0
        for b in blocks:
            if b.size == 1:
                total += float(settings.settle_s(f[b.start]) + settings.measure_s(f[b.start]))
                total += single
            else:
                total += b.size * (b.dwell_s + n_channels * 2 * b.points / rate) + fixed_list
                lists += 1
        out[name] = {"physics_s": physics, "per_step_s": per_step,
                     "per_step_efficiency": physics / per_step,
                     "per_step_overhead_ms": float(np.mean(step + np.maximum(
                         transfers - exact.settle_s(f), 0.0)) * 1e3),
                     "block_s": total, "block_efficiency": physics / total, "lists": lists,
                     "list_fixed_ms": fixed_list * 1e3, "single_ms": single * 1e3}
    return out


def _front(runs):
    ordered = sorted(runs, key=lambda r: (r["standard_plan_s"], r["rms_error_g"]))
    front, best = [], float("inf")
    for r in ordered:
        if r["rms_error_g"] < best:
            front.append(r)
            best = r["rms_error_g"]
    return front


def _plot(runs) -> str:
    name = "sweep_pareto.png"
    try:
        import matplotlib
    except ImportError:  # report-only rewrites keep the figure already drawn
        return name
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    fixed = [r for r in runs if not r["adaptive"]]
    for measure in MEASURE_CYCLES:
        rs = sorted((r for r in fixed if r["measure_cycles"] == measure),
                    key=lambda r: r["standard_plan_s"])
        ax.plot([r["standard_plan_s"] for r in rs], [r["rms_error_g"] for r in rs], "o-",
                ms=3, lw=0.8, label=f"measure {measure} cycles, settle 5..80")
    adaptive = [r for r in runs if r["adaptive"]]
    ax.plot([r["standard_plan_s"] for r in adaptive], [r["rms_error_g"] for r in adaptive],
            "k^", ms=5, label="adaptive settle")
    front = _front(runs)
    ax.plot([r["standard_plan_s"] for r in front], [r["rms_error_g"] for r in front], "k--",
            lw=1, label="Pareto front")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("physics-bound time of the standard 1490-point sweep (s)")
    ax.set_ylabel("rms |M - M_true| (g)")
    ax.set_title("Settle/measure cycles vs error of M (fast mode, standard plan)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / name, dpi=110)
    plt.close(fig)
    return name


def _report(results: dict) -> str:
    lines = ["# Sweep benchmarks", "",
             "Written by `python -m bench.sweep_bench <efficiency|pareto|full>` "
             "(bench/sweep_bench.py) against the emulators of simulators/launcher.py; "
             f"machine: {results.get('machine', '?')}.", ""]
    if "efficiency" in results:
        e = results["efficiency"]
        lines += ["## 1. Sweep efficiency in real time", "",
                  f"Runs of {EFFICIENCY_POINTS} points in 10 Hz steps starting at each "
                  "frequency below, emulators in real-time mode (RealClock). Overhead = time "
                  "between record starts minus the physics-bound measure(f_k) + settle(f_k+1) "
                  "(whole cycles); software = the runner's own time (all but instrument calls "
                  "and waits); I/O = instrument calls other than digitize; digitize overhead = "
                  "digitize time minus the record length (trigger wait + transfer).", "",
                  "| start (Hz) | steps | physics/step (ms) | overhead median (ms) | "
                  "overhead mean (ms) | software (ms) | I/O (ms) | digitize overhead (ms) | "
                  "round trips/record |", "|---|---|---|---|---|---|---|---|---|"]
        for r in e["rows"]:
            lines.append(f"| {r['f_hz']:.0f} | {r['steps']} | {r['physics_ms']:.2f} | "
                         f"{r['overhead_ms']:.2f} | {r['overhead_mean_ms']:.2f} | "
                         f"{r['software_ms']:.2f} | {r['io_ms']:.2f} | "
                         f"{r['digitize_overhead_ms']:.2f} | {r['round_trips']:.2f} |")
        lines += ["", f"Extrapolated to the standard plan (overhead interpolated over "
                  f"frequency): physics-bound {e['physics_s']:.2f} s, overhead "
                  f"{e['overhead_s']:.2f} s, **efficiency {e['efficiency']:.3f}** (with mean "
                  f"instead of median overheads: {e['efficiency_mean']:.3f}). Software "
                  f"overhead {e['software_ms']:.2f} ms/step, instrument I/O "
                  f"{e['io_ms']:.2f} ms/step (mostly hidden in the settle wait). The "
                  f"emulator's own synthesis of a record takes {e['plant_ms']:.2f} ms "
                  "(`plant.acquire`, timed directly), which alone caps the efficiency at "
                  f"{e['plant_cap']:.3f} on the standard plan.", ""]
    if "efficiency_lean" in results:
        e = results["efficiency_lean"]
        lines += ["Without the drive monitor (3 channels instead of 4): **efficiency "
                  f"{e['efficiency']:.3f}** (mean overheads: {e['efficiency_mean']:.3f}); "
                  f"software {e['software_ms']:.2f} ms/step, I/O {e['io_ms']:.2f} ms/step, "
                  f"{np.mean([r['round_trips'] for r in e['rows']]):.2f} round trips/record.",
                  ""]
    if "pareto" in results:
        runs = results["pareto"]["runs"]
        lines += ["## 2. Run time against error (fast mode, truth known)", "",
                  "Plan: the standard 1490 points on the tungsten preset (cap loose). Time: the "
                  "simulated (virtual) time the sweep took: settle + measure + trigger waits + "
                  "re-recorded points, i.e. the physics-bound time of the plan. Error: rms of "
                  "|M - M_true| in grams over the plan and per band; median z = "
                  "|M - M_true| / mass_std (0.83 for pure noise).", "",
                  "| settle cycles | measure cycles | adaptive | sweep time (s) | "
                  "rms error (g) | p95 error (g) | rms <1.5 kHz | 1.5-5 kHz | >5 kHz | "
                  "median z | retries |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        front = {id(r) for r in _front(runs)}
        for r in runs:
            mark = " **(front)**" if id(r) in front else ""
            lines.append(f"| {r['settle_cycles']} | {r['measure_cycles']} | "
                         f"{'yes' if r['adaptive'] else 'no'} | {r['standard_plan_s']:.1f} | "
                         f"{r['rms_error_g']:.3f}{mark} | {r['p95_error_g']:.3f} | "
                         + " | ".join(f"{b:.3f}" for b in r["band_rms_g"])
                         + f" | {r['median_z']:.2f} | {r['retries']} |")
        lines += ["", f"![Pareto front]({_plot(runs)})", "", CHOICE, ""]
    if "full" in results:
        r = results["full"]
        lines += ["## 3. One standard 1490-point sweep in fast mode", "",
                  f"{r['points']} points in **{r['wall_s']:.2f} s** wall "
                  f"({r['per_step_ms']:.2f} ms/step; virtual time {r['virtual_s']:.1f} s); "
                  f"per record: digitize {r['digitize_ms']:.2f} ms (the emulator computes the "
                  f"plant), other I/O {r['io_ms']:.2f} ms, clock {r['clock_ms']:.2f} ms, "
                  f"software {r['software_ms']:.2f} ms; {r['round_trips']:.2f} round trips "
                  f"per record; rms error {r['rms_error_g']:.3f} g. 13 sweeps: about "
                  f"{13 * r['wall_s']:.0f} s.", ""]
    if "full_lean" in results:
        r = results["full_lean"]
        lines += ["Without the drive monitor: "
                  f"**{r['wall_s']:.2f} s** "
                  f"({r['per_step_ms']:.2f} ms/step, {r['round_trips']:.2f} round trips per "
                  f"record, rms error {r['rms_error_g']:.3f} g); 13 sweeps about "
                  f"{13 * r['wall_s']:.0f} s.", ""]
    if "modes" in results:
        lines += ["## 4. Acquisition variants against the timing profiles (fast mode)", "",
                  "`python -m bench.sweep_bench modes` runs the standard 1490-point "
                  "sweep on the tungsten preset per acquisition mode and per timing profile "
                  "of the emulators, all in one run ('before' is the same command at an earlier "
                  "commit, see below) "
                  "(simulators/timing.py). Total = the sweep's simulated time, in which the "
                  "emulators charge every round trip, processing, :DIGitize arm/complete and "
                  "transfer; physics-bound = whole settle + measure cycles per point "
                  "(no record rounding, no retries); efficiency = physics-bound / total. "
                  "Round trips per record, rms |M - M_true| over the plan and the rms of the "
                  "points' own standard errors; software = the runner's wall time per record "
                  "(not in the simulated total).", "",
                  "| variant | profile | total (s) | physics-bound (s) | efficiency | "
                  "round trips/record | records | rms error (g) | rms std (g) | "
                  "software (ms/record) | wall (s) |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for label, by_profile in results["modes"].items():
            for timing, r in by_profile.items():
                lines.append(f"| {label} | {timing} | {r['virtual_s']:.1f} | {r['physics_s']:.2f} | "
                             f"{r['efficiency']:.3f} | {r['round_trips']:.2f} | {r['records']} | "
                             f"{r['rms_error_g']:.3f} | {r['rms_std_g']:.3f} | "
                             f"{r['software_ms']:.2f} | {r['wall_s']:.1f} |")
        lines += ["", "Where block mode's time goes (`python -m bench.sweep_bench modes`, "
                  "app/runner.py BlockCosts, simulated s summed over the lists of the sweep):", "",
                  "| profile | lists | points in lists | plan physics of them | dwells | "
                  "setup | list start + delay | :DIGitize overhead | transfers (MB) | "
                  "error queue | points again on their own (s) | fit+judge (wall s) | "
                  "round trips/list |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for timing, r in results["modes"].get("block", {}).items():
            b = r.get("blocks")
            if not b:
                continue
            lines.append(f"| {timing} | {b['lists']} | {b['points']} | {b['physics_s']:.2f} | "
                         f"{b['dwell_s']:.2f} | {b['setup_s']:.2f} | {b['start_s']:.2f} | "
                         f"{b['digitize_s']:.2f} | {b['transfer_s']:.2f} "
                         f"({b['transfer_bytes'] / 1e6:.2f}) | {b['check_s']:.2f} | "
                         f"{b['remeasured']} ({b['remeasure_s']:.2f}) | {b['fit_s']:.2f} | "
                         f"{b['round_trips'] / max(b['lists'], 1):.1f} |")
        if "floors" in results:
            lines += ["", "Floors: the least time the standard plan takes on each profile's "
                      "mean figures, no point failing, no level drift, no software time "
                      "(`floors()` in bench/sweep_bench.py, figures from simulators/timing.py):",
                      "", "| profile | physics (s) | per-step floor (s) | per-step efficiency "
                      "at most | per-step overhead (ms/step) | block floor (s) | block "
                      "efficiency at most | lists | fixed cost per list (ms) | point on its "
                      "own (ms) |", "|---|---|---|---|---|---|---|---|---|---|"]
            for timing, r in results["floors"].items():
                lines.append(f"| {timing} | {r['physics_s']:.2f} | {r['per_step_s']:.1f} | "
                             f"{r['per_step_efficiency']:.3f} | {r['per_step_overhead_ms']:.1f} | "
                             f"{r['block_s']:.1f} | {r['block_efficiency']:.3f} | {r['lists']} | "
                             f"{r['list_fixed_ms']:.0f} | {r['single_ms']:.0f} |")
        lines += ["", MODES_NOTES, ""]
    from bench.placement_bench import report_section  # it imports this module

    lines += report_section()
    lines += ["## Notes", "", NOTES, ""]
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=("efficiency", "pareto", "full", "modes", "report"))
    args = parser.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    results = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    results["machine"] = f"{platform.machine()}, {platform.python_implementation()} " \
                         f"{platform.python_version()}, 2 cores shared"
    settings = SweepSettings()
    if args.what == "efficiency":
        results["efficiency"] = efficiency(settings)
        results["efficiency_lean"] = efficiency(replace(settings, monitor_drive=False))
    elif args.what == "pareto":
        results["pareto"] = pareto(settings)
    elif args.what == "modes":
        results.setdefault("modes", {}).update(modes(settings))
        results["floors"] = floors(settings)
    elif args.what == "full":
        results["full"] = full(settings)
        results["full_lean"] = full(replace(settings, monitor_drive=False))
    RESULTS.write_text(json.dumps(results, indent=1))
    (OUT / "sweep.md").write_text(_report(results))
    print((OUT / "sweep.md").read_text())


if __name__ == "__main__":
    main()
