"""The 4 KB EEPROM of the MC9S12XDP512 as a file image, and the parameter store kept in it.

The XDP512's EEPROM (S12XEETX4KV2) is a true EEPROM array: it programs aligned 16-bit words and erases
4-byte sectors (two words), and a word must be erased before it is programmed again. `write` therefore
counts the work the chip's driver would do, per 4-byte sector the write changes: if every changed word is
still erased, one word program per changed word; otherwise one sector erase (the sector-modify command)
and one word program per word of the sector that is not 0xFFFF afterwards. Unchanged sectors cost
nothing. Per-sector erase counts give the wear.

The image lives in a file so a restarted firmware keeps its parameters. Each write replaces the file
atomically (a temporary file in the same directory, fsync, os.replace), so a crash leaves either the old
or the new image, never a torn one. A missing file is created erased; a file of the wrong size is refused
rather than overwritten, since it is probably not ours.
"""

from __future__ import annotations

import binascii
import contextlib
import math
import os
import struct
import tempfile
from pathlib import Path

EEPROM_SIZE = 4096
ERASED = 0xFF
WORD = 2
SECTOR = 4


def crc16_ccitt_false(data: bytes) -> int:
    """CRC-16/CCITT-FALSE: polynomial 0x1021, initial 0xFFFF, not reflected, no final xor."""
    return binascii.crc_hqx(data, 0xFFFF)


