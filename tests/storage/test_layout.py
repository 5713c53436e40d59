"""The run file follows the documented layout: NeXus attributes and a unit on every number."""

import h5py
import numpy as np

from effmass.app.storage import layout
from tests.storage.conftest import N_POINTS


def test_nexus_default_chain_points_to_the_mass_plot(finished_run):
    with h5py.File(finished_run, "r") as f:
        assert f.attrs["default"] == "entry"
        entry = f["entry"]
        assert entry.attrs["NX_class"] == "NXentry"
        assert entry.attrs["default"] == "mass"
        mass = entry["mass"]
        assert mass.attrs["NX_class"] == "NXdata"
        assert mass.attrs["signal"] == "M2"
        assert list(mass.attrs["axes"]) == ["f"]
        assert mass.attrs["f_indices"] == 0
        assert mass["f"].shape == (N_POINTS,)
        assert f["entry/sample"].attrs["NX_class"] == "NXsample"
        assert f["entry/instrument"].attrs["NX_class"] == "NXinstrument"


def test_every_numeric_dataset_has_units(finished_run):
    missing = []

    def check(name, item):
        if isinstance(item, h5py.Dataset) and item.dtype.kind in "fciub":
            if not str(item.attrs.get("units", "")):
                missing.append(name)

    with h5py.File(finished_run, "r") as f:
        f.visititems(check)
        assert f["entry/mass/M1"].attrs["units"] == "kg"
        assert f["entry/measurement/accel1"].attrs["units"] == "m/s^2"
        assert f["entry/measurement/quality/snr_db_force"].attrs["units"] == "dB"
        assert f["entry/instrument/settings/level_value"].attrs["units"] == "m/s^2"
        assert f["entry/sample/stress_pa"].attrs["units"] == "Pa"
    assert missing == []


def test_run_group_holds_version_status_and_counter(finished_run):
    with h5py.File(finished_run, "r") as f:
        assert f[layout.RUN].attrs["layout_version"] == layout.LAYOUT_VERSION
        assert f[layout.STATUS][()] == b"completed"
        assert f[layout.COMPLETED_POINTS][()] == N_POINTS
        # Complex phasors are h5py's compound {r, i}.
        assert f[layout.FORCE.path].dtype == np.complex128
        cup = f[f"{layout.CALIBRATION}/cup_mass"]
        assert cup.attrs["kind"] == "cup_mass" and len(cup.attrs["id"]) == 36
        assert cup["mass_kg"].attrs["units"] == "kg"
