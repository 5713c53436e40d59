"""What a test leaves behind: threads still running, sockets still open, child processes.

`snapshot()` records the live threads, the open socket descriptors and the child processes;
`leaks_since(before)` names what is new since then. Sockets are read from ``/proc/self/fd`` and
children from ``/proc/self/task/*/children`` (Linux); where those do not exist only threads are
checked. A socket is described by its ``/proc/net`` entry (protocol, addresses, TCP state) so
that a failure says which server or client it was; a child by its command line (a child that
has exited but was never waited for is still one).
"""

from __future__ import annotations

import os
import sys
import threading
import traceback
from dataclasses import dataclass
from pathlib import Path

_FD_DIR = Path("/proc/self/fd")
_TASK_DIR = Path("/proc/self/task")
_REPOSITORY = str(Path(__file__).resolve().parents[1])

_TCP_STATES = {"01": "ESTABLISHED", "02": "SYN_SENT", "03": "SYN_RECV", "04": "FIN_WAIT1",
               "05": "FIN_WAIT2", "06": "TIME_WAIT", "07": "CLOSE", "08": "CLOSE_WAIT",
               "09": "LAST_ACK", "0A": "LISTEN", "0B": "CLOSING"}


@dataclass(frozen=True)
class Snapshot:
    threads: frozenset[threading.Thread]
    sockets: frozenset[tuple[int, str]]     # (fd, "socket:[inode]")
    children: frozenset[int]                # pids


def snapshot() -> Snapshot:
    return Snapshot(frozenset(t for t in threading.enumerate() if t.is_alive()), _open_sockets(),
                    _children())


def leaks_since(before: Snapshot) -> list[str]:
    """One line per thread started and socket opened since ``before`` and still there."""
    now = snapshot()
    threads = sorted(now.threads - before.threads, key=lambda t: t.name)
    sockets = sorted(now.sockets - before.sockets)
    children = sorted(now.children - before.children)
    if not threads and not sockets and not children:
        return []
    frames = sys._current_frames()
    described = _describe_sockets() if sockets else {}
    lines = [f"thread {t.name!r} ({'daemon' if t.daemon else 'non-daemon'}{_target(t)}) at "
             f"{_where(frames.get(t.ident))}" for t in threads]
    lines += [f"socket fd {fd} {inode} {described.get(inode, '(not in /proc/net)')}"
              for fd, inode in sockets]
    lines += [f"child process {pid} {_command(pid)}" for pid in children]
    return lines


def _open_sockets() -> frozenset[tuple[int, str]]:
    if not _FD_DIR.is_dir():
        return frozenset()
    found = set()
    for name in os.listdir(_FD_DIR):
        try:
            target = os.readlink(_FD_DIR / name)
        except OSError:                      # closed between listing and reading (the listing's own fd)
            continue
        if target.startswith("socket:"):
            found.add((int(name), target))
    return frozenset(found)


def _target(thread: threading.Thread) -> str:
    target = getattr(thread, "_target", None)      # the callable given to Thread(target=...)
    return f", target {getattr(target, '__qualname__', repr(target))}" if target is not None else ""


def _children() -> frozenset[int]:
    pids = set()
    for listing in _TASK_DIR.glob("*/children") if _TASK_DIR.is_dir() else ():
        try:
            pids.update(int(pid) for pid in listing.read_text().split())
        except OSError:                      # the task ended meanwhile
            continue
    return frozenset(pids)


def _command(pid: int) -> str:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        raw = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return "(gone)"
    if stat.rpartition(")")[2].split()[0] == "Z":
        return "(exited, never waited for)"
    return repr(raw.replace(b"\0", b" ").decode(errors="replace").strip())   # empty while it execs


def _where(frame) -> str:
    """The innermost frame of a thread's stack in this repository's code, else the last."""
    if frame is None:
        return "(no frame)"
    stack = traceback.extract_stack(frame)
    ours = [f for f in stack if f.filename.startswith(_REPOSITORY)]
    f = (ours or stack)[-1]
    return f"{f.filename}:{f.lineno} in {f.name}"


def _describe_sockets() -> dict[str, str]:
    """'socket:[inode]' -> 'tcp 127.0.0.1:40123 -> 127.0.0.1:5025 ESTABLISHED' (Linux)."""
    described = {}
    for proto in ("tcp", "tcp6", "udp", "udp6"):
        try:
            rows = Path(f"/proc/self/net/{proto}").read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            fields = row.split()
            local, remote, state, inode = fields[1], fields[2], fields[3], fields[9]
            text = f"{proto} {_address(local)} -> {_address(remote)}"
            if proto.startswith("tcp"):
                text += f" {_TCP_STATES.get(state, state)}"
            described[f"socket:[{inode}]"] = text
    try:
        rows = Path("/proc/self/net/unix").read_text().splitlines()[1:]
    except OSError:
        rows = []
    for row in rows:
        fields = row.split()
        if len(fields) >= 7:
            path = fields[7] if len(fields) > 7 else "(unnamed)"
            described[f"socket:[{fields[6]}]"] = f"unix {path}"
    return described


def _address(text: str) -> str:
    host, port = text.split(":")
    raw = bytes.fromhex(host)
    if len(raw) == 4:
        ip = ".".join(str(b) for b in reversed(raw))
    else:                                    # IPv6: four little-endian 32-bit words
        words = [raw[i:i + 4][::-1] for i in range(0, 16, 4)]
        ip = ":".join(b"".join(words)[i:i + 2].hex() for i in range(0, 16, 2))
    return f"{ip}:{int(port, 16)}"
