"""Text input format: parsing, metadata, errors with file and line, write/read round trip."""

import string

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.analysis.errors import InputFormatError
from effmass.analysis.spectrum import Spectrum
from effmass.analysis.textio import format_spectrum_text, parse_spectrum_text, read_spectrum_text, write_spectrum_text
from effmass.common.stress_path import LoadBranch

GOOD = """# tungsten run 3
# stress_pa: 44800
# static_mass_kg: 0.1
# direction: up
# material: tungsten powder
M2_kg,f_hz,M1_kg,M_std_kg
0.002,100,0.1001,1e-4

0.003,110,0.1002,2e-4
# a late comment
nan,120,nan,1e-4
"""


def test_parses_columns_in_header_order_and_metadata():
    s = parse_spectrum_text(GOOD, source="run3.csv")
    np.testing.assert_array_equal(s.f_hz, [100.0, 110.0, 120.0])
    assert s.mass[0] == 0.1001 + 0.002j
    assert s.mass[1] == 0.1002 + 0.003j
    assert np.isnan(s.mass[2])
    np.testing.assert_array_equal(s.mass_std, [1e-4, 2e-4, 1e-4])
    assert s.stress_pa == 44800.0
    assert s.static_mass_kg == 0.1
    assert s.metadata == {"material": "tungsten powder"}
    assert s.branch is LoadBranch.LOAD
    assert s.source == "run3.csv"


def test_reads_a_file_and_keeps_the_path_as_given(tmp_path):
    path = tmp_path / "a.csv"
    path.write_text("f_hz,M1_kg,M2_kg\n100,0.1,0.0\n200,0.2,0.01\n", encoding="utf-8")
    s = read_spectrum_text(path)
    assert s.source == str(path)
    assert s.mass_std is None
    assert s.stress_pa is None


@pytest.mark.parametrize(
    ("text", "where", "word"),
    [
        ("# only comments\n", "", "no header"),
        ("f_hz,M1_kg\n100,0.1\n", ":1:", "lacks column"),
        ("f_hz,M1_kg,M2_kg,phase\n", ":1:", "unknown column 'phase'"),
        ("f_hz,M1_kg,M1_kg,M2_kg\n", ":1:", "twice"),
        ("f_hz,M1_kg,M2_kg\n", ":1:", "no data"),
        ("#c\nf_hz,M1_kg,M2_kg\n100,0.1,0\n110,0.1\n", ":4:", "2 values"),
        ("f_hz,M1_kg,M2_kg\n100,0.1,abc\n", ":2:", "M2_kg = 'abc' is not a number"),
        ("f_hz,M1_kg,M2_kg\n-5,0.1,0\n", ":2:", "f_hz = -5"),
        ("f_hz,M1_kg,M2_kg\nnan,0.1,0\n", ":2:", "f_hz"),
        ("f_hz,M1_kg,M2_kg,M_std_kg\n100,0.1,0,0\n", ":2:", "M_std_kg"),
        ("f_hz,M1_kg,M2_kg\n100,inf,0\n", ":2:", "infinite"),
        ("f_hz,M1_kg,M2_kg\n100,0.1,0\n\n100,0.2,0\n", ":4:", "repeats line 2"),
        ("# stress_pa: 1\n# stress_pa: 2\nf_hz,M1_kg,M2_kg\n", ":2:", "twice"),
        ("# stress_pa: high\nf_hz,M1_kg,M2_kg\n100,0.1,0\n", "", "stress_pa = 'high'"),
        ("# static_mass_kg: 0\nf_hz,M1_kg,M2_kg\n100,0.1,0\n", "", "static_mass_kg = 0.0 kg must be a positive"),
    ],
)
def test_errors_name_the_file_and_line(text, where, word):
    with pytest.raises(InputFormatError) as info:
        parse_spectrum_text(text, source="bad.csv")
    message = str(info.value)
    assert message.startswith("bad.csv" + where)
    assert word in message


def test_unreadable_and_non_utf8_files(tmp_path):
    with pytest.raises(InputFormatError, match="cannot be read"):
        read_spectrum_text(tmp_path / "missing.csv")
    path = tmp_path / "latin.csv"
    path.write_bytes(b"# material: \xe9\nf_hz,M1_kg,M2_kg\n100,0.1,0\n")
    with pytest.raises(InputFormatError, match="UTF-8"):
        read_spectrum_text(path)


