"""Calibration records survive JSON; bad records and files say what is wrong."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.app.errors import CalibrationError
from effmass.app.records import CalibrationRecord

finite = st.floats(allow_nan=True, allow_infinity=False, width=64)


@settings(deadline=None, max_examples=40)
@given(scalar=finite, array=st.lists(finite, min_size=1, max_size=20), text=st.text(max_size=20))
def test_json_round_trip(tmp_path_factory, scalar, array, text):
    record = CalibrationRecord(kind="cup_mass", values={"m_kg": scalar, "f_hz": array, "note": text},
                               units={"m_kg": "kg", "f_hz": "Hz"}, source=text)
    path = tmp_path_factory.mktemp("rec") / "r.json"
    again = CalibrationRecord.load(record.save(path))
    assert again == record
    assert isinstance(again.values["f_hz"], np.ndarray) and not again.values["f_hz"].flags.writeable


def test_records_need_units_a_known_kind_and_a_uuid():
    with pytest.raises(CalibrationError, match="no unit for"):
        CalibrationRecord(kind="press", values={"alpha": 1.15}, units={})
    with pytest.raises(CalibrationError, match="unknown"):
        CalibrationRecord(kind="magic", values={}, units={})
    with pytest.raises(CalibrationError, match="not a UUID"):
        CalibrationRecord(kind="press", values={}, units={}, id="123")


def test_bad_files(tmp_path):
    with pytest.raises(CalibrationError, match="cannot read"):
        CalibrationRecord.load(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(CalibrationError, match="not valid JSON"):
        CalibrationRecord.load(tmp_path / "bad.json")
    (tmp_path / "odd.json").write_text(json.dumps({"kind": "press"}))
    with pytest.raises(CalibrationError, match="not a valid calibration record"):
        CalibrationRecord.load(tmp_path / "odd.json")
