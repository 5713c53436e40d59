"""A campaign ready for the operator's window on the fast simulated rig (helpers of the GUI tests).

The calibrations are measured the way the CLI measures them: the empty cup swept through the
runner into a run file, the press load/unload cycle on the simulated stand; then the preset
sample goes into the cup.
"""

from pathlib import Path

from PySide6.QtWidgets import QApplication

from effmass.app.calibration.cup_mass import cup_mass_from_run
from effmass.app.calibration.press import calibrate_press
from effmass.app.calibration.press_data import PressProcedure, record_press_cycle
from effmass.app.campaign import Campaign
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.recording import sweep_to_file
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import Sample
from effmass.simulators.control import ControlClient

# Long enough for the operator to pause and abort it mid-way, short enough to finish in ~1 s.
PLAN = FrequencyPlan(start_hz=2000.0, stop_hz=14000.0, step_hz=40.0)
SETTINGS = SweepSettings()
CALIBRATION_PLAN = FrequencyPlan(start_hz=500.0, stop_hz=2400.0, step_hz=100.0)


def prepared_campaign(folder: Path, simulated, rig, plan: FrequencyPlan = PLAN) -> Campaign:
    """A new campaign in ``folder`` (sweeping ``plan``) with calibrations measured on
    ``simulated``/``rig``."""
    folder.mkdir(parents=True, exist_ok=True)
    with ControlClient.from_address(simulated.resources["control"]) as hands:
        hands.load_empty_cup()
        empty = folder.parent / "empty_cup.h5"
        sweep_to_file(rig, RunFileWriter(empty, Sample("empty cup", None)), CALIBRATION_PLAN,
                      SETTINGS)
        cup = cup_mass_from_run(read_run(empty))
        hands.load_preset_sample()
        press = calibrate_press(record_press_cycle(rig.press, rig.clock,
                                                   PressProcedure(force_limit_n=2500.0)))
    # The rig's facts, not its plant: the same for a rig in its own process.
    sample = Sample(material="tungsten powder", static_mass_kg=simulated.facts.static_mass_kg)
    for record in (cup.record, press.record):
        record.save(folder.parent / f"{record.kind}.json")
    return Campaign.create(folder, sample, (cup, press), plan, SETTINGS)


#: Where a test run leaves a screenshot of each main view (git-ignored) to be looked at.
SCREENSHOTS = Path(__file__).resolve().parents[2] / "test-screenshots"


def save_screenshot(widget, name: str) -> Path:
    """A PNG of ``widget`` as drawn now, in :data:`SCREENSHOTS`."""
    SCREENSHOTS.mkdir(exist_ok=True)
    QApplication.processEvents()    # the layouts a text change asked for, as a screen shows
    path = SCREENSHOTS / f"{name}.png"
    assert widget.grab().save(str(path)), f"could not save {path}"
    return path