_floats = st.floats(allow_nan=False, allow_infinity=False, width=64, min_value=-1e6, max_value=1e6)
_keys = st.text(alphabet=string.ascii_letters + "_", min_size=1, max_size=12).filter(
    lambda k: k not in ("stress_pa", "static_mass_kg", "direction")
)
_values = st.text(alphabet=string.ascii_letters + string.digits + " .-:,", min_size=0, max_size=20).map(str.strip)


@settings(max_examples=40, deadline=None)
@given(
    f=st.lists(st.floats(min_value=1e-3, max_value=1e6, allow_nan=False), min_size=1, max_size=30, unique=True),
    data=st.data(),
    with_std=st.booleans(),
    stress=st.one_of(st.none(), st.floats(min_value=0, max_value=1e9)),
    m0=st.one_of(st.none(), st.floats(min_value=1e-6, max_value=10.0)),
    meta=st.dictionaries(_keys, _values, max_size=4),
    branch=st.sampled_from([None, *LoadBranch]),
)
def test_write_read_round_trip(f, data, with_std, stress, m0, meta, branch):
    n = len(f)
    m1 = data.draw(st.lists(_floats, min_size=n, max_size=n))
    m2 = data.draw(st.lists(_floats, min_size=n, max_size=n))
    std = data.draw(st.lists(st.floats(min_value=1e-12, max_value=1e3), min_size=n, max_size=n)) if with_std else None
    original = Spectrum(f, np.array(m1) + 1j * np.array(m2), mass_std=std, stress_pa=stress,
                        static_mass_kg=m0, source="x.csv", metadata=meta, branch=branch)
    back = parse_spectrum_text(format_spectrum_text(original), source="x.csv")
    np.testing.assert_array_equal(back.f_hz, original.f_hz)
    np.testing.assert_array_equal(back.mass, original.mass)
    if with_std:
        np.testing.assert_array_equal(back.mass_std, original.mass_std)
    else:
        assert back.mass_std is None
    assert back.stress_pa == original.stress_pa
    assert back.static_mass_kg == original.static_mass_kg
    assert back.metadata == original.metadata
    assert back.branch is original.branch


@pytest.mark.parametrize("word, branch", [("up", LoadBranch.LOAD), ("Down", LoadBranch.UNLOAD),
                                          ("unload", LoadBranch.UNLOAD), ("", None)])
def test_direction_line_is_the_branch_of_the_stress_path(word, branch):
    s = parse_spectrum_text(f"# direction: {word}\nf_hz,M1_kg,M2_kg\n100,0.1,0\n")
    assert s.branch is branch and "direction" not in s.metadata


def test_unknown_direction_is_refused():
    with pytest.raises(InputFormatError, match="direction = 'sideways'; write 'up'"):
        parse_spectrum_text("# direction: sideways\nf_hz,M1_kg,M2_kg\n100,0.1,0\n", source="bad.csv")


def test_write_refuses_multiline_metadata(tmp_path):
    s = Spectrum([100.0], [0.1], metadata={"note": "two\nlines"})
    with pytest.raises(InputFormatError, match="note"):
        write_spectrum_text(s, tmp_path / "x.csv")
    s = Spectrum([100.0, 200.0], [0.1, 0.2j], metadata={"material": "glass"})
    write_spectrum_text(s, tmp_path / "ok.csv")
    assert read_spectrum_text(tmp_path / "ok.csv").metadata == {"material": "glass"}


@settings(max_examples=30, deadline=None)
@given(order=st.permutations(["f_hz", "M1_kg", "M2_kg", "M_std_kg"]), rows=st.integers(min_value=1, max_value=8))
def test_column_order_follows_the_header(order, rows):
    values = {"f_hz": [100.0 + 10 * k for k in range(rows)], "M1_kg": [0.1 * k for k in range(rows)],
              "M2_kg": [-0.01 * k for k in range(rows)], "M_std_kg": [1e-4] * rows}
    text = ",".join(order) + "\n" + "".join(",".join(repr(values[c][k]) for c in order) + "\n" for k in range(rows))
    s = parse_spectrum_text(text)
    np.testing.assert_array_equal(s.f_hz, values["f_hz"])
    np.testing.assert_array_equal(s.mass, np.array(values["M1_kg"]) + 1j * np.array(values["M2_kg"]))
    np.testing.assert_array_equal(s.mass_std, values["M_std_kg"])
