"""The ``effmass`` command line run in the test's process."""

from effmass.app.cli import main


def effmass(capsys, *argv):
    """Run ``effmass argv`` (each argument as its ``str``): exit code, stdout, stderr."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err
