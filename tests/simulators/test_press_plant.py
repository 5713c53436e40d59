"""Press plant: power law on loading and unloading, hysteresis, cap turns -> stress."""

import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.simulators.plant.errors import PlantParameterError
from effmass.simulators.plant.press import CapThread, PressPlant, StandFixture
from effmass.simulators.plant.sample import SampleModel

PAPER_STRESSES_PA = np.geomspace(44.8e3, 6.39e6, 13)


def loglog_slope(x, y):
    return np.polyfit(np.log(x), np.log(y), 1)[0]


@pytest.mark.parametrize("name", ["tungsten", "glass", "steel"])
def test_load_and_unload_give_alpha_back(name):
    sample = SampleModel.preset(name)
    press = PressPlant.for_sample(sample)
    d_load = np.linspace(0.05e-3, 3e-3, 40)
    load = np.array([press.move_to(d) for d in d_load])
    d_unload = d_load[::-1][1:]
    unload = np.array([press.move_to(d) for d in d_unload])
    a_load, a_unload = loglog_slope(d_load, load), loglog_slope(d_unload, unload)
    assert (a_load + a_unload) / 2 == pytest.approx(sample.alpha, abs=1e-9)
    assert a_unload > a_load


def test_unload_branch_lies_below_load_and_reload_retraces_it():
    press = PressPlant()
    press.move_to(2e-3)
    unloaded = press.move_to(1e-3)
    assert unloaded < press.force_n(1e-3, loading=True)
    assert press.force_n(1e-3, loading=False) == pytest.approx(unloaded)
    assert press.move_to(1.5e-3) == pytest.approx(press.force_n(1.5e-3, loading=False, turning_m=2e-3))
    assert press.move_to(2.5e-3) == pytest.approx(press.force_n(2.5e-3))   # back on the virgin branch
    assert press.turning_m == 2.5e-3


def test_force_is_stress_times_cup_area_and_zero_before_contact():
    press = PressPlant()
    assert press.area_m2 == pytest.approx(np.pi * 0.0254**2 / 4)
    assert press.force_n(3e-3) == pytest.approx(6.39e6 * press.area_m2)
    assert press.move_to(-1e-3) == 0.0


def test_the_paper_stresses_take_a_sensible_number_of_turns():
    press, cap = PressPlant(), CapThread()
    turns = np.array([cap.turns_for(press.displacement_for_stress(s)) for s in PAPER_STRESSES_PA])
    assert 0.02 < turns[0] < 0.1 and 2.0 < turns[-1] < 4.0
    for s, n in zip(PAPER_STRESSES_PA, turns):
        assert press.load_stress_pa(cap.displacement_m(n)) == pytest.approx(s, rel=1e-9)


def test_stand_and_cap_geometry():
    assert StandFixture(contact_travel_m=5e-3).displacement_m(5.5e-3) == pytest.approx(0.5e-3)
    cap = CapThread(pitch_m=1.5e-3, contact_turns=0.25)
    assert cap.displacement_m(1.25) == pytest.approx(1.5e-3)
    assert cap.turns_for(cap.displacement_m(2.7)) == pytest.approx(2.7)


@settings(deadline=None, max_examples=40)
@given(d=st.floats(1e-6, 5e-3), turn=st.floats(1e-6, 5e-3))
def test_unload_never_exceeds_load(d, turn):
    press = PressPlant()
    assert press.force_n(d, loading=False, turning_m=turn) <= press.force_n(d) * (1 + 1e-12)


def test_concurrent_moves_keep_a_consistent_memory():
    press = PressPlant()
    threads = [threading.Thread(target=lambda: [press.move_to(d) for d in np.linspace(0, 3e-3, 200)])
               for _ in range(3)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(timeout=10)
    assert press.turning_m == 3e-3


def test_bad_parameters_are_refused():
    with pytest.raises(PlantParameterError, match="alpha"):
        PressPlant(alpha=-1.0)
    with pytest.raises(PlantParameterError, match="hysteresis"):
        PressPlant(alpha=1.1, hysteresis=1.2)
    with pytest.raises(PlantParameterError, match="displacement"):
        PressPlant().move_to(float("nan"))
    with pytest.raises(PlantParameterError, match="pitch_m"):
        CapThread(pitch_m=0.0)
