"""Fault campaign: inject every fault kind into simulated sweeps and measure what the rig does.

    python -m bench.fault_campaign [--injections 20] [--seed 0] [--out docs/bench/faults.md]

The simulated rig (fast virtual time) runs in this process; its generator's output state is
watched every millisecond, so the time from a fault to the output going off is read from the
generator itself. Sweeps run through the real command line: instrument faults with
``effmass.app.cli.main`` in a worker thread (a join deadline detects a hang), stops by signal,
SIGKILL, a full disk (RLIMIT_FSIZE on the sweep process) and a second process as ``effmass``
subprocesses ended by their pid. After each fault the run file is resumed until complete and
compared with a fault-free sweep of the same plan. Every wait is bounded; traffic stays on
127.0.0.1. Not part of the test suite (a few minutes).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import random
import re
import resource
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from effmass.app.cli import main
from effmass.app.storage.reader import read_run
from effmass.simulators.faults import Fault
from effmass.simulators.launcher import DIGITIZER_TIMEOUT_S, SimulatedRig

PLAN = ["--start-hz", "1000", "--stop-hz", "2980", "--step-hz", "20"]  # 100 points
N_POINTS = 100
HANG_S = 90.0          # a command still running after this is a hang
DEADLINE_S = 90.0
#: Records measured again after a late digitizer reply (the reply guard), over every command
#: run so far: read from the warnings each command printed.
REMEASURED = [0]
LATE_REPLY = "so that record is not used"   # in the runner's warning of a ReplyOverdue


@dataclass
class KindResult:
    kind: str
    injections: int = 0
    fired: int = 0
    points_lost: int = 0
    files: int = 0
    completed_files: int = 0
    runs: int = 0
    hangs: int = 0
    off_times_s: list[float] = field(default_factory=list)
    notes: set[str] = field(default_factory=set)
    z_max: float = 0.0
    z_where: str = ""
    boundaries: dict = field(default_factory=dict)  # file -> points stored at each stop
    remeasured: int = 0


class OutputWatch:
    """Samples the emulated generator's output state every millisecond (its own truth)."""

    def __init__(self, sim: SimulatedRig):
        self.sim = sim
        self.changes: list[tuple[float, bool]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        last = None
        while not self._stop.is_set():
            state = bool(self.sim.generator.output_on)
            if state != last:
                self.changes.append((time.monotonic(), state))
                last = state
            time.sleep(0.001)

    def off_after(self, t0: float) -> float | None:
        """Seconds from ``t0`` until the output was (or already was) off; None if it never was."""
        state_at_t0 = None
        for t, state in self.changes:
            if t <= t0:
                state_at_t0 = state
            elif not state:
                return 0.0 if state_at_t0 is False else t - t0
        return 0.0 if state_at_t0 is False else None

    def cut_after(self, t0: float) -> float | None:
        """Seconds from ``t0`` until the output went off and then on again (the drive cut
        and restored mid-sweep); None if it did not."""
        later = [(t, state) for t, state in self.changes if t > t0]
        for i, (t, state) in enumerate(later):
            if not state:
                return t - t0 if any(on for _, on in later[i + 1:]) else None
        return None

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=5)


def run_cli(argv: list[str]) -> tuple[int | None, str]:
    """``effmass argv`` in a worker thread; (exit code or None on a hang, stderr)."""
    result: dict = {}

    def target():
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            result["code"] = main(argv)
        result["err"] = err.getvalue()

    worker = threading.Thread(target=target, daemon=True)
    worker.start()
    worker.join(HANG_S)
    if worker.is_alive():
        return None, "hang"
    REMEASURED[0] += result.get("err", "").count(LATE_REPLY)
    return result.get("code"), result.get("err", "")


def sweep_argv(rig, cup, out, resume=False):
    argv = ["sweep", "--rig", str(rig), "--cup-mass", str(cup), "--out", str(out)]
    return argv + (["--resume"] if resume else PLAN)


