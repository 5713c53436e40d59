"""The SCPI layer shared by the instrument emulators: parsing, error queue, dispatch.

`ScpiDevice` is the instrument side of SCPI (IEEE 488.2 / SCPI-1999 subset); it turns one
request line into one reply and knows nothing of sockets (`simulators.line_server` carries
the lines):

- a line holds commands separated by ``;``; a header without a leading ``:`` is first tried
  relative to the previous command's path (``SOUR:FREQ 1;VOLT 2`` is ``SOUR:VOLT``), then
  from the root, which is more lenient than the standard but never ambiguous here;
- keywords match case-insensitively in their short form (the upper-case letters of the
  spec: ``FREQuency`` -> ``FREQ``) or long form, nothing in between, as real instruments do;
  ``[...]`` marks optional nodes and ``#`` a numeric suffix (``CHANnel#``, default 1);
- numbers are SCPI decimal numerics (``1e3``, ``+.5``) or ``MINimum`` / ``MAXimum`` /
  ``DEFault`` where the command has them; unit suffixes (``1 KHZ``) are not supported;
- every failure goes to a 20-entry error queue read by ``SYSTem:ERRor?`` (``+0,"No error"``
  when empty; an overflow replaces the last entry by ``-350,"Queue overflow"``);
- replies of the queries in one line are joined by ``;`` and end with one terminator;
  binary (IEEE 488.2 block) replies are written raw, the terminator after the block.
"""

from __future__ import annotations

import logging
import math
import re
import threading
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from effmass.simulators.clock import SimClock
from effmass.simulators.errors import SimulatorError
from effmass.simulators.line_server import block_length
from effmass.simulators.timing import DeviceTiming

log = logging.getLogger(__name__)

#: Standard SCPI error texts (SCPI-1999 vol. 2, chapter 21).
ERROR_TEXT = {
    0: "No error",
    -100: "Command error",
    -102: "Syntax error",
    -104: "Data type error",
    -108: "Parameter not allowed",
    -109: "Missing parameter",
    -113: "Undefined header",
    -114: "Header suffix out of range",
    -221: "Settings conflict",
    -222: "Data out of range",
    -223: "Too much data",
    -224: "Illegal parameter value",
    -230: "Data corrupt or stale",
    -300: "Device-specific error",
    -350: "Queue overflow",
    -410: "Query INTERRUPTED",
}


class ScpiError(Exception):
    """A command failed; the device puts ``code`` and the message into its error queue."""

    def __init__(self, code: int, detail: str = "") -> None:
        self.code = code
        base = ERROR_TEXT.get(code, "Error")
        self.text = f"{base}; {detail}" if detail else base
        super().__init__(f"{code},{self.text}")


class ErrorQueue:
    """The SCPI error queue: first in, first out, bounded like a real instrument's."""

    capacity = 20

    def __init__(self) -> None:
        self._entries: deque[tuple[int, str]] = deque()

    def push(self, code: int, text: str) -> None:
        if len(self._entries) >= self.capacity:
            self._entries[-1] = (-350, ERROR_TEXT[-350])
            return
        self._entries.append((code, text))

    def pop(self) -> str:
        """Return the oldest entry as ``<code>,"<text>"`` (``+0,"No error"`` when empty)."""
        code, text = self._entries.popleft() if self._entries else (0, ERROR_TEXT[0])
        return f'{code:+d},"{text}"'

    def clear(self) -> None:
        self._entries.clear()

    def __len__(self) -> int:
        return len(self._entries)


# ---------------------------------------------------------------- keywords and headers

_PATTERN_TOKEN = re.compile(r"\[|\]|:|\?|\*?[A-Za-z]+[0-9]*#?")


def keyword_regex(keyword: str) -> str:
    """Regex for one SCPI keyword given in spec case (``FREQuency``, ``CHANnel#``, ``*IDN``).

    The short form is the leading upper-case part; ``#`` adds an optional numeric suffix
    captured as a group.
    """
    suffix = keyword.endswith("#")
    word = keyword.rstrip("#")
    short = re.match(r"\*?[A-Z0-9]*", word).group()
    forms = {short.upper(), word.upper()}
    body = "|".join(re.escape(f) for f in sorted(forms, key=len, reverse=True))
    return f"(?:{body})" + (r"(\d*)" if suffix else "")


