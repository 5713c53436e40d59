"""Clear the "open for write" flags a killed SWMR writer leaves in an HDF5 superblock.

HDF5 refuses to reopen such a file for writing until the flags are cleared (the job of the
``h5clear -s`` tool, which is not always installed). The superblock's end-of-allocation may
also lag behind space the writer allocated after its last superblock update; like
``h5clear --increment`` it is raised to the file size so that new allocations cannot
overwrite flushed data. Only superblock versions 2 and 3 (``libver='latest'`` files, as the
writer creates) are handled.
"""

from __future__ import annotations

import os
import struct

from effmass.app.errors import StorageError

_SIGNATURE = b"\x89HDF\r\n\x1a\n"
# HDF5 looks for the superblock at 0 and then at every power of two from 512.
_SEARCH_OFFSETS = (0,) + tuple(512 << k for k in range(16))
_FLAGS_OFFSET = 11
_MASK = 0xFFFFFFFF


def _rot(x: int, k: int) -> int:
    return ((x << k) | (x >> (32 - k))) & _MASK


def _mix(a: int, b: int, c: int) -> tuple[int, int, int]:
    for shift_a, shift_b, shift_c in ((4, 6, 8), (16, 19, 4)):
        a = ((a - c) & _MASK) ^ _rot(c, shift_a)
        c = (c + b) & _MASK
        b = ((b - a) & _MASK) ^ _rot(a, shift_b)
        a = (a + c) & _MASK
        c = ((c - b) & _MASK) ^ _rot(b, shift_c)
        b = (b + a) & _MASK
    return a, b, c


def _final(a: int, b: int, c: int) -> int:
    c = ((c ^ b) - _rot(b, 14)) & _MASK
    a = ((a ^ c) - _rot(c, 11)) & _MASK
    b = ((b ^ a) - _rot(a, 25)) & _MASK
    c = ((c ^ b) - _rot(b, 16)) & _MASK
    a = ((a ^ c) - _rot(c, 4)) & _MASK
    b = ((b ^ a) - _rot(a, 14)) & _MASK
    c = ((c ^ b) - _rot(b, 24)) & _MASK
    return c


def lookup3(data: bytes, initval: int = 0) -> int:
    """Bob Jenkins' lookup3 ``hashlittle``, the checksum of HDF5 metadata.

    Parameters
    ----------
    data : bytes
        The checksummed bytes.
    initval : int
        Seed (HDF5 uses 0).

    Returns
    -------
    int
        The 32-bit hash.
    """
    length = len(data)
    a = b = c = (0xDEADBEEF + length + initval) & _MASK
    pos = 0
    while length - pos > 12:
        x, y, z = struct.unpack_from("<3I", data, pos)
        a, b, c = _mix((a + x) & _MASK, (b + y) & _MASK, (c + z) & _MASK)
        pos += 12
    tail = data[pos:]
    if not tail:
        return c
    x, y, z = struct.unpack("<3I", tail.ljust(12, b"\0"))
    return _final((a + x) & _MASK, (b + y) & _MASK, (c + z) & _MASK)


def _superblock(handle, path) -> tuple[int, bytearray]:
    for offset in _SEARCH_OFFSETS:
        handle.seek(offset)
        head = handle.read(len(_SIGNATURE) + 4)
        if len(head) < len(_SIGNATURE) + 4:
            break
        if head[: len(_SIGNATURE)] != _SIGNATURE:
            continue
        version, offset_size = head[8], head[9]
        if version not in (2, 3) or offset_size not in (4, 8):
            raise StorageError(
                f"{path}: HDF5 superblock version {version} cannot be repaired here; "
                "run `h5clear -s` on the file"
            )
        size = 12 + 4 * offset_size + 4
        handle.seek(offset)
        return offset, bytearray(handle.read(size))
    raise StorageError(f"{path} is not an HDF5 file (no superblock found); "
                       "check the path or restore the file from a copy")


def write_flags_set(path) -> bool:
    """Whether the superblock of ``path`` still says a writer has the file open."""
    with open(path, "rb") as handle:
        _, block = _superblock(handle, path)
    return block[_FLAGS_OFFSET] != 0


def clear_write_flags(path) -> bool:
    """Clear the superblock's write flags of ``path`` (like ``h5clear -s``).

    Call it only when no process is writing the file (the run writer checks its lock).

    Returns
    -------
    bool
        True if flags were set and have been cleared, False if there was nothing to do.

    Raises
    ------
    StorageError
        If the file is not an HDF5 file, its superblock is damaged or of an old version.
    """
    with open(path, "r+b") as handle:
        offset, block = _superblock(handle, path)
        stored = struct.unpack_from("<I", block, len(block) - 4)[0]
        if lookup3(bytes(block[:-4])) != stored:
            raise StorageError(f"{path}: the HDF5 superblock checksum does not match, the file "
                               "is damaged; restore it from a copy")
        if block[_FLAGS_OFFSET] == 0:
            return False
        block[_FLAGS_OFFSET] = 0
        eoa_at = 12 + 2 * block[9]
        eoa_format = {4: "<I", 8: "<Q"}[block[9]]
        eoa = struct.unpack_from(eoa_format, block, eoa_at)[0]
        size = os.fstat(handle.fileno()).st_size - offset
        struct.pack_into(eoa_format, block, eoa_at, max(eoa, size))
        struct.pack_into("<I", block, len(block) - 4, lookup3(bytes(block[:-4])))
        handle.seek(offset)
        handle.write(block)
        handle.flush()
        os.fsync(handle.fileno())
    return True
