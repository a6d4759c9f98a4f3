"""The EEPROM image and the parameter store: persistence, wear accounting, corruption, refusals."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_model.chip.eeprom import (
    EEPROM_SIZE,
    HEADER_SIZE,
    SLOT_SIZE,
    Eeprom,
    EepromFullError,
    ParamStore,
    crc16_ccitt_false,
)


def test_crc_is_ccitt_false() -> None:
    assert crc16_ccitt_false(b"123456789") == 0x29B1  # the catalogue check value
    assert crc16_ccitt_false(b"") == 0xFFFF


def test_missing_file_is_created_erased_and_reads_back(tmp_path: Path) -> None:
    path = tmp_path / "eeprom.bin"
    ee = Eeprom(path)
    assert path.read_bytes() == b"\xff" * EEPROM_SIZE and ee.read(0, 4096) == b"\xff" * 4096
    ee.write(0x100, b"\x12\x34\x56")
    assert ee.read(0x0FF, 5) == b"\xff\x12\x34\x56\xff"
    assert Eeprom(path).read(0x100, 3) == b"\x12\x34\x56"  # persisted
    assert not [p for p in tmp_path.iterdir() if p.name != "eeprom.bin"]  # no temporary file left


def test_wrong_size_file_is_refused_not_overwritten(tmp_path: Path) -> None:
    path = tmp_path / "eeprom.bin"
    path.write_bytes(b"not an eeprom")
    with pytest.raises(ValueError, match=r"holds 13 bytes, not a 4096-byte EEPROM image"):
        Eeprom(path)
    assert path.read_bytes() == b"not an eeprom"


def test_bounds() -> None:
    ee = Eeprom(None)
    ee.write(4094, b"ok")
    with pytest.raises(ValueError, match="outside"):
        ee.write(4095, b"no")
    with pytest.raises(ValueError, match="outside"):
        ee.read(-1, 2)
    with pytest.raises(ValueError, match="outside"):
        ee.read(0, 4097)
    with pytest.raises(ValueError, match="sector"):
        Eeprom(None, size=4095)


def test_program_and_erase_counting_per_word_and_sector() -> None:
    ee = Eeprom(None)
    ee.write(0, b"\x00\x01")  # one erased word programmed
    assert (ee.writes, ee.words_programmed, ee.sectors_erased) == (1, 1, 0)
    ee.write(2, b"\x02\x03")  # the other word of the sector, still erased: no erase
    assert (ee.words_programmed, ee.sectors_erased) == (2, 0)
    ee.write(0, b"\x00\x01")  # unchanged: no work
    assert (ee.writes, ee.words_programmed, ee.sectors_erased) == (3, 2, 0)
    ee.write(1, b"\x09")  # a programmed word changes: sector erase, both words reprogrammed
    assert (ee.words_programmed, ee.sectors_erased) == (4, 1) and ee.sector_erases[0] == 1
    ee.write(3, bytes(6))  # odd address straddling three sectors: two erases, one fresh word pair
    assert ee.sectors_erased == 2 and ee.words_programmed == 4 + 2 + 2 + 1
    assert ee.max_sector_erases == 2 and ee.sector_erases[1] == 0


def test_a_crash_during_persist_leaves_the_old_image(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "eeprom.bin"
    ee = Eeprom(path)
    ee.write(0, b"old!")

    def crash(src: str, dst: str) -> None:
        raise OSError("power lost")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError, match="power lost"):
        ee.write(0, b"new!")
    monkeypatch.undo()
    assert Eeprom(path).read(0, 4) == b"old!"
    assert [p.name for p in tmp_path.iterdir()] == ["eeprom.bin"]


def test_parameters_persist_across_a_restart(tmp_path: Path) -> None:
    path = tmp_path / "eeprom.bin"
    store = ParamStore(Eeprom(path))
    assert store.set("RATE_RLL_P", 0.135) == pytest.approx(0.135, rel=1e-7)
    store.set("SYSID_THISMAV", 1)
    store.set("A" * 16, -2.5e-3)
    store.set("RATE_RLL_P", 0.15)  # rewritten in place
    again = ParamStore(Eeprom(path))
    assert again.get("RATE_RLL_P") == pytest.approx(0.15, rel=1e-7) and again.get("SYSID_THISMAV") == 1.0
    assert again.items() == [("RATE_RLL_P", again.get("RATE_RLL_P")), ("SYSID_THISMAV", 1.0),
                             ("A" * 16, again.get("A" * 16))]
    assert again.get("MISSING") is None and len(again) == 3 and "A" * 16 in again
    assert again.delete("SYSID_THISMAV") and not again.delete("SYSID_THISMAV")
    assert ParamStore(Eeprom(path)).get("SYSID_THISMAV") is None
    assert again.corrupt_records == 0


def test_erased_image_is_formatted_and_same_value_costs_no_write() -> None:
    ee = Eeprom(None)
    store = ParamStore(ee)
    assert store.items() == [] and ee.read(0, 4) == b"QSPM"
    assert store.slots == (4096 - HEADER_SIZE) // SLOT_SIZE == 170
    store.set("X", 1.0)
    n = ee.writes
    store.set("X", 1.0)
    assert ee.writes == n


def test_corrupted_record_is_ignored_counted_and_its_slot_reused(tmp_path: Path) -> None:
    path = tmp_path / "eeprom.bin"
    store = ParamStore(Eeprom(path, size=HEADER_SIZE + 2 * SLOT_SIZE))
    store.set("GOOD", 1.0)
    store.set("BAD", 2.0)
    raw = bytearray(path.read_bytes())
    raw[HEADER_SIZE + SLOT_SIZE + 17] ^= 0x40  # one bit of BAD's value flips
    path.write_bytes(bytes(raw))
    again = ParamStore(Eeprom(path, size=HEADER_SIZE + 2 * SLOT_SIZE))
    assert again.get("BAD") is None and again.get("GOOD") == 1.0 and again.corrupt_records == 1
    again.set("NEW", 3.0)  # no erased slot left: the corrupt one is reused
    with pytest.raises(EepromFullError, match="full: all 2 slots"):
        again.set("MORE", 4.0)
    assert ParamStore(Eeprom(path, size=HEADER_SIZE + 2 * SLOT_SIZE)).items() == [("GOOD", 1.0), ("NEW", 3.0)]


def test_foreign_contents_are_refused_unless_reformatted() -> None:
    ee = Eeprom(None)
    ee.write(0, b"\x00" * 64)
    with pytest.raises(ValueError, match="no version-1 parameter store"):
        ParamStore(ee)
    store = ParamStore(ee, reformat=True)
    assert store.items() == [] and ee.read(HEADER_SIZE, 64 - HEADER_SIZE) == b"\xff" * (64 - HEADER_SIZE)


def test_names_and_values_are_checked() -> None:
    store = ParamStore(Eeprom(None))
    for bad in ("", "A" * 17, "WINKEL_°", "TAB\tX", "NUL\0"):
        with pytest.raises(ValueError, match="printable ASCII"):
            store.set(bad, 1.0)
    for val in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match="finite"):
            store.set("P", val)
    with pytest.raises(ValueError, match="float32"):
        store.set("P", 1e39)
    assert len(store) == 0


def test_a_separate_region_for_the_weights() -> None:
    ee = Eeprom(None)
    params = ParamStore(ee, base=0, length=1024)
    other = ParamStore(ee, base=1024)
    params.set("P", 1.0)
    other.set("P", 2.0)
    assert params.get("P") == 1.0 and other.get("P") == 2.0
    with pytest.raises(ValueError, match="sector-aligned"):
        ParamStore(ee, base=2)


ASCII = st.characters(min_codepoint=0x20, max_codepoint=0x7E)


@given(st.dictionaries(st.text(ASCII, min_size=1, max_size=16),
                       st.floats(width=32, allow_nan=False, allow_infinity=False), max_size=20))
def test_any_set_of_parameters_round_trips_exactly(params: dict[str, float]) -> None:
    ee = Eeprom(None)
    store = ParamStore(ee)
    for k, v in params.items():
        store.set(k, v)
    copy = Eeprom(None)
    copy.write(0, ee.image)
    assert dict(ParamStore(copy).items()) == params


def test_what_the_eeprom_held_that_cannot_be_used_is_said_by_name_never_silently(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    from firmware_model.app.params import Params

    path = tmp_path / "ee.bin"
    p = Params(path)
    p.set("FENCE_RADIUS", 15.0)
    image = bytearray(path.read_bytes())
    slot = p.store.items().index(("FENCE_RADIUS", 15.0))
    image[8 + 24 * slot + 17] ^= 0x01  # a bit of its value
    path.write_bytes(bytes(image))
    with caplog.at_level("WARNING"):
        again = Params(path)
    assert again.values["FENCE_RADIUS"] == 20.0  # the default, and said so by name
    assert any("FENCE_RADIUS" in t and "default" in t for t in again.problems)
    assert "FENCE_RADIUS" in caplog.text
    # zeros (or random bytes): reformatted, loudly, and what was there kept aside
    for junk in (bytes(4096), bytes(range(256)) * 16):
        path.write_bytes(junk)
        fresh = Params(path)
        assert any("reformatted" in t for t in fresh.problems)
        assert Path(f"{path}.bad").read_bytes()[:64] == junk[:64]


def test_a_stored_value_the_firmware_cannot_run_with_is_refused_and_ignored(tmp_path: Path) -> None:
    from firmware_model.app.params import ParamError, Params

    p = Params(tmp_path / "ee.bin")
    with pytest.raises(ParamError, match=r"0.01 .. 2"):
        p.set("OUT_K1", 0.0)  # inside the old 0..2, and the firmware crashed on it at the next boot
    p.store.set("OUT_K1", 0.0)  # as an older firmware might have stored it
    again = Params(tmp_path / "ee.bin")
    assert again.values["OUT_K1"] == 0.1 and any("OUT_K1" in t for t in again.problems)


def test_every_parameter_at_either_end_of_its_range_boots_and_flies() -> None:
    """A parameter's accepted range is one the firmware runs with: each end of each, booted and ticked."""
    from dataclasses import replace

    from autopilot.params import preset
    from firmware_model.app.estimator import EstimatorParams
    from firmware_model.app.firmware import Firmware, FirmwareConfig
    from firmware_model.app.params import TABLE, Params
    from harness.frames import SensorFrame

    base = FirmwareConfig(controller=preset("mcu"), autostart=True)
    volts = tuple([2.5] * 6 + [2.5, 2.5, 3.5, 3.7] + [0.0] * 6)
    for spec in TABLE:
        for v in (spec.lo, spec.hi):
            p = Params(None)
            p.set(spec.name, v)
            cfg = replace(base, controller=p.controller(base.controller),
                          estimator=replace(p.estimator(EstimatorParams()), calib_s=0.1), flight=p.flight())
            # flying (the paper's start: the controller runs), and on the ground with the monitor running
            for c in (cfg, replace(cfg, autostart=False, failsafe=p.failsafe())):
                fw = Firmware(c)
                for k in range(60):
                    fw.on_frame(SensorFrame(k + 1, k * 5000, volts, 1, (0.0, 0.0, 0.0, 0.0)))
                assert fw.calibrated, (spec.name, v)