def header_regex(pattern: str) -> re.Pattern[str]:
    """Compile a header pattern such as ``[SOURce#:]FREQuency?`` into a full-match regex."""
    parts, pos = [], 0
    for token in _PATTERN_TOKEN.finditer(pattern):
        if token.start() != pos:
            raise SimulatorError(f"bad SCPI header pattern {pattern!r} at {pos}: fix the emulator")
        pos = token.end()
        text = token.group()
        parts.append({"[": "(?:", "]": ")?", ":": ":", "?": r"\?"}.get(text)
                     or keyword_regex(text))
    if pos != len(pattern):
        raise SimulatorError(f"bad SCPI header pattern {pattern!r} at {pos}: fix the emulator")
    return re.compile("^:?" + "".join(parts) + "$", re.IGNORECASE)


def split_commands(line: str) -> list[str]:
    """Split a program line at ``;`` outside double-quoted strings."""
    return [part.strip() for part in re.findall(r'(?:"[^"]*"|[^;"])+', line) if part.strip()]


def split_arguments(text: str) -> tuple[str, ...]:
    """Split a parameter list at ``,`` outside double-quoted strings."""
    text = text.strip()
    if not text:
        return ()
    if '"' not in text:   # the quote-aware split is quadratic: an arb's list has 1e5 values
        return tuple(p.strip() for p in text.split(","))
    return tuple(p.strip() for p in re.split(r',(?=(?:[^"]*"[^"]*")*[^"]*$)', text))


BLOCK_MARK = "\x1a"
"""Stands, with its index, for a definite-length block's place in a parsed line (a control
character no program text holds)."""


def lift_blocks(line: bytes) -> tuple[bytes, tuple[bytes, ...]]:
    """``line`` with each IEEE 488.2 definite-length block (``#<N><length><payload>``)
    replaced by `BLOCK_MARK` and its index, and the payloads: a binary payload may hold any
    byte, also ``;``, ``,`` and ``"``, which must not split the line."""
    parts, blocks, pos = [], [], 0
    while (mark := line.find(b"#", pos)) >= 0:
        total = block_length(line, mark)
        if total is None or total == 1:     # text, or cut short (then refused as text)
            parts.append(line[pos:mark + 1])
            pos = mark + 1
            continue
        parts += [line[pos:mark], f"{BLOCK_MARK}{len(blocks)}".encode()]
        blocks.append(line[mark + 2 + line[mark + 1] - 0x30:mark + total])
        pos = mark + total
    parts.append(line[pos:])
    return b"".join(parts), tuple(blocks)


# ---------------------------------------------------------------- parameter parsing

_DECIMAL = re.compile(r"^[+-]?(?:\d+\.?\d*|\.\d+)(?:E[+-]?\d+)?$", re.IGNORECASE)
_SPECIAL = {"MIN": "min", "MINIMUM": "min", "MAX": "max", "MAXIMUM": "max",
            "DEF": "default", "DEFAULT": "default"}


def parse_number(text: str, *, minimum: float | None = None, maximum: float | None = None,
                 default: float | None = None) -> float:
    """Parse a SCPI decimal numeric; ``MIN``/``MAX``/``DEF`` give the values passed in.

    Parameters
    ----------
    text : str
        The parameter as received.
    minimum, maximum, default : float, optional
        What ``MINimum``, ``MAXimum`` and ``DEFault`` stand for; None where not allowed.

    Returns
    -------
    float
        The value (not range-checked; see `ScpiDevice.clamp`).
    """
    word = text.strip().upper()
    special = _SPECIAL.get(word)
    if special is not None:
        value = {"min": minimum, "max": maximum, "default": default}[special]
        if value is None:
            raise ScpiError(-224, f"{text.strip()} is not allowed here")
        return float(value)
    if not _DECIMAL.match(word):
        raise ScpiError(-104, f"expected a number, got {text.strip()!r}")
    value = float(word)
    if not math.isfinite(value):
        raise ScpiError(-222, f"{text.strip()} is not a finite number")
    return value


