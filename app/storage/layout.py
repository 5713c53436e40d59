"""Names, units and version of the run-file layout (documented in ``docs/runfile.md``).

The writer and the reader both take every path, unit and per-point field from here, so the
layout is defined once. Bump :data:`LAYOUT_VERSION` on any change a reader must know about.
"""

from __future__ import annotations

from dataclasses import dataclass

from effmass.app.channels import SIGNAL_ROLES

LAYOUT_VERSION = "1.3"
#: Versions the reader and the resume read: 1.3 added the optional raw records (the
#: ``raw`` group under ``measurement``, present only in a run whose settings keep them);
#: 1.2 added the sweep mode (``mode`` in the plan
#: group and the run metadata of an adaptive run, whose frequency axis is the non-uniform
#: grid it measured; a file without it is a standard run); 1.1 added the ``from_point`` attribute of an
#: embedded calibration (a resume with another calibration) and the campaign identity in the
#: run metadata (``docs/runfile.md``); a 1.0 file reads as one whose records all apply from 0.
READABLE_VERSIONS = ("1.0", "1.1", "1.2", "1.3")
FROM_POINT = "from_point"

ENTRY = "entry"
MASS = f"{ENTRY}/mass"
MEASUREMENT = f"{ENTRY}/measurement"
QUALITY = f"{MEASUREMENT}/quality"
SAMPLE = f"{ENTRY}/sample"
INSTRUMENT = f"{ENTRY}/instrument"
CALIBRATION = f"{ENTRY}/calibration"
RUN = f"{ENTRY}/run"

COMPLETED_POINTS = f"{RUN}/completed_points"
STATUS = f"{RUN}/status"
RESUME_COUNT = f"{RUN}/resume_count"
PLAN_FREQUENCIES = f"{INSTRUMENT}/plan/frequency_hz"
END_TIME = f"{RUN}/end_time"
TIME_DTYPE = "S32"

# Fixed-length so the status can be rewritten in SWMR mode (variable strings cannot).
STATUS_DTYPE = "S16"
STATUSES = ("running", "completed", "aborted", "failed")


@dataclass(frozen=True)
class PointField:
    """One per-point dataset: where it lives, its dtype and its unit."""

    path: str
    dtype: str
    units: str
    long_name: str


def _field(group: str, name: str, dtype: str, units: str, long_name: str) -> PointField:
    return PointField(f"{group}/{name}", dtype, units, long_name)


# The NXdata plot: f is the axis, M2 the default signal (the resonance peaks show there).
FREQUENCY = _field(MASS, "f", "f8", "Hz", "drive frequency")
M1 = _field(MASS, "M1", "f8", "kg", "effective mass, real part M1")
M2 = _field(MASS, "M2", "f8", "kg", "effective mass, imaginary part M2")
M_STD = _field(MASS, "M_std", "f8", "kg", "standard deviation of the complex effective mass")
MASS_FIELDS = (FREQUENCY, M1, M2, M_STD)
SIGNAL = "M2"
AUXILIARY_SIGNALS = ("M1",)

# Complex phasors in the exp(-i omega t) convention, stored as HDF5 compound {r, i}
# (h5py's native complex mapping).
TIME = _field(MEASUREMENT, "time", "f8", "s", "time of the point since the run clock's origin")
FORCE = _field(MEASUREMENT, "force", "c16", "N", "force phasor F")
ACCEL1 = _field(MEASUREMENT, "accel1", "c16", "m/s^2", "acceleration phasor a1")
ACCEL2 = _field(MEASUREMENT, "accel2", "c16", "m/s^2", "acceleration phasor a2")
DRIVE = _field(MEASUREMENT, "drive", "c16", "V", "drive monitor phasor")
MEASUREMENT_FIELDS = (TIME, FORCE, ACCEL1, ACCEL2, DRIVE)

# Raw records (settings.keep_raw_records): each kept point's record, every signal role's
# samples in V at the scope appended to one compressed dataset per role; per point the first
# sample, the sample count (-1: none stored) and the sample interval.
RAW = f"{MEASUREMENT}/raw"
RAW_START = _field(RAW, "start", "i8", "1", "first sample of the point's raw record")
RAW_LENGTH = _field(RAW, "length", "i8", "1", "samples in the point's raw record (-1: none)")
RAW_DT = _field(RAW, "dt", "f8", "s", "sample interval of the point's raw record")
RAW_INDEX_FIELDS = (RAW_START, RAW_LENGTH, RAW_DT)
RAW_SAMPLE_DTYPE = "f4"   # 8- or 16-bit codes at the scope: float32 holds them exactly
RAW_CHUNK = 16384
RAW_COMPRESSION = {"compression": "gzip", "compression_opts": 4, "shuffle": True}


def raw_channel(role: str) -> str:
    """Path of the raw samples of one signal role."""
    return f"{RAW}/{role}"


# Event attribute -> per-point field, for the PointMeasured attributes stored one-to-one.
EVENT_FIELDS = {
    "frequency_hz": FREQUENCY,
    "time_s": TIME,
    "force": FORCE,
    "accel1": ACCEL1,
    "accel2": ACCEL2,
    "drive": DRIVE,
    "mass_std": M_STD,
}

# Per-point quality (app.events.PointQuality). Per-channel mappings are stored one dataset
# per channel, named "<field>_<channel>". Integer fields use -1 for "not measured yet".
QUALITY_PER_CHANNEL = {"snr_db": ("f8", "dB"), "thd": ("f8", "1"), "overload": ("i1", "1")}
QUALITY_SCALARS = {
    "accel_ratio": ("f8", "1"),
    "accel_phase_rad": ("f8", "rad"),
    "drive_vpp": ("f8", "V"),
    "level_error_db": ("f8", "dB"),
    "retries": ("i4", "1"),
    "settle_s": ("f8", "s"),
}


def quality_fields() -> tuple[PointField, ...]:
    """Every per-point quality dataset, per-channel ones first."""
    per_channel = tuple(
        _field(QUALITY, f"{name}_{channel}", dtype, units, f"quality: {name} of {channel}")
        for name, (dtype, units) in QUALITY_PER_CHANNEL.items()
        for channel in SIGNAL_ROLES
    )
    scalars = tuple(_field(QUALITY, name, dtype, units, f"quality: {name}")
                    for name, (dtype, units) in QUALITY_SCALARS.items())
    return per_channel + scalars


# Units of the sample description and of plan/settings fields, by name suffix.
SAMPLE_UNITS = {"size_m": "m", "static_mass_kg": "kg", "stress_pa": "Pa", "cap_turns": "1"}
_SUFFIX_UNITS = (("_hz", "Hz"), ("_s", "s"), ("_db", "dB"), ("_vpp", "V"), ("_v", "V"),
                 ("_pa", "Pa"), ("_kg", "kg"), ("_m", "m"), ("_n", "N"), ("_rad", "rad"))


def units_for(name: str, level_kind: str = "acceleration") -> str:
    """Unit of a plan or settings field, from its name ("1" for counts and ratios)."""
    if name == "level_value":
        return "m/s^2" if level_kind == "acceleration" else "m"
    for suffix, units in _SUFFIX_UNITS:
        if name.endswith(suffix):
            return units
    return "1"
