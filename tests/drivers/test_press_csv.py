"""CSV exports of other frames -> force/displacement in SI."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.drivers.errors import CsvFormatError
from effmass.drivers.press_csv import load_press_csv, parse_press_csv

BLUEHILL = '''"Results Table 1"
"Sample","tungsten cup 3"

"Time","Extension","Load"
"(s)","(mm)","(kN)"
"0.000","0.0000","0.00012"
"0.100","0.0105","0.0213"
"0.200","0.0211","0.0455"
'''


def test_bluehill_units_on_second_row(tmp_path):
    path = tmp_path / "bluehill.csv"
    path.write_text(BLUEHILL, encoding="utf-8-sig")
    curve = load_press_csv(path)
    np.testing.assert_allclose(curve.displacement_m, [0.0, 10.5e-6, 21.1e-6])
    np.testing.assert_allclose(curve.force_n, [0.12, 21.3, 45.5])
    assert curve.columns == ("Extension", "Load")
    assert curve.source == str(path)


def test_units_in_header_and_semicolon_decimal_comma():
    text = "Zeit [s];Standardkraft Force [N];Position [in]\n0;1,5;0,01\n1;2,5;0,02\n"
    curve = parse_press_csv(text)
    np.testing.assert_allclose(curve.force_n, [1.5, 2.5])
    np.testing.assert_allclose(curve.displacement_m, [0.000254, 0.000508])


@pytest.mark.parametrize("text, match", [
    ("Time (s),Stress (MPa)\n0,1\n1,2\n", "no header row with a force column"),
    ("Extension,Load\n0,0\n1,1\n", "column 'Extension' has no unit"),
    ("Extension (mm),Load (psi)\n0,0\n1,1\n", "unit 'psi', which is not a force unit"),
    ("Extension (mm),Load (N)\n0,0\n1,1\n2,oops\n", "line 4: 'Load \\(N\\)' value 'oops'"),
    ("Extension (mm),Load (N)\n0,0\n1\n", "line 3: 1 fields"),
    ("Extension (mm),Load (N)\n0,nan\n1,1\n", "line 2: .* not finite"),
    ("Extension (mm),Load (N)\n0,0\n", "only 1 data rows"),
])
def test_bad_exports(text, match):
    with pytest.raises(CsvFormatError, match=match):
        parse_press_csv(text, source="frame.csv")


def test_unreadable_file(tmp_path):
    with pytest.raises(CsvFormatError, match="cannot read"):
        load_press_csv(tmp_path / "missing.csv")


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e4, 1e4)), min_size=2, max_size=30),
       st.sampled_from([("mm", 1e-3), ("m", 1.0), ("in", 0.0254)]),
       st.sampled_from([("N", 1.0), ("kN", 1e3), ("lbf", 4.4482216152605)]))
def test_round_trip_of_written_values(rows, length_unit, force_unit):
    lines = [f"Displacement ({length_unit[0]}),Force ({force_unit[0]}),Time (s)"]
    lines += [f"{d!r},{f!r},0" for d, f in rows]
    curve = parse_press_csv("\n".join(lines) + "\n")
    np.testing.assert_allclose(curve.displacement_m, [d * length_unit[1] for d, _ in rows])
    np.testing.assert_allclose(curve.force_n, [f * force_unit[1] for _, f in rows])
