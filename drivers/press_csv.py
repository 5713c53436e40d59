"""Import force-displacement curves exported as CSV by frames without an ASCII protocol.

Instron Bluehill, MTS and Shimadzu exports differ in preamble lines and column names
but share the shape: a header row naming the columns, units either in the header
(``Force (N)``, ``Load [kN]``, ``Extension (mm)``) or on the row right below it
(``(mm),(N)``), then one numeric row per sample. The header is the first row with a
force column (a name containing *force* or *load*) and a displacement column
(*extension*, *displacement*, *position*, *travel*, *stroke*, *deflection*); other
columns are ignored. Delimiters ``,``, ``;`` or tab; with ``;`` a decimal comma is
accepted. Values are converted to SI (N, m), signs kept as exported.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from effmass.drivers.errors import CsvFormatError
from effmass.drivers.units import SPELLED, si_factor

FORCE_WORDS = ("force", "load")
DISPLACEMENT_WORDS = ("extension", "displacement", "position", "travel", "stroke",
                      "deflection")
_UNIT = re.compile(r"^(?P<name>.*?)\s*[(\[](?P<unit>[^)\]]*)[)\]]\s*$")
_HEADER_SEARCH_ROWS = 50
WHAT = "press CSV"


@dataclass(frozen=True)
class ExportedPressCurve:
    """A force-displacement record as another frame exported it (SI units, its own signs and origin).

    Attributes
    ----------
    displacement_m : ndarray
        Crosshead displacement, m.
    force_n : ndarray
        Force, N.
    source : str
        File (or label) it came from.
    columns : tuple of str
        Header cells used, displacement then force (with their units).
    """

    displacement_m: np.ndarray
    force_n: np.ndarray
    source: str
    columns: tuple[str, str]


def _split_unit(cell: str) -> tuple[str, str]:
    match = _UNIT.match(cell.strip())
    if match:
        return match.group("name").strip().lower(), match.group("unit").strip()
    return cell.strip().lower(), ""


def _find(names: list[str], words: tuple[str, ...]) -> int | None:
    for index, name in enumerate(names):
        if any(re.search(rf"\b{word}\b", name) for word in words):
            return index
    return None


def _fail(source: str, message: str) -> CsvFormatError:
    return CsvFormatError(WHAT, f"{source}: {message}")


def _unit_factor(source: str, header: str, unit: str, kind: str) -> float:
    if not unit:
        raise _fail(source, f"column {header!r} has no unit; write it in the header, "
                    f"e.g. '{header.strip()} ({'N' if kind == 'force' else 'mm'})'")
    factor = si_factor(unit, kind)
    if factor is None:
        raise _fail(source, f"column {header!r} has unit {unit!r}, which is not a {kind} "
                    f"unit; use one of {SPELLED[kind]}")
    return factor


def _number(source: str, line: int, header: str, cell: str, decimal_comma: bool) -> float:
    text = cell.strip().replace(",", ".") if decimal_comma else cell.strip()
    try:
        value = float(text)
    except ValueError:
        raise _fail(source, f"line {line}: {header!r} value {cell!r} is not a number; "
                    "remove or fix the row") from None
    if not math.isfinite(value):
        raise _fail(source, f"line {line}: {header!r} value {cell!r} is not finite; "
                    "remove or fix the row")
    return value


def _units_row(rows: Iterator[tuple[int, list[str]]], columns: tuple[int, int]):
    """Units from the row below the header (Bluehill style), if it is one."""
    first = next(rows, None)
    if first is None:
        return ["", ""], rows
    cells = first[1]
    units = [cells[i].strip().strip("()[]") if i < len(cells) else "" for i in columns]
    if si_factor(units[0], "length") and si_factor(units[1], "force"):
        return units, rows
    return ["", ""], itertools.chain([first], rows)


def parse_press_csv(text: str, source: str = "<press CSV>") -> ExportedPressCurve:
    """Parse a CSV export into a :class:`ExportedPressCurve` in SI units.

    Parameters
    ----------
    text : str
        Content of the export.
    source : str
        Name used in error messages.

    Returns
    -------
    ExportedPressCurve

    Raises
    ------
    CsvFormatError
        No header with force and displacement columns, a missing or unknown unit,
        a non-numeric or short row (with its line number), or fewer than two samples.
    """
    try:
        dialect = csv.Sniffer().sniff(text[:4096], delimiters=",;\t")
        delimiter = dialect.delimiter
    except csv.Error:
        delimiter = ","
    try:
        return _parse_rows(text, source, delimiter)
    except csv.Error as exc:  # e.g. a lone carriage return inside a field
        raise _fail(source, f"not a readable CSV ({exc}); export it again as plain CSV") from None


def _parse_rows(text: str, source: str, delimiter: str) -> ExportedPressCurve:
    reader = csv.reader(io.StringIO(text, newline=None), delimiter=delimiter)
    header = columns = None
    for row in reader:
        if reader.line_num > _HEADER_SEARCH_ROWS:
            break
        names = [_split_unit(cell)[0] for cell in row]
        d, f = _find(names, DISPLACEMENT_WORDS), _find(names, FORCE_WORDS)
        if d is not None and f is not None:
            header, columns = row, (d, f)
            break
    if header is None or columns is None:
        raise _fail(source, "no header row with a force column (Force/Load) and a "
                    "displacement column (Extension/Displacement/Position) in the first "
                    f"{_HEADER_SEARCH_ROWS} lines; export these columns with a header")
    units = [_split_unit(header[i])[1] for i in columns]
    rows = ((reader.line_num, row) for row in reader if any(cell.strip() for cell in row))
    if not any(units):
        units, rows = _units_row(rows, columns)
    factors = np.array([_unit_factor(source, header[i], unit, kind)
                        for i, unit, kind in zip(columns, units, ("length", "force"))])
    data: list[tuple[float, ...]] = []
    for line, row in rows:
        if len(row) <= max(columns):
            raise _fail(source, f"line {line}: {len(row)} fields, but the force and "
                        f"displacement columns need {max(columns) + 1}; fix or remove the row")
        data.append(tuple(_number(source, line, header[i], row[i], delimiter == ";")
                          for i in columns))
    if len(data) < 2:
        raise _fail(source, f"only {len(data)} data rows after the header; export the "
                    "whole test")
    values = np.array(data, dtype=np.float64) * factors
    return ExportedPressCurve(displacement_m=values[:, 0], force_n=values[:, 1], source=source,
                      columns=(header[columns[0]].strip(), header[columns[1]].strip()))


def load_press_csv(path: str | Path) -> ExportedPressCurve:
    """Read and parse a CSV export (see :func:`parse_press_csv`).

    Raises
    ------
    CsvFormatError
        Unreadable file or bad content.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise _fail(str(path), f"cannot read the file ({exc}); check the path and that it "
                    "is a text CSV export") from exc
    return parse_press_csv(text, source=str(path))