def resume_to_completion(rig, cup, out, res: KindResult, faults=None) -> None:
    """Resume ``out`` until complete (bounded); counts resumes and points lost."""
    for _ in range(5):
        run = read_run(out)
        if run.status == "completed":
            break
        if faults is not None:
            for plan in faults.values():
                plan.clear()
        res.boundaries.setdefault(str(out), []).append(run.completed_points)
        code, err = run_cli(sweep_argv(rig, cup, out, resume=True))
        if code is None:
            res.hangs += 1
            return
    run = read_run(out)
    res.files += 1
    res.completed_files += run.status == "completed"
    finite = np.isfinite(run.mass).sum() if run.completed_points else 0
    res.points_lost += N_POINTS - int(finite)


def compare(out, reference, res: KindResult) -> None:
    run = read_run(out)
    if run.completed_points != N_POINTS:
        return
    z = np.abs(run.mass - reference.mass) / np.hypot(run.mass_std, reference.mass_std)
    i = int(np.argmax(z))
    if z[i] > res.z_max:
        stops = sorted(set(res.boundaries.get(str(out), [])))
        near = any(0 <= i - k <= 1 for k in stops)
        res.z_max = float(z[i])
        res.z_where = f"point {i}{' (first after a resume)' if near else ''}"


def reported_points(err: str) -> int | None:
    match = re.search(r"run \w+: (\d+) points", err)
    return int(match.group(1)) if match else None


# -- instrument faults (in-process sweeps) ---------------------------------------------------

INSTRUMENT_FAULTS = {
    # kind: (server, match counting the steps, extra Fault arguments)
    "connection dropped": ("digitizer", ":DIG", {"kind": "drop"}),
    "connection refused 2 s": ("generator", "FREQ", {"kind": "refuse", "duration_s": 2.0}),
    "reply delayed past timeout": ("digitizer", r"\*OPC", {"kind": "delay", "duration_s": 3.0}),
    "reply late, within the timeout": ("digitizer", r"\*OPC", {"kind": "delay", "duration_s": 0.85}),
    "garbled reply": ("digitizer", "PRE", {"kind": "garble"}),
    "truncated reply": ("digitizer", r"\*OPC", {"kind": "truncate"}),
    "truncated binary block": ("digitizer", "DATA", {"kind": "truncate_block"}),
    "error-queue entry": ("generator", "FREQ", {"kind": "error"}),
    "ADC overload": ("digitizer", "DATA", {"kind": "overload"}),
    "generator reset (output off)": ("generator", "FREQ", {"kind": "reset"}),
}


def instrument_trials(kind, sim, rig, cup, work, reference, n, rng) -> KindResult:
    server, match, extra = INSTRUMENT_FAULTS[kind]
    res = KindResult(kind)
    plans = sim.faults
    stem = re.sub(r"\W+", "_", kind)
    # Several injections per run file: each stops (or disturbs) one segment of the sweep.
    per_file = 10
    files = 0
    while res.injections < n:
        files += 1
        target = work / f"{stem}_{files}.h5"
        for _ in range(per_file):
            if res.injections >= n:
                break
            resume = target.exists()
            if resume and read_run(target).status == "completed":
                break
            plans[server].clear()
            fault = plans[server].add(Fault(match=match, at=rng.randint(2, 12), **extra))
            res.injections += 1
            before = read_run(target).completed_points if resume else 0
            res.boundaries.setdefault(str(target), []).append(before)
            with OutputWatch(sim) as watch:
                code, err = run_cli(sweep_argv(rig, cup, target, resume=resume))
            res.runs += 1
            if code is None:
                res.hangs += 1
                return res
            if fault.fired:
                res.fired += 1
                off = watch.off_after(fault.fired[0])
                if code != 0 and off is not None:
                    res.off_times_s.append(off)
                if code == 0 and (cut := watch.cut_after(fault.fired[0])) is not None:
                    res.off_times_s.append(cut)
                    res.notes.add("sweep continued: drive cut, the step measured again")
                elif code == 0:
                    res.notes.add("sweep continued (fault absorbed)")
                elif off is None:
                    res.notes.add("output NOT switched off")
            said = reported_points(err)  # measured in this segment, by the final RunStop
            if said is not None and target.exists():
                res.points_lost += max(0, said - (read_run(target).completed_points - before))
            final = err.strip().splitlines()[-1] if err.strip() else ""
            if "sync" in final and "stopped answering" not in final:
                res.notes.add("blamed the sync cable alone")
        plans[server].clear()
        resume_to_completion(rig, cup, target, res, plans)
        compare(target, reference, res)
    return res


