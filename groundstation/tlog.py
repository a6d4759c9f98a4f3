"""Telemetry logs in the format MAVProxy writes: each record a big-endian uint64 of wall-clock microseconds
since the epoch, then one MAVLink frame as it was on the wire.

Like MAVProxy, the log holds what came in on every link and what the ground station sent. The ground
station's own marks (a phase starts, a log note) are STATUSTEXTs from its own system id written to the log
only, never sent, so any tlog reader shows them in order. pymavlink's mavlogdump.py reads these files;
without the project dialect it shows the QS_* messages as UNKNOWN_<id>, and `read` here decodes them.
"""

from __future__ import annotations

import re
import struct
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from groundstation.files import read_bytes
from mavdialect import mavlink as ml
from mavdialect.wire import GCS

_STAMP = struct.Struct(">Q")
_FRAME_START = re.compile(b"[\xfd\xfe]")  # MAVLink 2 and 1 frames begin with one of these
MAX_TLOG_BYTES = 256 << 20  # a tlog `plot` reads: a day of this vehicle's telemetry at the default rates
MARK_PREFIX = "gcs: "  # the ground station's own marks in the log


class TlogWriter:
    """Append frames to a tlog; thread-safe, because the shell's reader thread and its commands both log."""

    def __init__(self, path: Path) -> None:
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        self._f: IO[bytes] = path.open("wb")
        self._lock = threading.Lock()
        self._mav = ml.MAVLink(None, srcSystem=GCS.sysid, srcComponent=GCS.compid)
        self.records = 0

    def write(self, frame: bytes, wall_s: float | None = None) -> None:
        stamp = _STAMP.pack(round((time.time() if wall_s is None else wall_s) * 1e6))
        with self._lock:
            if not self._f.closed:
                self._f.write(stamp + frame)
                self.records += 1

    def message(self, m: Any) -> None:
        buf = m.get_msgbuf()
        if buf:
            self.write(bytes(buf))

    def mark(self, text: str) -> None:
        """A ground-station mark (e.g. `phase calm`): in the log, not on any link."""
        m = ml.MAVLink_statustext_message(ml.MAV_SEVERITY_INFO, (MARK_PREFIX + text).encode()[:50], 0, 0)
        with self._lock:
            frame = m.pack(self._mav)
        self.write(bytes(frame))

    def close(self) -> None:
        with self._lock:
            self._f.close()


def read(path: Path) -> Iterator[tuple[float, Any]]:
    """(wall time s, message) for every frame of a tlog that parses; a truncated tail is ignored. At most
    MAX_TLOG_BYTES (FileError past it, said with the size), and bytes that are no frame are skipped to the
    next frame start by a search, not byte by byte."""
    data = read_bytes(path, "a tlog", MAX_TLOG_BYTES)
    mav = ml.MAVLink(None)
    mav.robust_parsing = True
    i = 0
    n = len(data)
    while i + 8 <= n:
        (us,) = _STAMP.unpack_from(data, i)
        i += 8
        if i >= n:
            break
        magic = data[i]
        if magic == 0xFD and i + 10 <= n:
            size = 12 + data[i + 1] + (13 if data[i + 2] & 0x01 else 0)
        elif magic == 0xFE and i + 6 <= n:
            size = 8 + data[i + 1]
        else:  # not a frame start: resynchronise at the next byte that can start one, its stamp before it
            start = _FRAME_START.search(data, i + 1)  # one scan for either magic byte
            if start is None:
                break
            i = max(start.start() - 8, i - 7)
            continue
        frame = data[i:i + size]
        i += size
        try:
            msgs = mav.parse_buffer(frame) or []
        except ml.MAVError:
            continue
        for m in msgs:
            if m.get_type() != "BAD_DATA":
                yield us / 1e6, m
