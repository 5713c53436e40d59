"""Legacy text spectra become run files that read back as the same spectrum."""

import numpy as np
import pytest

from effmass.app.errors import StorageError
from effmass.app.spectra import spectrum_of
from effmass.app.storage.reader import read_run
from effmass.app.storage.sample import Sample
from effmass.app.text_import import import_text

TEXT = """# legacy export
# static_mass_kg: 0.1
# direction: down
# material: tungsten powder
f_hz,M1_kg,M2_kg,M_std_kg
120,0.1003,0.0004,1e-4
100,0.1001,0.0002,1e-4
110,0.1002,nan,1e-4
"""


def test_import_keeps_values_sorted_by_frequency(tmp_path):
    text = tmp_path / "legacy.csv"
    text.write_text(TEXT)
    run = read_run(import_text(text, tmp_path / "run.h5", stress_pa=44.8e3))
    np.testing.assert_array_equal(run.f_hz, [100, 110, 120])
    np.testing.assert_allclose(run.mass.real[[0, 2]], [0.1001, 0.1003])
    np.testing.assert_allclose(run.mass.imag[[0, 2]], [0.0002, 0.0004])
    assert np.isnan(run.mass[1])  # a missing point stays missing
    assert run.status == "completed" and run.completed_points == 3
    assert run.sample["material"] == "tungsten powder"
    assert run.sample["direction"] == "unload"
    spectrum = spectrum_of(run)
    assert spectrum.stress_pa == 44.8e3 and spectrum.static_mass_kg == 0.1
    assert run.run["metadata"]["imported_from"] == str(text)


def test_import_needs_a_stress_and_a_static_mass(tmp_path):
    text = tmp_path / "bare.csv"
    text.write_text("f_hz,M1_kg,M2_kg\n100,0.1,0.0\n110,0.1,0.0\n")
    with pytest.raises(StorageError, match="gives no stress"):
        import_text(text, tmp_path / "a.h5")
    with pytest.raises(StorageError, match="gives no static mass"):
        import_text(text, tmp_path / "b.h5", stress_pa=1e3)
    path = import_text(text, tmp_path / "c.h5", stress_pa=1e3,
                       sample=Sample(material="glass", static_mass_kg=0.05))
    assert spectrum_of(read_run(path)).mass_std is None


def test_bad_text_names_the_file_and_line(tmp_path):
    text = tmp_path / "bad.csv"
    text.write_text("f_hz,M1_kg,M2_kg\n100,0.1\n")
    with pytest.raises(StorageError, match=r"bad.csv:2"):
        import_text(text, tmp_path / "x.h5", stress_pa=1e3)
    assert not (tmp_path / "x.h5").exists()