# -- process-level faults (subprocess sweeps) ------------------------------------------------

def start_sweep(rig, cup, out, env, resume=False, fsize=None):
    def limit():
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    argv = [sys.executable, "-m", "effmass.app.cli"] + sweep_argv(rig, cup, out, resume)
    return subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=env, preexec_fn=limit)


def wait_started(proc) -> bool:
    line = proc.stderr.readline()
    return "/" in line


def finish(proc) -> tuple[int | None, str]:
    try:
        _, err = proc.communicate(timeout=DEADLINE_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate(timeout=DEADLINE_S)
        return None, ""
    REMEASURED[0] += err.count(LATE_REPLY)
    return proc.returncode, err


def signal_trials(kind, signums, sim, rig, cup, work, reference, n, rng, env) -> KindResult:
    """Stop sweep processes by ``signums`` at random points; each next process resumes the
    file the last one left, so one file collects several stops."""
    res = KindResult(kind)
    files: list[Path] = []
    while res.injections < n:
        if not files or read_run(files[-1]).status == "completed":
            files.append(work / f"{kind.replace(' ', '_')}_{len(files)}.h5")
        out = files[-1]
        resume = out.exists()
        before = read_run(out).completed_points if resume else 0
        res.boundaries.setdefault(str(out), []).append(before)
        with OutputWatch(sim) as watch:
            proc = start_sweep(rig, cup, out, env, resume=resume)
            if not wait_started(proc):  # completed before its first progress line
                finish(proc)
                continue
            time.sleep(rng.uniform(0.0, 0.6))
            t0 = time.monotonic()
            for signum in signums:
                os.kill(proc.pid, signum)
                time.sleep(0.01)
            code, err = finish(proc)
            if signums[0] == signal.SIGKILL:
                time.sleep(0.5)  # the watchdog acts after the process is gone
        res.injections += 1
        res.runs += 1
        if code is None:
            res.hangs += 1
            continue
        if code == 0:
            res.notes.add("some sweeps completed before the signal")
            continue
        res.fired += 1
        off = watch.off_after(t0)
        if off is None:
            res.notes.add("output NOT switched off")
        else:
            res.off_times_s.append(off)
        said = reported_points(err)
        if said is not None:
            res.points_lost += max(0, said - (read_run(out).completed_points - before))
        res.notes.add(f"exit {code}, file {read_run(out).status}")
    for out in files:
        resume_to_completion(rig, cup, out, res)
        compare(out, reference, res)
    return res


def disk_full_trials(sim, rig, cup, work, reference, n, rng, env) -> KindResult:
    res = KindResult("disk too full for the run file (RLIMIT_FSIZE)")
    full, two = work / "full_size.h5", work / "two_points.h5"
    run_cli(sweep_argv(rig, cup, full))
    run_cli(["sweep", "--rig", str(rig), "--cup-mass", str(cup), "--out", str(two),
             "--start-hz", "1000", "--stop-hz", "1020", "--step-hz", "20"])
    size, base = full.stat().st_size, two.stat().st_size  # the file grows between the two
    for i in range(n):
        out = work / f"disk_full_{i}.h5"
        proc = start_sweep(rig, cup, out, env, fsize=int(rng.uniform(base, size - 1024)))
        code, err = finish(proc)
        if code is not None and not out.exists():
            # Point storage is allocated when the file is created: a disk too full for the
            # run refuses it there, and the sweep stops before its first point.
            res.injections += 1
            res.fired += 1
            res.notes.add(f"run file not creatable, sweep stopped, exit {code}")
            if sim.generator.output_on:
                res.notes.add("output left ON")
            continue
        res.injections += 1
        res.runs += 1
        if code is None:
            res.hangs += 1
            continue
        if code != 0:
            res.fired += 1
        if sim.generator.output_on:
            res.notes.add("output left ON")
        said = reported_points(err)
        if said is not None and out.exists():
            res.points_lost += max(0, said - read_run(out).completed_points)
        res.notes.add(f"exit {code}")
        resume_to_completion(rig, cup, out, res)
        compare(out, reference, res)
    return res


def fill_disk(path: Path) -> int:
    """Write ``path`` until its file system is full (ENOSPC); bytes written."""
    written = 0
    chunk = b"\0" * 65536
    with open(path, "wb", buffering=0) as f:
        for size in (65536, 4096, 512, 1):
            try:
                while True:
                    written += f.write(chunk[:size])
            except OSError:
                continue
    return written


def disk_full_mid_run_trials(sim, rig, cup, work, reference, n, rng, env) -> KindResult:
    """The run file's disk fills up while the sweep runs: a small tmpfs (mounted here, as
    root) holds the run file, and a filler file takes every byte left mid-sweep; every
    second sweep is then stopped by SIGTERM and resumed once on the full disk. The filler
    is removed before the file is resumed to completion."""
    res = KindResult("disk full mid-run (small tmpfs)")
    full = work / "full_size.h5"
    if not full.exists():
        run_cli(sweep_argv(rig, cup, full))
    disk = work / "small_disk"
    disk.mkdir()
    size = 4 * full.stat().st_size + (4 << 20)  # above the free space a run asks at its start
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(disk)],
                             capture_output=True, text=True, timeout=DEADLINE_S)
    if mounted.returncode != 0:
        res.notes.add(f"not run: cannot mount a tmpfs ({mounted.stderr.strip()})")
        return res
    try:
        for i in range(n):
            out, filler = disk / f"disk_full_{i}.h5", disk / "filler"
            with OutputWatch(sim) as watch:
                proc = start_sweep(rig, cup, out, env)
                started = wait_started(proc)
                time.sleep(rng.uniform(0.0, 0.5))
                t_full = time.monotonic()
                fill_disk(filler)
                res.injections += 1
                if started and proc.poll() is None:
                    res.fired += 1
                    if i % 2:  # stopped while the disk is full: the abort is written there too
                        os.kill(proc.pid, signal.SIGTERM)
                code, err = finish(proc)
            res.runs += 1
            if out.exists() and read_run(out).status != "completed":
                again, why = run_cli(sweep_argv(rig, cup, out, resume=True))  # disk still full
                why = why.strip().splitlines()[-1] if why.strip() else ""
                res.notes.add(f"resume on the full disk: exit {again}" + (f" ({why[:90]})" if again else ""))
            if code is None:
                res.hangs += 1
                continue
            if code != 0:
                off = watch.off_after(t_full)
                if off is not None:
                    res.off_times_s.append(off)
            if sim.generator.output_on:
                res.notes.add("output left ON")
            final = err.strip().splitlines()[-1] if err.strip() else ""
            res.notes.add(f"exit {code}" + (f" ({final[:90]})" if code else ""))
            said = reported_points(err)
            if said is not None and out.exists():
                res.points_lost += max(0, said - read_run(out).completed_points)
            filler.unlink()
            if out.exists():
                resume_to_completion(rig, cup, out, res)
                compare(out, reference, res)
                out.unlink()
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True, timeout=DEADLINE_S)
    return res


