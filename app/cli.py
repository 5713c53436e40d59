"""The ``effmass`` command line: one subcommand per operator task.

The parser lives here; each subcommand's work lives in ``app/commands/<name>.py`` (``import``
in ``import_text.py``), which never imports this module, and is imported only when that
subcommand runs, so ``effmass analyze`` never loads Qt or pyvisa.
An operator's mistake (any ``EffmassError``, ``InstrumentError`` or ``AnalysisError``) is
printed as one line naming what is wrong and what to do, whether the generator output was
read back off, and the log file holding the details, with exit code 2. Ctrl-C, SIGTERM and
SIGHUP take the same safe path and exit with 128 + the signal number (130, 143, 129); an
unexpected error exits with 3 after its traceback went to the log.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import math
import sys

from effmass.app.commands.arguments import (
    PLAUSIBLE_MAX,
    gui_argument,
    mode_arguments,
    plan_arguments,
    uncertainty_arguments,
)

EXIT_OPERATOR_ERROR = 2
EXIT_INTERRUPTED = 130
EXIT_INTERNAL_ERROR = 3

#: Subcommands whose module is not their name (``import`` is a Python keyword).
_MODULES = {"import": "import_text"}


class _Parser(argparse.ArgumentParser):
    """An option the parser cannot read is one line and exit 2, like every operator error
    (argparse's default prints the whole usage first, burying the line that matters)."""

    def error(self, message: str):
        self.exit(EXIT_OPERATOR_ERROR, f"{self.prog}: error: {message}; see '{self.prog} --help'\n")

    def parse_known_args(self, args=None, namespace=None):
        """Also refuse, for every option of this (sub)command, what no option can mean: an
        empty text or one with a NUL byte, a number that is NaN, infinite or beyond
        ``PLAUSIBLE_MAX``."""
        namespace, extras = super().parse_known_args(args, namespace)
        for action in self._actions:
            given = getattr(namespace, action.dest, action.default)
            if given is action.default or action.dest in ("help", "command", "action"):
                continue
            name = "/".join(action.option_strings) or action.dest
            for value in given if isinstance(given, list) else [given]:
                if isinstance(value, str) and (not value.strip() or "\0" in value):
                    self.error(f"argument {name}: {value!r} is empty or holds a NUL byte")
                if isinstance(value, float) and not math.isfinite(value):
                    self.error(f"argument {name} ({action.dest}): {value} is not finite; give a "
                               "finite number")
                if isinstance(value, float) and abs(value) > PLAUSIBLE_MAX.get(action.dest, math.inf):
                    self.error(f"argument {name} ({action.dest}): {value:g} is beyond any rig of "
                               f"this kind (at most {PLAUSIBLE_MAX[action.dest]:g}); give a real value")
        return namespace, extras


def _seed(text: str) -> int:
    """A random seed: a whole number 0 .. 2**32 - 1 (what NumPy's generators take)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if not 0 <= value < 2**32:
        raise argparse.ArgumentTypeError(f"{value} is outside 0 .. 2**32 - 1")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="effmass",
        description="Effective mass of granular matter: rig control, acquisition, analysis.")
    parser.add_argument("--version", action="version", version=f"effmass {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("simulate", help="start the simulated rig and print its resource strings")
    p.add_argument("--sample", "--preset", dest="preset", default="tungsten", metavar="SAMPLE",
                   help="tungsten, glass or steel (pole-model presets) or packing:<material>[:<grains>], "
                        "a simulated packing (docs/packing.md); default tungsten")
    p.add_argument("--realtime", action="store_true",
                   help="simulated time runs with the wall clock (rehearsal); default: fast")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--config-dir", default="sim-rig",
                   help="where to write rig.toml and sensors.toml for the drivers")
    p.add_argument("--replay", default=None,
                   help="replay a recorded M(f) (run file or f_hz,M1_kg,M2_kg text file)")
    p.add_argument("--turns", type=float, default=None,
                   help="cap turns of the simulated cup at start")

    p = sub.add_parser("safe", help="switch every output of the rig off and read it back")
    p.add_argument("--rig", required=True, help="rig config (TOML)")
    p.add_argument("--force", action="store_true",
                   help="also while another effmass process holds the rig (emergency)")

    p = sub.add_parser("calibrate-cup", help="sweep the empty cup and store its mass M_c")
    p.add_argument("--rig", required=True, help="rig config (TOML)")
    p.add_argument("--out", required=True, help="calibration record to write (JSON)")
    p.add_argument("--table", action="store_true",
                   help="store M_c as a table over frequency instead of a constant")
    plan_arguments(p)

    p = sub.add_parser("calibrate-press",
                       help="stress-displacement calibration of plug + powder in the cup")
    p.add_argument("--out", required=True, help="calibration record to write (JSON)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--rig", help="rig config (TOML) whose [press] runs a load/unload cycle")
    src.add_argument("--csv", help="CSV export of another testing machine (force, displacement)")
    p.add_argument("--max-force-n", type=float, default=None,
                   help="turn-around force of the load/unload run (N)")
    p.add_argument("--speed-mm-min", type=float, default=None, help="crosshead speed (mm/min)")

    p = sub.add_parser("check-mass", help="known-mass check: a solid mass must read flat")
    p.add_argument("--rig", required=True)
    p.add_argument("--cup-mass", required=True, help="cup-mass calibration record (JSON)")
    p.add_argument("--mass-kg", type=float, required=True, help="the weighed solid mass (kg)")
    p.add_argument("--out", required=True,
                   help="run file of the check (HDF5); the check record goes beside it (.json)")
    plan_arguments(p)

    p = sub.add_parser("sweep", help="run one stepped-sine sweep into a run file")
    p.add_argument("--rig", required=True)
    p.add_argument("--cup-mass", required=True, help="cup-mass calibration record (JSON)")
    p.add_argument("--out", required=True, help="run file to write (HDF5)")
    p.add_argument("--stress-pa", type=float, default=None)
    p.add_argument("--static-mass-kg", type=float, default=None, help="weighed sample mass M0")
    p.add_argument("--material", default="unknown", help="sample material, stored in the run")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run file from its last stored point "
                        "(with the plan and settings stored in it)")
    p.add_argument("--allow-calibration-change", action="store_true",
                   help="with --resume: continue with another --cup-mass record than the run's; "
                        "both are stored with the point where they change")
    gui_argument(p)
    plan_arguments(p)
    mode_arguments(p)

    p = sub.add_parser("campaign", help="a stress series, one sweep per cap turn")
    csub = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    c = csub.add_parser("new", help="start a campaign folder for one sample")
    c.add_argument("folder")
    c.add_argument("--material", required=True)
    c.add_argument("--size", default="", help="grain size, e.g. '150 um'")
    c.add_argument("--shape", default="")
    c.add_argument("--coating", default="")
    c.add_argument("--static-mass-kg", type=float, required=True, help="weighed sample mass M0")
    c.add_argument("--cup-mass", required=True, help="cup-mass calibration record (JSON)")
    c.add_argument("--press", required=True, help="press calibration record (JSON)")
    c.add_argument("--pitch-m", type=float, default=None, help="cap thread pitch (m per turn)")
    plan_arguments(c)
    c = csub.add_parser("turn", help="sweep at the cap turn count the operator has set")
    c.add_argument("folder")
    c.add_argument("--rig", required=True)
    c.add_argument("--turns", type=float, required=True,
                   help="cap turns from first contact, as set on the cup")
    gui_argument(c)
    mode_arguments(c)
    c = csub.add_parser("status", help="list the runs of a campaign")
    c.add_argument("folder")
    c = csub.add_parser("resume", help="finish the run an interruption left incomplete")
    c.add_argument("folder")
    c.add_argument("--rig", required=True)
    gui_argument(c)

    p = sub.add_parser("gui", help="the operator's window: instruments, campaign, live sweep, "
                                   "analysis")
    rig = p.add_mutually_exclusive_group(required=True)
    rig.add_argument("--rig", help="rig config (TOML)")
    rig.add_argument("--sim", action="store_true",
                     help="start the simulated rig in this process and open the window on it")
    p.add_argument("--campaign", default=None, help="campaign folder to open")
    p.add_argument("--preset", default="tungsten", choices=["tungsten", "glass", "steel"],
                   help="simulated sample (--sim)")
    p.add_argument("--seed", type=_seed, default=0, help="simulator seed (--sim)")
    p.add_argument("--realtime", action="store_true", help="simulated rig in real time (--sim)")
    p.add_argument("--config-dir", default=None,
                   help="where --sim writes rig.toml and sensors.toml (default: a temporary folder)")

    p = sub.add_parser("figures", help="a campaign's analysis views as PNG and SVG files")
    p.add_argument("campaign", help="campaign folder")
    p.add_argument("--out", required=True, help="folder for the figure files")
    uncertainty_arguments(p)

    p = sub.add_parser("view", help="show a run file (M1, M2 and quality against f)")
    p.add_argument("run", help="run file (HDF5)")
    p.add_argument("--follow", action="store_true",
                   help="follow a run while it is being written")

    p = sub.add_parser("import", help="turn a legacy f_hz,M1_kg,M2_kg text file into a run file")
    p.add_argument("input")
    p.add_argument("--out", required=True)
    p.add_argument("--stress-pa", type=float, default=None)
    p.add_argument("--static-mass-kg", type=float, default=None)

    p = sub.add_parser("replay", help="replay a recorded M(f) through the simulated rig")
    p.add_argument("input", help="run file or f_hz,M1_kg,M2_kg text file")
    p.add_argument("--out", required=True, help="run file to write (HDF5)")
    p.add_argument("--seed", type=_seed, default=1, help="seed of the fresh noise")
    p.add_argument("--realtime", action="store_true")
    p.add_argument("--rig-process", action="store_true",
                   help="run the simulated rig in a process of its own (default: in this one, "
                        "which is faster on a 2-core machine; docs/bench/sweep.md)")

    p = sub.add_parser("analyze", help="normal modes from run files, campaign folders or text")
    p.add_argument("inputs", nargs="+", metavar="INPUT")
    p.add_argument("--json", default=None, metavar="OUT", help="write the JSON document here")
    p.add_argument("--method", default="default", choices=["default", "reference"])
    uncertainty_arguments(p)
    p.add_argument("--stress-pa", type=float, default=None, help="override the stress (Pa)")
    p.add_argument("--static-mass-kg", type=float, default=None, help="override M0 (kg)")
    p.add_argument("--press", default=None,
                   help="press calibration record (JSON) giving alpha for Omega and delta")
    p.add_argument("--allow-incomplete", action="store_true",
                   help="analyse interrupted run files too (flagged in the table and the JSON)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS|local",
                   help="fit the runs as tasks on a Dask cluster: a scheduler's address "
                        "(tcp://host:port) or 'local' for one started for this command")

    p = sub.add_parser("demo", help="a full simulated campaign, calibrations to analysis")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--sample", "--preset", dest="preset", default="tungsten", metavar="SAMPLE",
                   help="tungsten, glass or steel (pole-model presets) or packing:<material>[:<grains>], "
                        "a simulated packing (docs/packing.md); default tungsten")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--realtime", action="store_true")
    p.add_argument("--stresses", type=int, default=13, help="number of stresses (default 13)")
    p.add_argument("--rig-process", action="store_true",
                   help="run the simulated rig in a process of its own (default: in this one, "
                        "which is faster on a 2-core machine; docs/bench/sweep.md)")
    plan_arguments(p)
    mode_arguments(p)
    # The drive monitor is not needed for M = F/a - M_c; the demo skips it for speed.
    p.set_defaults(monitor_drive=False)
    return parser


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("effmass")
    except PackageNotFoundError:
        return "unknown"


def _operator_errors() -> tuple[type[BaseException], ...]:
    from effmass.analysis.errors import AnalysisError
    from effmass.app.errors import EffmassError
    from effmass.drivers.errors import InstrumentError
    from effmass.simulators.errors import SimulatorError
    return (EffmassError, InstrumentError, AnalysisError, SimulatorError)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    name = _MODULES.get(args.command, args.command.replace("-", "_"))
    from effmass.app.fault_report import CommandLog
    from effmass.app.stop_signals import interrupted_by, stopping_on_signals

    if "effmass.app.rig" in sys.modules:  # a rig of an earlier call in this process
        sys.modules["effmass.app.rig"].Rig.last_output_off_verified = None
    prefix = f"effmass {args.command}:"
    journal = CommandLog(args.command)
    # Run as the program (no argv given), a signal while exiting is ignored.
    with journal.capturing(), stopping_on_signals(restore=argv is not None):
        module = None
        try:
            module = importlib.import_module(f"effmass.app.commands.{name}")
            return int(module.run(args) or 0)
        except _operator_errors() as error:
            print(f"{prefix} error: {error}{_resume_hint(module, args, error)}{_output()}"
                  f"{journal.where()}", file=sys.stderr)
            return EXIT_OPERATOR_ERROR
        except KeyboardInterrupt as interrupt:
            print(f"{prefix} {interrupted_by(interrupt)}; measured points kept."
                  f"{_output()}{journal.where()}", file=sys.stderr)
            return getattr(interrupt, "exit_code", EXIT_INTERRUPTED)
        except Exception as error:
            logging.getLogger("effmass").exception("unexpected error in effmass %s", args.command)
            print(f"{prefix} internal error ({type(error).__name__}: {error}); please report it."
                  f"{_output()}{journal.where()}", file=sys.stderr)
            return EXIT_INTERNAL_ERROR


def _resume_hint(module, args, error: BaseException) -> str:
    """After an instrument dropped out: the command that goes on with the points kept, as the
    command module's ``resume_command`` gives it ('' if it has none or nothing is kept)."""
    from effmass.drivers.errors import InstrumentError
    command = getattr(module, "resume_command", None)
    if not isinstance(error, InstrumentError) or command is None:
        return ""
    try:
        again = command(args)
    except _operator_errors():
        return ""  # the campaign or file that would say what is kept cannot be read: no hint
    return f" The measured points are kept; once fixed, go on with '{again}'." if again else ""


def _output() -> str:
    """The generator output state left by the last rig this process opened."""
    rig = sys.modules.get("effmass.app.rig")
    if rig is None:
        return ""
    from effmass.app.fault_report import output_state
    return output_state(rig.Rig.last_output_off_verified)


if __name__ == "__main__":
    sys.exit(main())
