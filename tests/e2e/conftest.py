"""Fixtures of the end-to-end tests.

``cup``: ``tmp_path/cup.json``, the cup-mass record of the default simulated rig's own cup
(`tests.cup_records.constant_cup` of ``simulated_rig.plant.cup_mass_kg``): the sweeps' masses
are then the plant's, without an empty-cup sweep first (``calibrate-cup`` has its own tests).

``listener``: a `tests.e2e.test_bad_input.Listener`, the socket a refused command's rig config
points at (``listener.connections()``: how many connected), closed after the test.
"""

import pytest

from tests.cup_records import save_constant_cup
from tests.e2e.test_bad_input import Listener


@pytest.fixture
def cup(simulated_rig, tmp_path):
    return save_constant_cup(tmp_path / "cup.json", simulated_rig.plant.cup_mass_kg)


@pytest.fixture
def listener():
    with Listener() as lst:
        yield lst