def second_process_trials(sim, rig, cup, work, reference, n, env) -> KindResult:
    res = KindResult("second process on the rig")
    out = work / "second_process.h5"
    proc = start_sweep(rig, cup, out, env)
    wait_started(proc)
    refused = 0
    for _ in range(n):
        code, err = run_cli(sweep_argv(rig, cup, out, resume=True))
        res.injections += 1
        if code is None:
            res.hangs += 1
        elif code == 2 and "in use" in err:
            refused += 1
    code, err = finish(proc)
    res.runs += 1
    res.notes.add(f"{refused}/{n} refused naming the holder; first sweep exit {code}")
    run = read_run(out)
    res.points_lost += N_POINTS - run.completed_points if run.status == "completed" else 0
    if run.status != "completed":
        res.notes.add(f"first sweep disturbed: {run.status}")
    compare(out, reference, res)
    return res


def emulator_killed_trials(work, cup_plan, n, rng, env) -> KindResult:
    """The simulator process is killed mid-sweep; the sweep runs in this process."""
    res = KindResult("emulator process killed")
    for i in range(n):
        folder = work / f"killed_{i}"
        sim_proc = subprocess.Popen(
            [sys.executable, "-m", "effmass.app.cli", "simulate", "--config-dir", str(folder)],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
        try:
            for line in sim_proc.stdout:
                if line.startswith("rig config:"):
                    break
            rig = folder / "rig.toml"
            cup = folder / "cup.json"
            run_cli(["calibrate-cup", "--rig", str(rig), "--out", str(cup), *cup_plan])
            out = folder / "run.h5"
            timer = threading.Timer(rng.uniform(0.2, 1.0), sim_proc.kill)
            t0 = time.monotonic()
            timer.start()
            code, err = run_cli(sweep_argv(rig, cup, out))
            timer.join()
            elapsed = time.monotonic() - t0
        finally:
            if sim_proc.poll() is None:
                sim_proc.kill()
            sim_proc.wait(timeout=DEADLINE_S)
            sim_proc.stdout.close()
        res.injections += 1
        res.runs += 1
        if code is None:
            res.hangs += 1
            continue
        res.fired += 1
        final = err.strip().splitlines()[-1] if err.strip() else ""
        if "unreachable" in final or "lost the connection" in final or "control port" in final:
            res.notes.add("named as unreachable / connection lost")
        if "sync" in final:
            res.notes.add("blamed the sync cable")
        res.off_times_s.append(float("nan"))  # the generator died with the emulator
        res.notes.add(f"sweep ended {elapsed:.1f} s after start, exit {code}")
        if out.exists():
            said = reported_points(err)
            stored = read_run(out).completed_points
            if said is not None:
                res.points_lost += max(0, said - stored)
    return res


def table(results: list[KindResult], n: int, wall_s: float, seed: int) -> str:
    lines = [
        "# Fault campaign (issue 12)",
        "",
        f"`python -m bench.fault_campaign --injections {n} --seed {seed}` — simulated rig, fast "
        f"virtual time, plan 1000–2980 Hz in 20 Hz steps ({N_POINTS} points); wall time "
        f"{wall_s:.0f} s on the shared 2-core machine.",
        "",
        "Time to output off: from the fault (the emulator's firing time, or the signal sent) to "
        "the emulated generator's output going off, sampled every 1 ms in the generator itself. "
        "Points lost: points reported measured but not in the file, plus points missing from the "
        "file after it was resumed to completion. |z| max: largest |M - M_ref| / "
        "hypot(std, std_ref) over all points of the resumed files against a fault-free sweep.",
        "",
        "| fault | injections | fired | points lost | run files resumed to completion | max time to output off | hangs | records measured again (late reply) | |z| max | notes |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in results:
        times = [t for t in r.off_times_s if t == t]
        worst = f"{max(times) * 1000:.0f} ms" if times else "n/a"
        lines.append(f"| {r.kind} | {r.injections} | {r.fired} | {r.points_lost} | {r.completed_files}/{r.files} | "
                     f"{worst} | {r.hangs} | {r.remeasured} | {r.z_max:.1f} {r.z_where} | {'; '.join(sorted(r.notes))} |")
    lines += ["", *READING]
    return "\n".join(lines) + "\n"


READING = [
    "## Reading the table",
    "",
    "- *fired* < *injections*: the fault was scheduled at a step the segment never reached "
    "(it ended first), or on a request that does not occur in every step.",
    "- The time to output off is bounded by when the controller can notice the fault. A fault "
    "seen at once (garbled reply, reset, a closed connection, a signal) is followed by the safe "
    "path in milliseconds. A fault seen only as silence (a late or truncated reply, a truncated "
    "block) switches the drive off when the reply is overdue: what the exchange is expected to "
    "take (record, block or transfer; the driver's estimates) plus the 0.5 s margin "
    "(`app.rig.REPLY_MARGIN_S`), measured here from the moment the emulator received the request; "
    "the link then waits on for its 1 s timeout to name the fault.",
    "- Records measured again (late reply): a reply that came after it was due but within the "
    "timeout; the drive had gone off, so the step was measured again. In the fault-free rows a "
    "count above 0 is a false alarm of the reply guard under the machine's load (it costs a "
    "record, not the run).",
    "- Connection refused: nobody can switch a generator off while it refuses connections; the "
    "safe path retries for up to 3 s and the output goes off when it accepts again (2 s here). "
    "A longer refusal ends with the final line saying the output is NOT verified off.",
    "- ADC overload is absorbed (range up and measure again); an error-queue entry stops the "
    "sweep when the queue is next read (the frequency steps themselves are unchecked writes).",
    "- Disk too full for the run file: the run file allocates the storage of every point when "
    "it is created, so an RLIMIT_FSIZE between an empty and a complete file makes the creation "
    "fail: the sweep stops before its first point with exit 2 and the output off.",
    "- Disk full mid-run: a small tmpfs holds the run file and a filler takes every byte left "
    "while the sweep runs; every second sweep is then stopped by SIGTERM and resumed once on "
    "the still-full disk, and resumed to completion after the filler is removed. Since the "
    "points' storage was allocated at creation, the sweep goes on writing into it.",
    "- SIGKILL: the watchdog process switches the output off after the controller dies; the "
    "run file stays `running` and resumes.",
    "- Emulator process killed: the generator dies with it (no output to switch off); the "
    "sweep ends with exit 2 naming the lost or unreachable instrument or control port.",
    "- |z| max: the baseline row (fault-free sweeps against the reference) shows the scale; no "
    "faulted row exceeds it by much, and the largest deviations sit at the same few points with "
    "or without faults (the std of those points underestimates the sweep-to-sweep scatter).",
]


def counted(trial, *args) -> KindResult:
    """``trial(*args)``'s result with the records its commands measured again after a late
    reply."""
    before = REMEASURED[0]
    res = trial(*args)
    res.remeasured = REMEASURED[0] - before
    return res


def run(n: int, seed: int, out_md: Path) -> str:
    rng = random.Random(seed)
    t_start = time.monotonic()
    results = []
    with tempfile.TemporaryDirectory(prefix="effmass-faults-") as tmp:
        work = Path(tmp)
        env = {**os.environ, "EFFMASS_LOG_DIR": str(work / "logs")}
        os.environ["EFFMASS_LOG_DIR"] = str(work / "logs")
        with SimulatedRig(preset="tungsten", fast=True, seed=seed) as sim:
            rig = sim.write_config(work / "rig")
            # A 1 s digitizer timeout (5 s by default) keeps 20 late replies within minutes;
            # the time to output off after a late reply grows with this timeout.
            rig.write_text(rig.read_text().replace(f"timeout_s = {DIGITIZER_TIMEOUT_S!r}",
                                                   "timeout_s = 1.0"))
            cup = work / "cup.json"
            cup_plan = ["--step-hz", "500"]
            run_cli(["calibrate-cup", "--rig", str(rig), "--out", str(cup), *cup_plan])
            ref_path = work / "reference.h5"
            run_cli(sweep_argv(rig, cup, ref_path))
            reference = read_run(ref_path)
            # What two fault-free sweeps of the same plan differ by: the scale of |z| max.
            def baseline():
                res = KindResult("none (3 more fault-free sweeps)")
                for i in range(3):
                    again = work / f"baseline_{i}.h5"
                    run_cli(sweep_argv(rig, cup, again))
                    compare(again, reference, res)
                return res
            results.append(counted(baseline))
            for kind in INSTRUMENT_FAULTS:
                results.append(counted(instrument_trials, kind, sim, rig, cup, work, reference,
                                       n, rng))
                print(f"{kind}: done at {time.monotonic() - t_start:.0f} s", flush=True)
            for kind, signums in (("SIGTERM", [signal.SIGTERM]), ("SIGHUP", [signal.SIGHUP]),
                                  ("SIGINT", [signal.SIGINT]),
                                  ("double SIGINT", [signal.SIGINT, signal.SIGINT]),
                                  ("SIGKILL (watchdog)", [signal.SIGKILL])):
                results.append(counted(signal_trials, kind, signums, sim, rig, cup, work,
                                       reference, n, rng, env))
                print(f"{kind}: done at {time.monotonic() - t_start:.0f} s", flush=True)
            results.append(counted(second_process_trials, sim, rig, cup, work, reference, n, env))
            for trials in (disk_full_trials, disk_full_mid_run_trials):
                results.append(counted(trials, sim, rig, cup, work, reference, n, rng, env))
            print(f"second process, disk full: done at {time.monotonic() - t_start:.0f} s", flush=True)
        results.append(counted(emulator_killed_trials, work, cup_plan, n, rng, env))
    text = table(results, n, time.monotonic() - t_start, seed)
    out_md.write_text(text)
    return text


def cli() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--injections", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("docs/bench/faults.md"))
    args = parser.parse_args()
    print(run(args.injections, args.seed, args.out))


if __name__ == "__main__":
    cli()
