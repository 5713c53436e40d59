"""The layering is checked, and every subpackage is installed.

The import contracts live in pyproject.toml ([tool.importlinter]); this runs ``lint-imports`` on
them as CI does, in a subprocess (import-linter prints its report), without a cache in the tree.
"""

import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
LINT_IMPORTS = ("import sys; from importlinter.cli import lint_imports_command; "
                "sys.argv = ['lint-imports', '--no-cache']; lint_imports_command()")


def test_every_import_contract_is_kept():
    done = subprocess.run([sys.executable, "-c", LINT_IMPORTS], cwd=ROOT, capture_output=True,
                          text=True, timeout=100)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
    contracts = PYPROJECT["tool"]["importlinter"]["contracts"]
    assert f"Contracts: {len(contracts)} kept, 0 broken." in done.stdout


def test_the_wheel_lists_every_subpackage():
    setuptools = PYPROJECT["tool"]["setuptools"]
    found, unpackaged = set(), set()
    for name, folder in setuptools["package-dir"].items():
        for source in (ROOT / folder).rglob("*.py"):
            package = ".".join([name, *source.parent.relative_to(ROOT / folder).parts])
            if (source.parent / "__init__.py").is_file():
                found.add(package)
            else:
                unpackaged.add(str(source.relative_to(ROOT)))
    assert not unpackaged, f"{sorted(unpackaged)} would not be installed: add an __init__.py"
    assert found == set(setuptools["packages"]), (
        f"add {sorted(found - set(setuptools['packages']))} to [tool.setuptools] packages, "
        f"drop {sorted(set(setuptools['packages']) - found)}")


def test_every_installed_name_lives_under_effmass():
    names = [*PYPROJECT["tool"]["setuptools"]["packages"], *PYPROJECT["tool"]["setuptools"]["package-dir"]]
    assert all(name.startswith("effmass.") for name in names), names


def test_the_command_line_starts_without_the_instrument_layer():
    """``effmass analyze`` and the dry checks need no VISA layer; only commands that open a rig load it."""
    code = "import sys, effmass.app.cli; print(sorted(m for m in ('pyvisa', 'serial', 'h5py') if m in sys.modules))"
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "pyvisa" not in done.stdout and "serial" not in done.stdout, done.stdout