def parse_bool(text: str) -> bool:
    """Parse a SCPI boolean: ``ON``/``OFF``/``1``/``0``."""
    word = text.strip().upper()
    if word in ("ON", "1"):
        return True
    if word in ("OFF", "0"):
        return False
    raise ScpiError(-224, f"expected ON, OFF, 1 or 0, got {text.strip()!r}")


def parse_choice(text: str, choices: Sequence[str]) -> str:
    """Match a character parameter against spec-case ``choices``; return the short form.

    ``parse_choice("sinusoid", ["SINusoid", "SQUare"])`` returns ``"SIN"``.
    """
    for choice in choices:
        if re.fullmatch(keyword_regex(choice), text.strip(), re.IGNORECASE):
            return re.match(r"[A-Z0-9]*", choice).group()
    raise ScpiError(-224, f"{text.strip()!r} is not one of {', '.join(choices)}")


def format_nr3(value: float) -> str:
    """Format a number the way Keysight instruments reply (``+1.00000000000000E+03``)."""
    return f"{value:+.14E}"


def ieee_block(payload: bytes) -> bytes:
    """IEEE 488.2 definite-length block ``#<N><length><payload>``.

    Written here rather than imported from the drivers so that a framing mistake on one
    side cannot hide the same mistake on the other.
    """
    length = str(len(payload)).encode()
    return b"#" + str(len(length)).encode() + length + payload


# ---------------------------------------------------------------- the device

@dataclass(frozen=True)
class Call:
    """One parsed command: its header text, arguments and numeric suffixes (default 1)."""

    header: str
    args: tuple[str, ...]
    suffixes: tuple[int, ...]
    blocks: tuple[bytes, ...] = ()

    def block(self, index: int = 0) -> bytes | None:
        """The payload of the definite-length block that is the ``index``-th argument, or
        None if that argument is text."""
        text = self.arg(index)
        if not text.startswith(BLOCK_MARK):
            return None
        return self.blocks[int(text[len(BLOCK_MARK):])]

    def arg(self, index: int = 0) -> str:
        """The ``index``-th argument; a missing one is error -109."""
        if index >= len(self.args) or not self.args[index]:
            raise ScpiError(-109, f"{self.header} needs parameter {index + 1}")
        return self.args[index]

    def suffix(self, index: int = 0, maximum: int = 1) -> int:
        """The ``index``-th numeric suffix, checked against 1..``maximum`` (error -114)."""
        value = self.suffixes[index]
        if not 1 <= value <= maximum:
            raise ScpiError(-114, f"{self.header}: suffix {value} is not in 1..{maximum}")
        return value


@dataclass(frozen=True)
class Command:
    """A header pattern, the handler it calls and how many arguments it accepts."""

    pattern: str
    handler: Callable[[Call], str | bytes | None]
    max_args: int = 0


