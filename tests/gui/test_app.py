"""Wrong window options and a missing display are typed errors, not crashes."""

import os
import subprocess
import sys

import pytest

from effmass.app.errors import ConfigError
from effmass.app.gui.live_view import LiveSweepWindow
from effmass.app.gui.run_viewer import RunViewerWindow


@pytest.mark.parametrize("options", [{"redraw_hz": 0}, {"redraw_hz": "fast"},
                                     {"stop_timeout_s": float("nan")}])
def test_bad_live_view_options_name_the_option(qtbot, options):
    name = next(iter(options))
    with pytest.raises(ConfigError, match=f"window option {name} = .*positive number"):
        LiveSweepWindow(None, **options)


def test_bad_viewer_refresh_is_refused_before_the_file_is_opened(qtbot, tmp_path):
    with pytest.raises(ConfigError, match="refresh_s"):
        RunViewerWindow(tmp_path / "absent.h5", follow=True, refresh_s=-1.0)


def test_without_a_display_the_windows_raise_instead_of_aborting_the_process():
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")}
    code = ("from effmass.app.errors import ConfigError\n"
            "from effmass.app.gui.app import qt_application\n"
            "try:\n    qt_application()\n"
            "except ConfigError as exc:\n    print(exc)\n")
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "no display" in done.stdout and "ssh -X" in done.stdout
