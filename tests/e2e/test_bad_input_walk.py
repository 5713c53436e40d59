"""Every CLI option and every rig-config field gets bad input, found by walking the parser and
the config schema: a new option or field without a refusal case fails here.

Each case must be one line ``effmass <command>: error: ...`` with exit 2, no traceback, and
come before any instrument is opened (the rig config points at a counting listener), so no
work is done first.
"""

from __future__ import annotations

import argparse
import dataclasses

import pytest

from effmass.app.cli import build_parser
from effmass.app.config import ClockConfig, DigitizerConfig, GeneratorConfig, PressConfig, SensorsConfig
from effmass.drivers.shaker_limits import ShakerLimits
from tests.cup_records import save_constant_cup
from tests.e2e.test_bad_input import refused, write_rig

# A valid command line per command, so that the option under test is what is refused.
BASE = {
    ("simulate",): ["simulate", "--config-dir", "{tmp}/sim"],
    ("safe",): ["safe", "--rig", "{rig}"],
    ("calibrate-cup",): ["calibrate-cup", "--rig", "{rig}", "--out", "{tmp}/c.json"],
    ("calibrate-press",): ["calibrate-press", "--out", "{tmp}/p.json", "--rig", "{rig}"],
    ("check-mass",): ["check-mass", "--rig", "{rig}", "--cup-mass", "{cup}", "--mass-kg", "0.1",
                      "--out", "{tmp}/k.h5"],
    ("sweep",): ["sweep", "--rig", "{rig}", "--cup-mass", "{cup}", "--out", "{tmp}/r.h5"],
    ("campaign", "new"): ["campaign", "new", "{tmp}/camp", "--material", "x", "--static-mass-kg",
                          "0.1", "--cup-mass", "{cup}", "--press", "{cup}"],
    ("campaign", "turn"): ["campaign", "turn", "{tmp}/camp", "--rig", "{rig}", "--turns", "1"],
    ("campaign", "status"): ["campaign", "status", "{tmp}/camp"],
    ("campaign", "resume"): ["campaign", "resume", "{tmp}/camp", "--rig", "{rig}"],
    ("view",): ["view", "{tmp}/x.csv"],
    ("import",): ["import", "{tmp}/x.csv", "--out", "{tmp}/i.h5"],
    ("replay",): ["replay", "{tmp}/x.csv", "--out", "{tmp}/r.h5"],
    ("analyze",): ["analyze", "{tmp}/x.csv"],
    ("demo",): ["demo", "--out", "{tmp}/demo"],
    ("gui",): ["gui", "--rig", "{rig}"],
    ("figures",): ["figures", "{tmp}/camp", "--out", "{tmp}/figures"],
}

_NUMBER = ["abc", "", "nan", "inf", "-inf", "1e300", "1e400"]
_TEXT = ["", "a\x00b"]


def _options():
    """(command, option string or positional dest, action) for every option taking a value."""
    found = []

    def walk(parser, path):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, path + (name,))
            elif action.nargs != 0 and not isinstance(action, argparse._HelpAction):
                found.append((path, action.option_strings[0] if action.option_strings else None,
                              action))
    walk(build_parser(), ())
    return found


def _values(action) -> list[str]:
    if action.choices is not None:
        return ["magic", ""]
    if action.type in (float, int) or getattr(action.type, "__name__", "") == "_seed":
        return _NUMBER
    return _TEXT


def _shared(path, option) -> bool:
    """A plan option of a command other than ``sweep``: the same parser code (one case each
    there; every value on ``sweep``), which keeps the suite short."""
    return path != ("sweep",) and option in _PLAN_OPTIONS


_PLAN_OPTIONS = {option for path, option, _ in _options() if path == ("calibrate-cup",)
                 and option not in ("--rig", "--out", "--table")}
