import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.app.config import RigConfig
from effmass.app.errors import ConfigError

GOOD = """
[generator]
resource = "TCPIP0::127.0.0.1::5025::SOCKET"
timeout_s = 2.0

[shaker]
amplifier_gain = 10.0
max_drive_vpp = 4.0
max_acceleration_ms2 = 400.0
max_displacement_m = 2.0e-3
max_force_n = 100
min_frequency_hz = 5.0
max_frequency_hz = 20000.0

[digitizer]
resource = "TCPIP0::127.0.0.1::5026::SOCKET"
drive_channel = 0

[press]
resource = "socket://127.0.0.1:5027"

[sensors]
file = "sensors.toml"

[clock]
kind = "simulated"
control = "127.0.0.1:6000"
"""


def _write(tmp_path, text):
    p = tmp_path / "rig.toml"
    p.write_text(text)
    return p


def test_loads_the_documented_format_with_defaults(tmp_path):
    cfg = RigConfig.load(_write(tmp_path, GOOD))
    assert cfg.generator.resource.endswith("5025::SOCKET")
    assert cfg.shaker.limits.max_force_n == 100.0 and isinstance(cfg.shaker.limits.max_force_n, float)
    assert cfg.digitizer.timeout_s == 5.0 and cfg.digitizer.accel2_channel == 3
    assert cfg.digitizer.drive_channel == 0
    assert cfg.press.baudrate == 115200
    assert cfg.sensor_file == (tmp_path / "sensors.toml").resolve()
    assert cfg.clock.kind == "simulated" and cfg.clock.control == "127.0.0.1:6000"


def test_press_and_clock_sections_are_optional(tmp_path):
    text = GOOD.split("[press]")[0] + '[sensors]\nfile = "s.toml"\n'
    cfg = RigConfig.load(_write(tmp_path, text))
    assert cfg.press is None and cfg.clock.kind == "real"


def test_missing_file_names_the_path(tmp_path):
    with pytest.raises(ConfigError, match="nowhere.toml does not exist"):
        RigConfig.load(tmp_path / "nowhere.toml")


@pytest.mark.parametrize("old, new, words", [
    ("[shaker]", "[shakr]", r"unknown section.*shakr"),
    ("max_force_n = 100\n", "", r"\[shaker\] max_force_n is missing"),
    ("max_force_n = 100", 'max_force_n = "a lot"', r"\[shaker\] max_force_n = 'a lot' should be a float"),
    ("drive_channel = 0", "drive_channel = 1.5", r"drive_channel = 1.5 should be a int"),
    ("drive_channel = 0", "drive_channel = 2", "share a channel"),
    ("drive_channel = 0", "drive_chanel = 0", r"unknown key.*drive_chanel"),
    ("max_acceleration_ms2 = 400.0", "max_acceleration_ms2 = -1.0",
     r"max_acceleration_ms2 = -1.0 must be a positive number; fix the \[shaker\] section"),
    ("max_acceleration_ms2 = 400.0", "max_acceleration_ms2 = nan", "max_acceleration_ms2 = nan is not finite"),
    ('control = "127.0.0.1:6000"', 'control = ""', "HOST:PORT"),
    ('kind = "simulated"', 'kind = "fast"', "kind = 'fast'"),
    ("timeout_s = 2.0", "timeout_s = 0.0", r"\[generator\] timeout_s = 0.0 must be a positive number"),
    ("min_frequency_hz = 5.0", "min_frequency_hz = 50000.0", "below max_frequency_hz"),
])
def test_bad_configs_name_file_and_key(tmp_path, old, new, words):
    assert old in GOOD
    path = _write(tmp_path, GOOD.replace(old, new))
    with pytest.raises(ConfigError, match=words) as err:
        RigConfig.load(path)
    assert str(path) in str(err.value)


def test_a_value_where_a_section_belongs_is_refused(tmp_path):
    text = "clock = 3\n" + GOOD.split("[clock]")[0]
    with pytest.raises(ConfigError, match=r"must be a \[clock\] section"):
        RigConfig.load(_write(tmp_path, text))


def test_a_file_that_is_not_utf8_is_refused(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_bytes(b"\xff\xfe[generator]\n")
    with pytest.raises(ConfigError, match="not valid UTF-8 TOML"):
        RigConfig.load(path)


def test_missing_section_is_refused(tmp_path):
    text = GOOD.replace('[digitizer]\nresource = "TCPIP0::127.0.0.1::5026::SOCKET"\ndrive_channel = 0\n', "")
    with pytest.raises(ConfigError, match=r"no \[digitizer\] section"):
        RigConfig.load(_write(tmp_path, text))


@settings(deadline=None, max_examples=40)
@given(garbage=st.text(max_size=60))
def test_arbitrary_text_either_loads_or_raises_config_error(tmp_path_factory, garbage):
    path = tmp_path_factory.mktemp("cfg") / "rig.toml"
    path.write_text(GOOD.replace("[sensors]", garbage + "\n[sensors]"), encoding="utf-8")
    try:
        RigConfig.load(path)
    except ConfigError as exc:
        assert str(path) in str(exc)
