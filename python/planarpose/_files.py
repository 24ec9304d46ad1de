"""Reading user-named files safely: regular files only, never more than a size cap, any path.

Every reader of a user-named file (camera, board, dictionary, point CSV, image) goes through
:func:`read_regular_file`, so that a FIFO, a device such as ``/dev/zero``, a directory or a huge
file gives one clear error instead of a hang or an exhausted memory. The file is opened with
``O_NONBLOCK`` and checked with ``fstat`` on the open descriptor: opening a FIFO for reading
otherwise blocks until a writer appears, and checking before opening would race with a swap.

Paths may hold any bytes (POSIX file names need not be UTF-8; Python carries the undecodable
bytes as surrogate escapes): this module hands them to the OS through ``os.fsencode``, never to
a C library that expects UTF-8, and :func:`display_path` gives a printable form for messages and
records.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Union

from ._api import PlanarPoseError

PathLike = Union[str, bytes, "os.PathLike[str]", "os.PathLike[bytes]"]

#: Size caps (bytes) of the file kinds read whole. Calibration and board files are a few KiB;
#: point lists a few MiB at most; images are decoded by OpenCV, which has its own pixel cap.
CAMERA_FILE_LIMIT = 4 << 20
BOARD_FILE_LIMIT = 1 << 20
POINTS_FILE_LIMIT = 256 << 20
IMAGE_FILE_LIMIT = 1 << 30


class FileReadError(PlanarPoseError):
    """A user-named file that cannot be read: missing, not a regular file, too large, unreadable."""


def display_path(path: PathLike) -> str:
    """``path`` as printable text: undecodable bytes of a non-UTF-8 name become ``\\xNN``."""
    raw = os.fsencode(path)
    return raw.decode("utf-8", "backslashreplace")


def is_utf8_path(path: PathLike) -> bool:
    """True when the path's bytes are valid UTF-8 (what OpenCV's file functions expect)."""
    try:
        os.fsencode(path).decode("utf-8")
    except UnicodeDecodeError:
        return False
    return True


def read_regular_file(path: PathLike, what: str, limit: int) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes, or :class:`FileReadError` naming
    ``what`` (e.g. "camera file") and the reason."""
    shown = display_path(path)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(os.fsencode(path), flags)
    except FileNotFoundError:
        raise FileReadError(f"{what} not found: {shown}") from None
    except IsADirectoryError:
        raise FileReadError(f"{what} {shown} is a folder, not a file") from None
    except OSError as e:
        raise FileReadError(f"cannot open {what} {shown}: {e.strerror or e}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise FileReadError(f"{what} {shown} is a folder, not a file")
        if not stat.S_ISREG(st.st_mode):
            raise FileReadError(f"{what} {shown} is not a regular file (a pipe, socket or device)")
        if st.st_size > limit:
            raise FileReadError(f"{what} {shown} is {st.st_size} bytes, more than the {_size(limit)} accepted")
        chunks = []
        remaining = limit + 1  # one byte more than allowed detects a file that grew after fstat
        while remaining > 0:
            chunk = os.read(fd, min(remaining, 1 << 20))
            if not chunk:
                break
            chunks.append(chunk)
            remaining -= len(chunk)
        data = b"".join(chunks)
    except OSError as e:
        raise FileReadError(f"cannot read {what} {shown}: {e.strerror or e}") from None
    finally:
        os.close(fd)
    if len(data) > limit:
        raise FileReadError(f"{what} {shown} is more than the {_size(limit)} accepted")
    return data


def read_text_file(path: PathLike, what: str, limit: int) -> str:
    """:func:`read_regular_file` decoded as UTF-8 (a leading byte-order mark is dropped)."""
    data = read_regular_file(path, what, limit)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise FileReadError(
            f"{what} {display_path(path)} is not UTF-8 text (byte {e.start}: {data[e.start : e.start + 1]!r})"
        ) from None


def is_regular_file(path: PathLike) -> bool:
    """True for an existing regular file (following symlinks); never blocks, never raises."""
    try:
        return stat.S_ISREG(os.stat(os.fsencode(path)).st_mode)
    except (OSError, ValueError):
        return False


def as_path(path: PathLike) -> Path:
    """A Path for a str/bytes/PathLike (bytes names are decoded with surrogate escapes)."""
    return Path(os.fsdecode(path))


def _size(n: int) -> str:
    for unit, shift in (("GiB", 30), ("MiB", 20), ("KiB", 10)):
        if n >= 1 << shift:
            return f"{n / (1 << shift):g} {unit}"
    return f"{n} bytes"