class Eeprom:
    """The EEPROM array, in memory (path None) or persisted in a file image."""

    def __init__(self, path: Path | None, size: int = EEPROM_SIZE) -> None:
        if isinstance(size, bool) or not isinstance(size, int) or size <= 0 or size % SECTOR:
            raise ValueError(f"EEPROM size must be a positive multiple of the {SECTOR}-byte sector, "
                             f"got {size!r}")
        self.path = None if path is None else Path(path)
        self.size = size
        self.writes = 0  # write() calls that carried data
        self.words_programmed = 0
        self.sectors_erased = 0
        self.file_writes = 0
        self.sector_erases = [0] * (size // SECTOR)
        if self.path is not None and self.path.exists():
            data = self.path.read_bytes()
            if len(data) != size:
                raise ValueError(f"{self.path} holds {len(data)} bytes, not a {size}-byte EEPROM image; "
                                 f"refusing to use or overwrite it")
            self._image = bytearray(data)
        else:
            self._image = bytearray([ERASED]) * size
            self._persist()

    def _check(self, addr: int, n: int) -> None:
        if any(isinstance(v, bool) or not isinstance(v, int) for v in (addr, n)):
            raise ValueError(f"address and length must be integers, got {addr!r}, {n!r}")
        if addr < 0 or n < 0 or addr + n > self.size:
            raise ValueError(f"EEPROM access of {n} bytes at 0x{addr:X} is outside 0x000-0x{self.size - 1:X}")

    def read(self, addr: int, n: int) -> bytes:
        self._check(addr, n)
        return bytes(self._image[addr:addr + n])

    def write(self, addr: int, data: bytes) -> None:
        """Store data at addr, charging the erases and programs the chip would need, then persist."""
        self._check(addr, len(data))
        if not data:
            return
        self.writes += 1
        new = bytearray(self._image)
        new[addr:addr + len(data)] = data
        first, last = addr // SECTOR * SECTOR, (addr + len(data) - 1) // SECTOR * SECTOR
        for s in range(first, last + SECTOR, SECTOR):
            old_w = [self._image[a:a + WORD] for a in range(s, s + SECTOR, WORD)]
            new_w = [new[a:a + WORD] for a in range(s, s + SECTOR, WORD)]
            changed = [i for i in range(SECTOR // WORD) if old_w[i] != new_w[i]]
            if not changed:
                continue
            if all(old_w[i] == b"\xff\xff" for i in changed):
                self.words_programmed += len(changed)
            else:
                self.sectors_erased += 1
                self.sector_erases[s // SECTOR] += 1
                self.words_programmed += sum(w != b"\xff\xff" for w in new_w)
        if new != self._image:
            self._image = new
            self._persist()

    @property
    def image(self) -> bytes:
        return bytes(self._image)

    @property
    def max_sector_erases(self) -> int:
        """Erase cycles of the most worn sector (the data sheet's endurance is per sector)."""
        return max(self.sector_erases)

    def _persist(self) -> None:
        if self.path is None:
            return
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(self._image)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            raise
        self.file_writes += 1


# --- parameter store ------------------------------------------------------------------------------------

MAGIC = b"QSPM"
VERSION = 1
HEADER_SIZE = 8  # magic, version (u16), CRC-16 of both (u16)
NAME_LEN = 16  # MAVLink's param_id: char[16], NUL-terminated only when shorter
RECORD_SIZE = NAME_LEN + 4 + 2  # name, float32, CRC-16 over name and value; big-endian like the HCS12X
SLOT_SIZE = 24  # the record plus two erased bytes, so each slot owns whole sectors and a rewrite never
#                 erases a neighbour


class EepromFullError(RuntimeError):
    """No free record slot is left in the parameter store."""


class ParamStore:
    """Named float32 parameters in an EEPROM region, each record protected by its own CRC.

    Layout from `base`: an 8-byte header (magic b"QSPM", version, CRC), then 24-byte slots. An erased slot
    (all 0xFF) is free. A record with a bad CRC, a malformed name, a non-finite value or a repeated name is
    ignored and counted in `corrupt_records`; its slot is reused once no erased slot is left. An erased
    region is formatted on first use; a region holding something else is refused unless reformat=True.
    """

    def __init__(self, eeprom: Eeprom, base: int = 0, length: int | None = None,
                 reformat: bool = False) -> None:
        length = eeprom.size - base if length is None else length
        if base % SECTOR or length % SECTOR or base < 0 or base + length > eeprom.size \
                or length < HEADER_SIZE + SLOT_SIZE:
            raise ValueError(f"parameter region of {length} bytes at 0x{base:X} must be sector-aligned, "
                             f"inside the {eeprom.size}-byte EEPROM and hold at least one record")
        self.eeprom = eeprom
        self.base = base
        self.slots = (length - HEADER_SIZE) // SLOT_SIZE
        self.corrupt_records = 0
        self.corrupt_names: list[str] = []  # each bad record: its name as far as it reads, and its slot
        self.reformatted = b""  # the image found, when it held no parameter store and was reformatted
        self._index: dict[str, int] = {}
        self._values: dict[str, float] = {}
        self._corrupt: set[int] = set()
        head = eeprom.read(base, HEADER_SIZE)
        if head == bytes([ERASED]) * HEADER_SIZE:
            eeprom.write(base, self._header())
        elif head != self._header():
            if not reformat:
                raise ValueError(f"the EEPROM at 0x{base:X} holds no version-{VERSION} parameter store "
                                 f"(header {head.hex()}); pass reformat=True to erase it")
            self.reformatted = eeprom.read(base, length)
            eeprom.write(base + HEADER_SIZE, bytes([ERASED]) * (self.slots * SLOT_SIZE))
            eeprom.write(base, self._header())
        self._scan()

    @staticmethod
    def _header() -> bytes:
        body = MAGIC + struct.pack(">H", VERSION)
        return body + struct.pack(">H", crc16_ccitt_false(body))

    def _addr(self, slot: int) -> int:
        return self.base + HEADER_SIZE + slot * SLOT_SIZE

    def _scan(self) -> None:
        for slot in range(self.slots):
            raw = self.eeprom.read(self._addr(slot), RECORD_SIZE)
            if raw == bytes([ERASED]) * RECORD_SIZE:
                continue
            parsed = self._decode(raw)
            if parsed is None or parsed[0] in self._index:
                self.corrupt_records += 1
                self._corrupt.add(slot)
                name = raw[:NAME_LEN].split(b"\0", 1)[0].decode("ascii", "replace")
                self.corrupt_names.append(f"{name if name.isprintable() else '?'} (slot {slot})")
                continue
            self._index[parsed[0]] = slot
            self._values[parsed[0]] = parsed[1]

    @staticmethod
    def _decode(raw: bytes) -> tuple[str, float] | None:
        body, (crc,) = raw[:-2], struct.unpack(">H", raw[-2:])
        if crc16_ccitt_false(body) != crc:
            return None
        name_b = body[:NAME_LEN].split(b"\0", 1)
        if not name_b[0] or any(not 0x20 <= c <= 0x7E for c in name_b[0]) or \
                (len(name_b) == 2 and name_b[1].strip(b"\0")):
            return None
        (value,) = struct.unpack(">f", body[NAME_LEN:])
        if not math.isfinite(value):
            return None
        return name_b[0].decode("ascii"), value

    @staticmethod
    def _encode(name: str, value: float) -> bytes:
        if not isinstance(name, str) or not 1 <= len(name) <= NAME_LEN or \
                any(not 0x20 <= ord(c) <= 0x7E for c in name):
            raise ValueError(f"parameter name must be 1-{NAME_LEN} printable ASCII characters, got {name!r}")
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ValueError(f"parameter {name}: value must be a finite number, got {value!r}")
        try:
            packed = struct.pack(">f", value)
        except OverflowError:
            raise ValueError(f"parameter {name}: {value!r} does not fit a float32") from None
        body = name.encode("ascii").ljust(NAME_LEN, b"\0") + packed
        return body + struct.pack(">H", crc16_ccitt_false(body)) + bytes([ERASED]) * (SLOT_SIZE - RECORD_SIZE)

    def set(self, name: str, value: float) -> float:
        """Store name = value (as float32) and return the value as stored. Rewriting the same value costs
        no EEPROM write. Raises EepromFullError when no slot is left."""
        rec = self._encode(name, value)
        slot = self._index.get(name)
        if slot is None:
            used = set(self._index.values())
            free = [s for s in range(self.slots) if s not in used and s not in self._corrupt]
            reusable = sorted(self._corrupt)
            if not free and not reusable:
                raise EepromFullError(f"parameter store full: all {self.slots} slots of the "
                                      f"{self.eeprom.size}-byte EEPROM are used; delete a parameter first")
            slot = free[0] if free else reusable[0]
            self._corrupt.discard(slot)
        if self.eeprom.read(self._addr(slot), SLOT_SIZE) != rec:
            self.eeprom.write(self._addr(slot), rec)
        stored = struct.unpack(">f", rec[NAME_LEN:NAME_LEN + 4])[0]
        self._index[name], self._values[name] = slot, stored
        return float(stored)

    def get(self, name: str) -> float | None:
        return self._values.get(name)

    def delete(self, name: str) -> bool:
        """Erase a parameter's slot; False if there was none."""
        slot = self._index.pop(name, None)
        if slot is None:
            return False
        del self._values[name]
        self.eeprom.write(self._addr(slot), bytes([ERASED]) * SLOT_SIZE)
        return True

    def items(self) -> list[tuple[str, float]]:
        """All parameters in slot order, which stays fixed while none is deleted (MAVLink's param_index)."""
        return [(n, self._values[n]) for n, _ in sorted(self._index.items(), key=lambda kv: kv[1])]

    def __len__(self) -> int:
        return len(self._index)

    def __contains__(self, name: object) -> bool:
        return name in self._index