class ScpiDevice:
    """Base of the SCPI emulators: parsing, dispatch, error queue and common commands.

    Subclasses set `idn`, implement `commands()` (their own headers) and `reset()`
    (the ``*RST`` state). Commands from all connections are serialised by one lock, as
    an instrument executes one command at a time.

    Parameters
    ----------
    timing : DeviceTiming, optional
        How long commands and replies take (`simulators.timing`); none by default.
    """

    idn = "effmass,scpi-device,0,0"

    def __init__(self, timing: DeviceTiming | None = None) -> None:
        self.timing = timing or DeviceTiming("ideal", SimClock(fast=True))
        self.errors = ErrorQueue()
        self.lock = threading.RLock()
        common = [
            Command("*IDN?", lambda c: self.idn),
            Command("*RST", lambda c: self.reset()),
            Command("*CLS", lambda c: self.errors.clear()),
            Command("*OPC?", lambda c: "1"),
            Command("*OPC", lambda c: None),
            Command("*WAI", lambda c: None),
            Command("*ESR?", lambda c: "+0"),
            Command("*TST?", lambda c: "+0"),
            Command("SYSTem:ERRor[:NEXT]?", self._error_query, 1),
            Command("SYSTem:ERRor:COUNt?", lambda c: f"{len(self.errors):+d}"),
        ]
        self._table = [(header_regex(c.pattern), c) for c in common + list(self.commands())]
        self.reset()

    def commands(self) -> Sequence[Command]:
        """The device's own commands."""
        return ()

    def _error_query(self, call: Call) -> str:
        """``SYSTem:ERRor? [NUMBer|STRing]``: ``<code>,"<text>"`` (STRing, the default) or
        the code alone (NUMBer), as InfiniiVision scopes answer."""
        form = parse_choice(call.args[0], ["NUMBer", "STRing"]) if call.args else "STR"
        entry = self.errors.pop()
        return entry.partition(",")[0] if form == "NUMB" else entry

    def reset(self) -> None:
        """Put the device in its ``*RST`` state."""

    def clamp(self, value: float, low: float, high: float, what: str) -> float:
        """Clip ``value`` into [low, high]; a clipped value queues -222 like a 33500B does."""
        if value < low:
            self.errors.push(-222, f"Data out of range; {what} clipped to lower limit {low:g}")
            return low
        if value > high:
            self.errors.push(-222, f"Data out of range; {what} clipped to upper limit {high:g}")
            return high
        return value

    def session(self) -> ScpiSession:
        """A per-connection request handler for `LineServer`."""
        return ScpiSession(self)

    def execute(self, line: bytes) -> bytes | None:
        """Run one program line; return the reply (with terminator) or None if no query.

        Each command costs the profile's processing time; a reply leaves after the round
        trip and its bytes at the transfer rate (`DeviceTiming.reply`).
        """
        self.timing.receive(len(line))
        line, blocks = lift_blocks(line)
        text = line.decode("ascii", errors="replace")
        replies: list[bytes] = []
        path = ""
        with self.lock:
            for unit in split_commands(text):
                header, _, rest = unit.replace("\t", " ").partition(" ")
                self.timing.begin_command()
                call_reply, path = self._dispatch(header, split_arguments(rest), path, blocks)
                if call_reply is not None:
                    replies.append(call_reply.encode() if isinstance(call_reply, str)
                                   else call_reply)
            if not replies:
                return None
            reply = b";".join(replies) + b"\n"
            self.timing.reply(len(reply))
        return reply

    def interrupt_query(self) -> bool:
        """A new command arrived before the last reply was read: True if that reply is
        dropped (-410 queued), as the profile's instrument does; False to send it anyway."""
        if not self.timing.profile.interrupt_queries:
            return False
        with self.lock:
            self.errors.push(-410, ERROR_TEXT[-410])
        return True

    def _dispatch(self, header: str, args: tuple[str, ...], path: str,
                  blocks: tuple[bytes, ...] = ()) -> tuple[str | bytes | None, str]:
        candidates = [header]
        if path and not header.startswith((":", "*")):
            candidates.insert(0, f"{path}:{header}")
        for candidate in candidates:
            for regex, command in self._table:
                match = regex.match(candidate)
                if match is None:
                    continue
                new_path = path if candidate.startswith("*") else \
                    candidate.lstrip(":").rpartition(":")[0]
                suffixes = tuple(int(g) if g else 1 for g in match.groups())
                return self._run(command, Call(candidate, args, suffixes, blocks)), new_path
        self.errors.push(-113, f"Undefined header; {header}")
        return None, path

    def _run(self, command: Command, call: Call) -> str | bytes | None:
        if len(call.args) > command.max_args:
            self.errors.push(-108, f"Parameter not allowed; {call.header} takes "
                                   f"at most {command.max_args}")
            return None
        try:
            return command.handler(call)
        except ScpiError as exc:
            self.errors.push(exc.code, exc.text)
        except Exception as exc:  # an emulator bug must not kill the connection
            log.exception("emulator failed on %s", call.header)
            self.errors.push(-300, f"Device-specific error; {type(exc).__name__}: {exc}")
        return None


class ScpiSession:
    """One client connection to a `ScpiDevice`: its first reply waits for the profile's
    connect time; `interrupted` is the line server's hook for a query whose reply was not
    read before the next command arrived."""

    def __init__(self, device: ScpiDevice) -> None:
        self.device = device
        self._connecting = True

    def __call__(self, line: bytes) -> bytes | None:
        if self._connecting:
            self._connecting = False
            timing = self.device.timing
            timing.wait(timing.connect_delay())
        return self.device.execute(line)

    def interrupted(self) -> bool:
        return self.device.interrupt_query()
