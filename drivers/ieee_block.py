"""Waveform transfer format of InfiniiVision-style digitizers (pure functions).

- IEEE 488.2 definite-length blocks: ``#`` + one digit N + N digits of byte count +
  payload (+ an optional ``\\n`` terminator).
- ``:WAVeform:PREamble?``: 10 comma-separated fields ``format, type, points, count,
  xincrement, xorigin, xreference, yincrement, yorigin, yreference``.
  Voltage of code c: ``(c - yreference) * yincrement + yorigin``;
  time of sample i: ``(i - xreference) * xincrement + xorigin``.
- Special codes. BYTE: ``0x00`` hole (no sample), ``0x01`` clipped low, ``0xFF``
  clipped high; valid samples are ``0x02..0xFE``. WORD (unsigned, 16 bit, left
  justified) uses the same values in the **top byte**: top byte ``0x00`` hole,
  ``0x01`` clipped low, ``0xFF`` clipped high; valid samples are ``0x0200..0xFEFF``.
  Emulators must quantize into :data:`VALID_CODES` and emit the special codes.

Nothing here does I/O; every error is a :class:`~drivers.errors.MalformedReply`
naming the digitizer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from effmass.drivers.errors import MalformedReply

INSTRUMENT = "digitizer"

FORMAT_BYTE = 0
FORMAT_WORD = 1
FORMAT_ASCII = 4
FORMAT_NAMES = {FORMAT_BYTE: "BYTE", FORMAT_WORD: "WORD", FORMAT_ASCII: "ASCii"}

HOLE = 0x00
CLIP_LOW = 0x01
CLIP_HIGH = 0xFF
#: Inclusive range of codes that are real samples, per format.
VALID_CODES = {FORMAT_BYTE: (0x02, 0xFE), FORMAT_WORD: (0x0200, 0xFEFF)}

_MAX_LENGTH_DIGITS = 9


def _malformed(message: str, reply: object = "") -> MalformedReply:
    return MalformedReply(INSTRUMENT, f"{message}. The digitizer transfer is corrupt: "
                          "check the :WAVeform settings and retry the acquisition.",
                          reply=str(reply)[:80])


def encode_block(payload: bytes) -> bytes:
    """Wrap ``payload`` in an IEEE 488.2 definite-length block header.

    Parameters
    ----------
    payload : bytes
        Raw data, at most 10**9 - 1 bytes.

    Returns
    -------
    bytes
        ``b"#" + N + <N-digit length> + payload`` (no terminator).
    """
    length = str(len(payload))
    if len(length) > _MAX_LENGTH_DIGITS:
        raise _malformed(f"a block of {len(payload)} bytes is too long to encode")
    return b"#" + str(len(length)).encode() + length.encode() + bytes(payload)


def parse_block(data: bytes) -> bytes:
    """Extract the payload of an IEEE 488.2 definite-length block.

    Parameters
    ----------
    data : bytes
        The block as received; a trailing ``\\n`` or ``\\r\\n`` is accepted.

    Returns
    -------
    bytes
        The payload.

    Raises
    ------
    MalformedReply
        Missing ``#``, a non-digit or zero length-of-length (indefinite blocks are not
        accepted), a payload shorter than announced, or extra bytes after it.
    """
    data = bytes(data)
    if not data.startswith(b"#"):
        raise _malformed(f"block does not start with '#': {data[:12]!r}", data[:12])
    if len(data) < 2 or not data[1:2].isdigit() or data[1:2] == b"0":
        raise _malformed(f"block header {data[:12]!r} has no length digit 1-9", data[:12])
    digits = int(data[1:2])
    length_text = data[2:2 + digits]
    if len(length_text) != digits or not length_text.isdigit():
        raise _malformed(f"block header {data[:2 + digits]!r} announces {digits} length "
                         "digits but they are missing or not digits", data[:12])
    start = 2 + digits
    end = start + int(length_text)
    if len(data) < end:
        raise _malformed(f"block announces {int(length_text)} bytes but only "
                         f"{len(data) - start} arrived", data[:12])
    if data[end:] not in (b"", b"\n", b"\r\n"):
        raise _malformed(f"{len(data) - end} unexpected bytes after the block", data[end:])
    return data[start:end]


@dataclass(frozen=True)
class Preamble:
    """Scaling of one channel's waveform record (reply of ``:WAVeform:PREamble?``).

    Attributes are the 10 fields in order: ``format`` (0 BYTE, 1 WORD, 4 ASCii),
    ``type`` (0 NORMal, 1 PEAK, 2 AVERage, 3 HRESolution), ``points``, ``count``,
    ``x_increment`` (s), ``x_origin`` (s), ``x_reference`` (samples), ``y_increment``
    (V per code), ``y_origin`` (V), ``y_reference`` (codes).
    """

    format: int
    type: int
    points: int
    count: int
    x_increment: float
    x_origin: float
    x_reference: float
    y_increment: float
    y_origin: float
    y_reference: float

    @classmethod
    def parse(cls, text: str) -> Preamble:
        """Parse the 10-field preamble reply.

        Raises
        ------
        MalformedReply
            Wrong field count, a non-numeric or non-finite field, a non-integral
            count field, an unknown format, or non-positive points/increments.
        """
        parts = text.strip().split(",")
        names = [f.name for f in fields(cls)]
        if len(parts) != len(names):
            raise _malformed(f"preamble {text.strip()!r} has {len(parts)} fields, "
                             f"expected {len(names)}", text)
        values: dict[str, float | int] = {}
        for name, part in zip(names, parts):
            shown = name.replace("_", "")  # the manual's spelling, e.g. yreference
            try:
                number = float(part)
            except ValueError:
                raise _malformed(f"preamble field {shown} is {part!r}, not a number",
                                 text) from None
            if not math.isfinite(number):
                raise _malformed(f"preamble field {shown} is {part!r}, not finite", text)
            if cls.__dataclass_fields__[name].type == "int":
                if number != int(number):
                    raise _malformed(f"preamble field {shown} is {part!r}, not an integer",
                                     text)
                number = int(number)
            values[name] = number
        preamble = cls(**values)
        if preamble.format not in FORMAT_NAMES:
            raise _malformed(f"preamble format {preamble.format} is none of "
                             f"{sorted(FORMAT_NAMES)}", text)
        if preamble.points <= 0 or preamble.x_increment <= 0 or preamble.y_increment <= 0:
            raise _malformed("preamble points, xincrement and yincrement must be positive, "
                             f"got {preamble.points}, {preamble.x_increment}, "
                             f"{preamble.y_increment}", text)
        return preamble

    def to_text(self) -> str:
        """The preamble as an instrument sends it (inverse of :meth:`parse`)."""
        return ",".join(f"{getattr(self, f.name):+d}" if f.type == "int"
                        else f"{getattr(self, f.name):+.10E}" for f in fields(self))

    @property
    def t0(self) -> float:
        """Time of sample 0 relative to the trigger, s."""
        return (0 - self.x_reference) * self.x_increment + self.x_origin


def codes_to_volts(codes: np.ndarray, preamble: Preamble) -> np.ndarray:
    """Convert raw codes to volts: ``(c - yreference) * yincrement + yorigin``.

    Parameters
    ----------
    codes : array_like of int
        Raw sample codes.
    preamble : Preamble
        Scaling of the channel the codes came from.

    Returns
    -------
    ndarray of float64
        Volts at the digitizer input, V.
    """
    codes = np.asarray(codes, dtype=np.float64)
    return (codes - preamble.y_reference) * preamble.y_increment + preamble.y_origin


def sample_times(n: int, preamble: Preamble) -> np.ndarray:
    """Times of samples ``0..n-1``: ``(i - xreference) * xincrement + xorigin``, s."""
    return (np.arange(n) - preamble.x_reference) * preamble.x_increment + preamble.x_origin


def special_codes(codes: np.ndarray, fmt: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Masks of holes, low clips and high clips in BYTE or WORD codes.

    Parameters
    ----------
    codes : ndarray of int
        Raw codes.
    fmt : int
        FORMAT_BYTE or FORMAT_WORD (WORD is classified by its top byte).

    Returns
    -------
    (hole, clipped_low, clipped_high) : tuple of bool ndarrays
    """
    if fmt not in VALID_CODES:
        raise _malformed(f"special codes are defined for BYTE and WORD, not format {fmt}")
    top = np.asarray(codes).astype(np.int64) >> (8 if fmt == FORMAT_WORD else 0)
    return top == HOLE, top == CLIP_LOW, top == CLIP_HIGH
