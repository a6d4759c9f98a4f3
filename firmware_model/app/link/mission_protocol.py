"""MAVLink's mission protocol, the vehicle's end: upload, download, clear and set current for the mission,
geofence and rally lists, with the spec's timeouts and retries on the vehicle's clock.

Upload: MISSION_COUNT -> MISSION_REQUEST_INT for each item in order -> MISSION_ITEM_INT (or the float
MISSION_ITEM) -> MISSION_ACK. Every item is checked as it comes; the first refusal ends the upload with a
MISSION_ACK carrying its MAV_MISSION_RESULT and a STATUSTEXT saying which item and why, and the list kept
is the one before. Nothing is stored until the last item is in and the whole list passes. A request not
answered in TIMEOUT_US is sent again, RETRIES times, then the upload is cancelled
(MAV_MISSION_OPERATION_CANCELLED). Download: MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT
(or MISSION_REQUEST) per item -> the item; the ground station's MISSION_ACK ends it. Partial lists
(MISSION_WRITE_PARTIAL_LIST, MISSION_REQUEST_PARTIAL_LIST) are refused with MAV_MISSION_UNSUPPORTED, as
PX4 and the spec's deprecation of them have it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from firmware_model.app.mission import Limits, MissionStore, NoSpaceError, check_item, check_list
from mavdialect import mavlink as ml
from mavdialect.mission_items import TYPES, Item

TIMEOUT_US = 1_500_000  # the mission protocol's recommended timeout before a request is sent again
RETRIES = 5  # and how many times


@dataclass
class _Upload:
    partner: tuple[int, int]
    mtype: int
    count: int
    items: list[Item] = field(default_factory=list)
    sent_us: int = 0
    retries: int = 0


class MissionProtocol:
    """One vehicle link's mission transfers. `handle(msg)` for the MISSION_* messages addressed to the
    vehicle, `tick(t_us)` each control tick; `send` takes a message, `say` a warning text; `limits()`
    what items are checked against now; `changed(mtype)` is told when a list was replaced; `may_change`
    says why a list may not be replaced now ("" when it may)."""

    def __init__(self, store: MissionStore, send: Callable[[Any], None], say: Callable[[str], None],
                 limits: Callable[[], Limits], changed: Callable[[int], None],
                 may_change: Callable[[int], str]) -> None:
        self.store = store
        self.send, self.say, self.limits = send, say, limits
        self.changed, self.may_change = changed, may_change
        self.upload: _Upload | None = None
        self._last_result = ml.MAV_MISSION_ACCEPTED
        self.done: tuple[tuple[int, int], int, int, int] | None = None  # the last upload ended: partner,
        # type, count, its result; its last item again (its ACK lost on the radio) gets the ACK again
        self.now_us = 0

    # ---- in
    def handle(self, m: Any) -> None:
        t = m.get_type()
        partner = (m.get_srcSystem(), m.get_srcComponent())
        mtype = getattr(m, "mission_type", ml.MAV_MISSION_TYPE_MISSION)
        if t in ("MISSION_WRITE_PARTIAL_LIST", "MISSION_REQUEST_PARTIAL_LIST"):
            self._ack(partner, mtype, ml.MAV_MISSION_UNSUPPORTED,
                      "partial mission lists are not supported: send the whole list")
        elif mtype not in TYPES and t != "MISSION_CLEAR_ALL" and t != "MISSION_ACK":
            self._ack(partner, mtype, ml.MAV_MISSION_UNSUPPORTED, f"mission type {mtype} is not supported")
        elif t == "MISSION_REQUEST_LIST":
            self.send(ml.MAVLink_mission_count_message(*partner, len(self.store.lists[mtype]), mtype))
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._request(partner, m, t == "MISSION_REQUEST_INT")
        elif t == "MISSION_COUNT":
            self._count(partner, m.count, mtype)
        elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._item(partner, m)
        elif t == "MISSION_CLEAR_ALL":
            self._clear(partner, mtype)
        # a ground station's MISSION_ACK ends its download: nothing to do

    def _request(self, partner: tuple[int, int], m: Any, as_int: bool) -> None:
        items = self.store.lists[m.mission_type]
        if not 0 <= m.seq < len(items):
            self._ack(partner, m.mission_type, ml.MAV_MISSION_INVALID_SEQUENCE,
                      f"{TYPES[m.mission_type]} item {m.seq} requested: the list has {len(items)}")
            return
        it = items[m.seq]
        make = it.int_message if as_int else it.float_message
        self.send(make(m.seq, m.mission_type, partner, current=False))

    def _count(self, partner: tuple[int, int], count: int, mtype: int) -> None:
        up = self.upload
        if up is not None and up.partner != partner:
            self._ack(partner, mtype, ml.MAV_MISSION_DENIED,
                      f"mission upload refused: system {up.partner[0]} is uploading a {TYPES[up.mtype]}")
            return
        why = self.may_change(mtype)
        if why:
            self.upload = None
            self._ack(partner, mtype, ml.MAV_MISSION_DENIED, why)
            return
        if count > self.store.capacity - self.store.used(besides=mtype):
            self.upload = None
            self._ack(partner, mtype, ml.MAV_MISSION_NO_SPACE,
                      f"{TYPES[mtype]} of {count} items refused: the EEPROM holds {self.store.capacity} "
                      f"items in all, the other lists use {self.store.used(besides=mtype)}")
            return
        if count == 0:
            self.upload = None
            self._store(partner, mtype, [])
            return
        self.upload = _Upload(partner, mtype, count)
        self.done = None
        self._ask()

    def _item(self, partner: tuple[int, int], m: Any) -> None:
        up = self.upload
        if up is None or up.partner != partner or m.mission_type != up.mtype:
            done = self.done
            if done is not None and done[:2] == (partner, m.mission_type) and m.seq == done[2] - 1:
                self._ack(partner, m.mission_type, done[3], "")  # the last item again: its ACK was lost
            else:
                self._ack(partner, m.mission_type, ml.MAV_MISSION_ERROR,
                          f"{TYPES.get(m.mission_type, 'mission')} item {m.seq}: no upload is open")
            return
        if m.seq < len(up.items):
            return  # a duplicate of one already taken: the request for the next one is out
        if m.seq != len(up.items):
            self.upload = None
            self._ack(partner, up.mtype, ml.MAV_MISSION_INVALID_SEQUENCE,
                      f"{TYPES[up.mtype]} item {m.seq} came when {len(up.items)} was asked for: upload ended")
            return
        it = Item.from_message(m)
        bad = check_item(up.mtype, m.seq, it, self.limits())
        if bad is not None:
            self.upload = None
            self._ack(partner, up.mtype, bad.result, bad.text)
            self.done = (partner, up.mtype, m.seq + 1, bad.result)  # said again if the item comes again
            return
        up.items.append(it)
        if len(up.items) < up.count:
            up.retries = 0
            self._ask()
            return
        self.upload = None
        bad = check_list(up.mtype, up.items)
        if bad is not None:
            self._ack(partner, up.mtype, bad.result, bad.text)
        else:
            self._store(partner, up.mtype, up.items)
        self.done = (partner, up.mtype, up.count, self._last_result)

    def _store(self, partner: tuple[int, int], mtype: int, items: list[Item]) -> None:
        why = self.may_change(mtype)  # again: the mission may have started since the upload began
        if why:
            self._ack(partner, mtype, ml.MAV_MISSION_DENIED, why)
            return
        try:
            self.store.replace(mtype, items)
        except NoSpaceError as e:
            self._ack(partner, mtype, ml.MAV_MISSION_NO_SPACE, str(e))
            return
        self.changed(mtype)
        self._ack(partner, mtype, ml.MAV_MISSION_ACCEPTED, "")

    def _clear(self, partner: tuple[int, int], mtype: int) -> None:
        types = list(TYPES) if mtype == ml.MAV_MISSION_TYPE_ALL else [mtype]
        if any(t not in TYPES for t in types):
            self._ack(partner, mtype, ml.MAV_MISSION_UNSUPPORTED, f"mission type {mtype} is not supported")
            return
        for t in types:
            why = self.may_change(t)
            if why:
                self._ack(partner, mtype, ml.MAV_MISSION_DENIED, why)
                return
        for t in types:
            self.store.replace(t, [])
            self.changed(t)
        self._ack(partner, mtype, ml.MAV_MISSION_ACCEPTED, "")

    # ---- out
    def _ask(self) -> None:
        up = self.upload
        assert up is not None
        up.sent_us = self.now_us
        self.send(ml.MAVLink_mission_request_int_message(*up.partner, len(up.items), up.mtype))

    def _ack(self, partner: tuple[int, int], mtype: int, result: int, text: str) -> None:
        self._last_result = result
        self.send(ml.MAVLink_mission_ack_message(*partner, result, mtype & 0xFF))
        if text:
            self.say(text)

    def tick(self, t_us: int) -> None:
        self.now_us = t_us
        up = self.upload
        if up is None or t_us - up.sent_us < TIMEOUT_US:
            return
        if up.retries >= RETRIES:
            self.upload = None
            self._ack(up.partner, up.mtype, ml.MAV_MISSION_OPERATION_CANCELLED,
                      f"{TYPES[up.mtype]} upload cancelled: item {len(up.items)} did not come after "
                      f"{RETRIES} requests")
            return
        up.retries += 1
        self._ask()
