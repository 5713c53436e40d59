"""The suite's strictness holds: warnings are errors, every test has a timeout, markers are
declared, and the leak guard runs around every test."""


def test_warnings_are_errors(pytestconfig):
    assert pytestconfig.getini("filterwarnings")[0] == "error"


def test_every_test_has_a_timeout(pytestconfig):
    assert 0 < float(pytestconfig.getini("timeout")) <= 120
    assert pytestconfig.getini("timeout_method") == "thread"


def test_markers_and_config_are_strict(pytestconfig):
    assert pytestconfig.option.strict_markers and pytestconfig.option.strict_config
    assert pytestconfig.getini("xfail_strict") is True


def test_the_leak_guard_runs_around_every_test(request):
    assert "no_leaks" in request.fixturenames
