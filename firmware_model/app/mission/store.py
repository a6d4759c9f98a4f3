"""The EEPROM region that keeps the mission, fence and rally lists (docs/missions.md has its layout)."""

from __future__ import annotations

import logging
import struct
from collections.abc import Iterable

from firmware_model.app.mission.items import Dropped, Limits, usable
from firmware_model.chip.eeprom import Eeprom, crc16_ccitt_false
from mavdialect.mission_items import TYPES, Item

log = logging.getLogger(__name__)

MAGIC = b"QSMS"
VERSION = 1
HEADER = struct.Struct(">4sHH")  # magic, version, CRC-16 of both
ENTRY = struct.Struct(">HH")  # a list's count and the CRC-16 of its records
RECORD = struct.Struct(">HBBffffiif")  # command, frame, autocontinue, param1-4, x, y, z: big-endian


class NoSpaceError(ValueError):
    """The three lists would not fit the region together."""


class MissionStore:
    """The mission, fence and rally lists in an EEPROM region: a header, a count and a CRC per list, then
    the lists' 32-byte records one after the other. A change rewrites the region in one EEPROM write (the
    file image is replaced whole, so a crash leaves the old lists or the new ones). A list whose CRC fails
    is dropped; with `limits`, each item of the others is checked as an upload checks it and those that
    fail are dropped (`items.usable`: a file the user edits must not stop the boot); a region that holds
    something else is reformatted. What is dropped is logged and said (`problems`, `dropped`); the
    EEPROM keeps it until the next change rewrites the region."""

    def __init__(self, eeprom: Eeprom, base: int, length: int, limits: Limits | None = None) -> None:
        self.eeprom, self.base, self.length = eeprom, base, length
        self.capacity = (length - HEADER.size - len(TYPES) * ENTRY.size) // RECORD.size
        self.problems: list[str] = []
        self.dropped: list[Dropped] = []  # the items that failed their checks, as `problems` says them
        self.lists: dict[int, list[Item]] = {t: [] for t in TYPES}
        raw = eeprom.read(base, length)
        head = raw[:HEADER.size]
        if head == _header():
            self._load(raw, limits)
        elif head != bytes([0xFF]) * HEADER.size:
            self._problem("EEPROM held no mission store: reformatted, no mission, fence or rally")
            self._write()
        else:
            self._write()  # a fresh EEPROM: formatted

    def _problem(self, text: str) -> None:
        log.warning("%s", text)
        self.problems.append(text)

    def _load(self, raw: bytes, limits: Limits | None) -> None:
        off = HEADER.size + len(TYPES) * ENTRY.size
        for k, t in enumerate(TYPES):
            count, crc = ENTRY.unpack_from(raw, HEADER.size + k * ENTRY.size)
            body = raw[off:off + count * RECORD.size]
            if count > self.capacity or len(body) != count * RECORD.size or crc16_ccitt_false(body) != crc:
                self._problem(f"EEPROM {TYPES[t]} list fails its check: dropped")
                if count <= self.capacity:
                    off += count * RECORD.size  # the lists after it are where its count says
                continue
            items = []
            for i in range(count):
                cmd, frame, auto, p1, p2, p3, p4, x, y, z = RECORD.unpack_from(body, i * RECORD.size)
                items.append(Item(frame, cmd, auto, p1, p2, p3, p4, x, y, z))
            if limits is not None:
                items, dropped = usable(t, items, limits)
                for d in dropped:
                    self._problem(d.said())
                if dropped:
                    self._problem(f"EEPROM {TYPES[t]} list: {len(items)} of its {count} items kept, in their "
                                  f"order, numbered from 0")
                self.dropped += dropped
            self.lists[t] = items
            off += count * RECORD.size

    def used(self, besides: int | None = None) -> int:
        return sum(len(v) for t, v in self.lists.items() if t != besides)

    def replace(self, mtype: int, items: Iterable[Item]) -> None:
        new = list(items)
        if len(new) + self.used(besides=mtype) > self.capacity:
            raise NoSpaceError(f"{TYPES[mtype]}: {len(new)} items do not fit: the EEPROM holds "
                               f"{self.capacity} items in all and the other lists use {self.used(mtype)}")
        lists = {**self.lists, mtype: new}
        self._write(lists)  # (an item that cannot be packed leaves the lists as they were)
        self.lists = lists

    def _write(self, lists: dict[int, list[Item]] | None = None) -> None:
        lists = self.lists if lists is None else lists
        entries, bodies = b"", b""
        for t in TYPES:
            body = b"".join(RECORD.pack(it.command, it.frame, it.autocontinue, it.param1, it.param2,
                                        it.param3, it.param4, it.x, it.y, it.z) for it in lists[t])
            entries += ENTRY.pack(len(lists[t]), crc16_ccitt_false(body))
            bodies += body
        data = _header() + entries + bodies
        self.eeprom.write(self.base, data + bytes([0xFF]) * (self.length - len(data)))


def _header() -> bytes:
    body = MAGIC + struct.pack(">H", VERSION)
    return body + struct.pack(">H", crc16_ccitt_false(body))