CASES = [pytest.param(path, option, value, id=f"{' '.join(path)} {option or action.dest}={value!r}")
         for path, option, action in _options()
         for value in (_values(action)[-1:] if _shared(path, option) else _values(action))]


class Accepted(Exception):
    """A bad value got as far as starting a simulator: it was not refused."""


@pytest.fixture(autouse=True)
def no_simulator(monkeypatch):
    """A value the command accepts would start a simulator (and serve, or run a demo, for
    minutes): fail at once instead."""
    def refuse(*args, **kwargs):
        raise Accepted(f"started a simulator with {args} {kwargs}")
    monkeypatch.setattr("effmass.simulators.launcher.SimulatedRig.__init__", refuse)
    monkeypatch.setattr("effmass.app.commands.simulate.serve_forever", refuse)


@pytest.fixture
def files(tmp_path, listener):
    save_constant_cup(tmp_path / "cup.json", 0.5)
    (tmp_path / "x.csv").write_text("# stress_pa: 1e5\n# static_mass_kg: 0.1\n"
                                    "f_hz,M1_kg,M2_kg\n100,0.1,0.001\n200,0.1,0.001\n")
    return {"rig": write_rig(tmp_path / "rig", listener.port), "cup": tmp_path / "cup.json",
            "tmp": tmp_path}


def test_every_command_has_a_valid_base_command_line():
    assert {path for path, _, _ in _options()} <= set(BASE)


@pytest.mark.parametrize(("path", "option", "value"), CASES)
def test_every_option_refuses_bad_values(capsys, files, listener, path, option, value):
    argv = list(BASE[path])
    if option is None:  # a positional: the base's first argument after the command
        argv[len(path)] = value
    elif option in argv:
        argv[argv.index(option) + 1] = value
    else:
        argv += [option, value]
    refused(capsys, argv, files, [])
    assert listener.connections() == 0


def _fields():
    """(section, key, type) of every rig-config field."""
    sections = {"generator": GeneratorConfig, "digitizer": DigitizerConfig, "press": PressConfig,
                "sensors": SensorsConfig, "clock": ClockConfig}
    found = [(name, f.name, f.type) for name, kind in sections.items() for f in dataclasses.fields(kind)]
    found.append(("shaker", "amplifier_gain", "float"))
    found += [("shaker", f.name, f.type) for f in dataclasses.fields(ShakerLimits)]
    return found


def _bad(kind: str) -> list[str]:
    if kind in ("float", "int"):
        return ['"1"', "nan", "inf", "-inf", "1e308", "-1e308", "0"] if kind == "float" else \
            ['"1"', "1.5", "-1", str(2**63), "0"]
    return ["1", '""', "[1]", '"' + "x" * 5000 + '"']


#: Values of the generic cases that are valid for the field (documented defaults).
_VALID = {("digitizer", "drive_channel", "0"), ("clock", "control", '""')}
FIELD_CASES = [pytest.param(section, key, value, id=f"[{section}] {key} = {value[:12]}")
               for section, key, kind in _fields() for value in _bad(kind)
               if (section, key, value) not in _VALID]

_RIG_WITH_CLOCK = "[clock]\nkind = \"real\"\ncontrol = \"\"\n"


@pytest.mark.parametrize(("section", "key", "value"), FIELD_CASES)
def test_every_rig_config_field_refuses_bad_values(capsys, files, listener, section, key, value):
    path = files["rig"]
    lines, current, done = [], None, False
    for line in (path.read_text() + _RIG_WITH_CLOCK).splitlines() + ["[end]"]:
        if line.startswith("["):
            if current == section and not done:
                lines.append(f"{key} = {value}")
                done = True
            current = line.strip("[]")
        elif current == section and line.split("=")[0].strip() == key:
            line, done = f"{key} = {value}", True
        lines.append(line)
    path.write_text("\n".join(lines[:-1]) + "\n")
    refused(capsys, BASE[("sweep",)], files, [key])
    assert listener.connections() == 0
