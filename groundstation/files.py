"""The text files a person hands the ground station (plans, parameter files, scripts), read so that no file
takes it down: at most a limit of bytes (a bigger file is refused by its size before it is read; a device
or a pipe is read no further than the limit, and given up on if it has not ended in PIPE_WAIT_S), and UTF-8
with the line of the first byte that is not said. The shell holds its lock while a command reads, so the
read must end soon, whatever the file.
"""

from __future__ import annotations

import os
import select
import stat
import time
from pathlib import Path

# A plan of the most items a plan may have, as QGroundControl writes it, is about a third of this; the
# worst JSON of this size parses in well under a second, during which the links are not read.
MAX_BYTES = 1 << 20
PIPE_WAIT_S = 2.0  # a pipe or a device not at its end after this long is given up on
_CHUNK = 1 << 16
_BOM = "\ufeff"


class FileError(ValueError):
    """A file not read, or not text: which, and why."""


def size_text(n: int) -> str:
    return f"{n} bytes" if n < 1 << 20 else f"{n} bytes ({n / (1 << 20):.1f} MiB)"


def read_text(path: Path, what: str, limit: int = MAX_BYTES) -> str:
    """The file's text (a leading byte-order mark dropped). `what` names the file in a refusal: "a plan"."""
    data = read_bytes(path, what, limit)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        col = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        raise FileError(f"{path} is not a text file: line {line}, byte {col} (0x{data[e.start]:02x}) "
                        f"is not UTF-8") from None
    return text.removeprefix(_BOM)


def read_bytes(path: Path, what: str, limit: int = MAX_BYTES) -> bytes:
    """At most `limit` bytes of a file, or FileError. Opened without blocking, so a pipe with no writer
    does not hang the open; a regular file is refused by its size before a byte of it is read."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise FileError(f"cannot read {path}: {e.strerror}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise FileError(f"cannot read {path}: it is a directory")
        if stat.S_ISREG(st.st_mode) and st.st_size > limit:
            raise FileError(f"{path}: {size_text(st.st_size)}, more than {what} may have "
                              f"({size_text(limit)}); not read")
        return _read_some(fd, path, what, limit)
    finally:
        os.close(fd)


def _read_some(fd: int, path: Path, what: str, limit: int) -> bytes:
    chunks: list[bytes] = []
    n = 0
    deadline = time.monotonic() + PIPE_WAIT_S
    while n <= limit:
        try:
            b = os.read(fd, min(_CHUNK, limit + 1 - n))
        except BlockingIOError:  # a pipe or a device with nothing to read yet
            left = deadline - time.monotonic()
            if left <= 0:
                raise FileError(f"{path}: not at its end after {PIPE_WAIT_S:g} s; not read") from None
            select.select([fd], [], [], left)
            continue
        except OSError as e:
            raise FileError(f"cannot read {path}: {e.strerror}") from None
        if not b:
            break
        chunks.append(b)
        n += len(b)
    if n > limit:  # a device or a pipe (or a file that grew while it was read)
        raise FileError(f"{path}: more than {what} may have ({size_text(limit)}); read no further")
    return b"".join(chunks)
