"""Text input format of an effective-mass spectrum (comma-separated, one run per file).

Format::

    # any free comment line
    # stress_pa: 44800
    # static_mass_kg: 0.1
    # direction: up
    # material: tungsten powder
    f_hz,M1_kg,M2_kg,M_std_kg
    100,0.1001,0.0002,1e-4
    110,0.1002,0.0002,1e-4

* Before the header, lines starting with ``#`` are comments; those of the form
  ``# key: value`` (key of letters, digits and ``_``) are metadata.  ``stress_pa`` (Pa, >= 0)
  and ``static_mass_kg`` (kg, > 0) become the spectrum's fields, ``direction`` (``up``: the
  load branch of the stress path, ``down``: unload; ``load``/``unload`` are read too) becomes
  ``Spectrum.branch``; every other key (material, size, shape, damping, ...) is kept as a
  string in ``Spectrum.metadata``.  This is the only place that spells the branch up/down.
* The header is the first non-comment line and names the columns, in any order:
  ``f_hz`` (Hz, > 0), ``M1_kg`` and ``M2_kg`` (real and imaginary part of ``M``, kg) are
  required, ``M_std_kg`` (complex-noise standard deviation, kg, > 0) is optional.
* Each data line has one number per column.  ``nan`` in ``M1_kg``/``M2_kg`` marks a missing
  point.  Blank lines and ``#`` lines after the header are ignored.

Every problem raises :class:`~analysis.errors.InputFormatError` naming the file and line.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from effmass.analysis.errors import InputFormatError
from effmass.analysis.spectrum import Spectrum
from effmass.common.checks import non_negative, positive
from effmass.common.stress_path import LoadBranch

REQUIRED = ("f_hz", "M1_kg", "M2_kg")
OPTIONAL = ("M_std_kg",)
_META = re.compile(r"#\s*([A-Za-z_][A-Za-z0-9_]*)\s*:\s?(.*)$")
_NUMERIC_META = {"stress_pa": (True, "Pa"), "static_mass_kg": (False, "kg")}
DIRECTION_KEY = "direction"
DIRECTION_WORDS = {LoadBranch.LOAD: "up", LoadBranch.UNLOAD: "down"}
_BRANCH_OF_WORD = {**{word: branch for branch, word in DIRECTION_WORDS.items()},
                   **{branch.value: branch for branch in LoadBranch}}


def read_spectrum_text(path):
    """Read a spectrum text file (format in the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The file; kept as given in ``Spectrum.source``.

    Returns
    -------
    Spectrum

    Raises
    ------
    InputFormatError
        Unreadable file or any format violation (with file and line number).
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputFormatError(f"{path}: not UTF-8 text ({exc.reason}); save it as UTF-8 CSV") from None
    except OSError as exc:
        raise InputFormatError(f"{path}: cannot be read ({exc.strerror}); check the path") from None
    return parse_spectrum_text(text, source=str(path))


def parse_spectrum_text(text, source="<text>"):
    """Parse the text of a spectrum file (pure; see :func:`read_spectrum_text`).

    Parameters
    ----------
    text : str
        File contents.
    source : str
        Name used in error messages and as ``Spectrum.source``.

    Returns
    -------
    Spectrum
    """
    lines = text.splitlines()
    metadata = {}
    header_at = None
    for number, line in enumerate(lines, start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            match = _META.match(stripped)
            if match:
                key, value = match.group(1), match.group(2).strip()
                if key in metadata:
                    raise InputFormatError(f"{source}:{number}: metadata key {key!r} given twice; keep one")
                metadata[key] = value
            continue
        header_at = number
        break
    if header_at is None:
        raise InputFormatError(
            f"{source}: no header line; add a line naming the columns, e.g. f_hz,M1_kg,M2_kg"
        )
    columns = _parse_header(lines[header_at - 1], source, header_at)
    rows, first_line_of = [], {}
    for number in range(header_at + 1, len(lines) + 1):
        stripped = lines[number - 1].strip()
        if stripped and not stripped.startswith("#"):
            row = _parse_row(stripped, columns, source, number)
            f = row[columns.index("f_hz")]
            if f in first_line_of:
                raise InputFormatError(
                    f"{source}:{number}: f_hz = {f:g} Hz repeats line {first_line_of[f]}; "
                    "average repeated points or keep one"
                )
            first_line_of[f] = number
            rows.append(row)
    if not rows:
        raise InputFormatError(f"{source}:{header_at}: header but no data lines; add one line per frequency")
    data = {name: np.array([row[i] for row in rows]) for i, name in enumerate(columns)}
    fields = {key: _numeric_meta(metadata.pop(key), key, source) for key in _NUMERIC_META if key in metadata}
    if metadata.get(DIRECTION_KEY, "").strip():
        fields["branch"] = _branch_meta(metadata.pop(DIRECTION_KEY), source)
    metadata.pop(DIRECTION_KEY, None)
    return Spectrum(
        f_hz=data["f_hz"],
        mass=data["M1_kg"] + 1j * data["M2_kg"],
        mass_std=data.get("M_std_kg"),
        source=source,
        metadata=metadata,
        **fields,
    )


def _parse_header(line, source, number):
    names = [name.strip() for name in line.split(",")]
    known = REQUIRED + OPTIONAL
    for name in names:
        if name not in known:
            raise InputFormatError(
                f"{source}:{number}: unknown column {name!r} in the header; columns are "
                f"{', '.join(REQUIRED)} (required) and {', '.join(OPTIONAL)} (optional)"
            )
    if len(set(names)) != len(names):
        raise InputFormatError(f"{source}:{number}: a column is named twice in the header; name each once")
    missing = [name for name in REQUIRED if name not in names]
    if missing:
        raise InputFormatError(f"{source}:{number}: header lacks column(s) {', '.join(missing)}; add them")
    return names


def _parse_row(line, columns, source, number):
    fields = line.split(",")
    if len(fields) != len(columns):
        raise InputFormatError(
            f"{source}:{number}: {len(fields)} values but the header names {len(columns)} columns; "
            "give one value per column"
        )
    values = []
    for name, field in zip(columns, fields):
        try:
            value = float(field)
        except ValueError:
            raise InputFormatError(f"{source}:{number}: {name} = {field.strip()!r} is not a number") from None
        if name == "f_hz" and not (math.isfinite(value) and value > 0):
            raise InputFormatError(f"{source}:{number}: f_hz = {field.strip()} must be a finite frequency > 0 Hz")
        if name == "M_std_kg" and not (value > 0 or math.isnan(value)):
            raise InputFormatError(f"{source}:{number}: M_std_kg = {field.strip()} must be > 0 kg (or nan)")
        if name in ("M1_kg", "M2_kg") and math.isinf(value):
            raise InputFormatError(f"{source}:{number}: {name} is infinite; use nan for a missing point")
        values.append(value)
    return values


def _numeric_meta(value, key, source):
    allow_zero, unit = _NUMERIC_META[key]
    try:
        number = float(value)
    except ValueError:
        raise InputFormatError(f"{source}: metadata {key} = {value!r} is not a number (in {unit})") from None
    check = non_negative if allow_zero else positive
    return check(number, f"{source}: metadata {key}", InputFormatError, unit=unit)


def _branch_meta(value, source):
    branch = _BRANCH_OF_WORD.get(value.strip().lower())
    if branch is None:
        raise InputFormatError(
            f"{source}: metadata {DIRECTION_KEY} = {value!r}; write 'up' (load branch of the stress path) "
            "or 'down' (unload branch), or leave the line out if unknown"
        )
    return branch


def format_spectrum_text(spectrum):
    """The text of ``spectrum`` in the file format (pure; exact float round trip).

    Parameters
    ----------
    spectrum : Spectrum

    Returns
    -------
    str

    Raises
    ------
    InputFormatError
        A metadata key or value that the format cannot hold (newline, bad key).
    """
    out = ["# effmass spectrum: M = M1 + i M2 = F/a - M_c in kg, exp(-i omega t) phasors"]
    meta = dict(spectrum.metadata)
    if spectrum.branch is not None:
        meta[DIRECTION_KEY] = DIRECTION_WORDS[spectrum.branch]
    if spectrum.stress_pa is not None:
        meta["stress_pa"] = repr(spectrum.stress_pa)
    if spectrum.static_mass_kg is not None:
        meta["static_mass_kg"] = repr(spectrum.static_mass_kg)
    for key, value in meta.items():
        text = str(value)
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", str(key)) or "\n" in text or "\r" in text:
            raise InputFormatError(f"metadata {key!r}: {text!r} cannot be written as one '# key: value' line")
        out.append(f"# {key}: {text}")
    with_std = spectrum.mass_std is not None
    out.append(",".join(REQUIRED + (OPTIONAL if with_std else ())))
    std = spectrum.mass_std if with_std else [None] * spectrum.f_hz.size
    for f, m, s in zip(spectrum.f_hz, spectrum.mass, std):
        values = [f, m.real, m.imag] + ([s] if with_std else [])
        out.append(",".join(repr(float(v)) for v in values))
    return "\n".join(out) + "\n"


def write_spectrum_text(spectrum, path):
    """Write ``spectrum`` to ``path`` in the text format (see :func:`format_spectrum_text`)."""
    Path(path).write_text(format_spectrum_text(spectrum), encoding="utf-8")
