"""Missions on the vehicle link: the mission protocol's transfers into the EEPROM store and from there
into the flight state machine (in the local frame), the checks an item is held to now, MISSION_START and
MISSION_SET_CURRENT, MISSION_CURRENT when it changes and MISSION_ITEM_REACHED as items are reached."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from firmware_model.app import mission
from firmware_model.app.firmware import Firmware
from firmware_model.app.flight import CEILING_M, REACH_M, Answer
from firmware_model.app.link.mission_protocol import MissionProtocol
from firmware_model.app.link.out import Out
from firmware_model.app.link.telemetry import Fields
from firmware_model.app.mission import MissionStore
from firmware_model.app.params import MISSION_BASE, MISSION_LEN, TABLE, Params
from mavdialect import mavlink as ml
from mavdialect.geo import Origin
from mavdialect.mission_items import FENCE, MISSION, TYPES, whole
from mavdialect.wire import ADAPT_NAMES, FlightState, Result

MESSAGES = (  # the mission protocol's
    ml.MAVLINK_MSG_ID_MISSION_REQUEST_LIST, ml.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
    ml.MAVLINK_MSG_ID_MISSION_REQUEST, ml.MAVLINK_MSG_ID_MISSION_COUNT, ml.MAVLINK_MSG_ID_MISSION_ITEM_INT,
    ml.MAVLINK_MSG_ID_MISSION_ITEM, ml.MAVLINK_MSG_ID_MISSION_CLEAR_ALL, ml.MAVLINK_MSG_ID_MISSION_ACK,
    ml.MAVLINK_MSG_ID_MISSION_WRITE_PARTIAL_LIST, ml.MAVLINK_MSG_ID_MISSION_REQUEST_PARTIAL_LIST)


class MissionLink:
    """The mission, fence and rally lists: kept in the EEPROM, flown by the flight state machine."""

    def __init__(self, out: Out, fw: Firmware, params: Params, origin: Origin) -> None:
        self.out = out
        self.fw = fw
        self.params = params
        self.origin = origin
        self.store = MissionStore(params.eeprom, MISSION_BASE, MISSION_LEN, self.stored_limits())
        self.protocol = MissionProtocol(self.store, out.send, out.warn, self.limits, self._changed,
                                        self._may_change)
        for t in TYPES:
            self._changed(t)
        self._current_sent: tuple[int, int, int, int] | None = None

    def limits(self) -> mission.Limits:
        """What a mission item is checked against now: the fence if FENCE_ENABLE is 1 (FENCE_RADIUS,
        FENCE_ALT_MAX, the zones), the home origin and the takeoff point, the update law's codes and
        CMAC_NU's range."""
        fl = self.fw.flight
        nu = TABLE[self.params.index("CMAC_NU")]
        p = fl.params
        return mission.Limits(self.origin, fl.home, p.max_dist_m, p.max_alt_m, p.fence, fl.zones,
                              REACH_M, CEILING_M, (nu.lo, nu.hi), tuple(float(k) for k in ADAPT_NAMES))

    def stored_limits(self) -> mission.Limits:
        """What the lists read back at boot are checked against, item by item: an upload's checks less
        those that depend on where the aircraft is and what is set now (the fence, FENCE_*, the reach and
        ceiling from home). Those are the mission's start's check (`fly`), so a fence set after the upload,
        or a home moved, refuses the start rather than drops items the EEPROM keeps."""
        return replace(self.limits(), fence=False, zones=(), reach_m=math.inf, ceiling_m=math.inf)

    def _changed(self, mtype: int) -> None:
        """A list stored (or read at boot): into the flight state machine, in the local frame."""
        items, fl = self.store.lists[mtype], self.fw.flight
        if mtype == MISSION:
            fl.set_mission([mission.to_step(it, self.origin) for it in items])
        elif mtype == FENCE:
            fl.set_fence(mission.zones(items, self.origin))
        else:
            fl.set_rally(mission.rally_points(items, self.origin))

    def _may_change(self, mtype: int) -> str:
        if mtype == MISSION and self.fw.flight.state == FlightState.MISSION:
            return "mission upload refused: it is being flown (select hover first)"
        return ""

    def handle(self, m: Any) -> None:
        """A MISSION_* message of the mission protocol."""
        self.protocol.handle(m)

    def tick(self, t_us: int) -> None:
        """The protocol's timeouts, then the items the flight state machine reached."""
        self.protocol.tick(t_us)
        for seq in self.fw.flight.take_reached():
            self.out.send(ml.MAVLink_mission_item_reached_message(seq))

    def start(self, first: float) -> Answer:
        """MAV_CMD_MISSION_START: from item `first`; the current item stays as it was if the start is
        refused."""
        total = self.fw.flight.mission_progress.total
        if not (whole(first) and 0 <= first < max(total, 1)):
            return Answer(Result.DENIED, f"mission start: item {first:g} does not exist (the mission has "
                                         f"{total})")
        return self.fly(int(first))

    def fly(self, first: int | None = None) -> Answer:
        """The mission mode (from item `first`, or the current one): the stored items checked again
        against the fence and limits of now (a parameter may have changed since the upload), then flown."""
        lim = self.limits()
        for seq, it in enumerate(self.store.lists[MISSION]):
            bad = mission.check_item(MISSION, seq, it, lim)
            if bad is not None:
                return Answer(Result.DENIED, f"mission refused: {bad.text}")
        return self.fw.flight.start_mission(self.fw.est.state_float()["z"], first)

    def set_current(self, m: Any) -> None:
        """MISSION_SET_CURRENT: refused with a STATUSTEXT; either way MISSION_CURRENT says which is."""
        ans = self.fw.flight.set_current(m.seq)
        if ans.result != Result.ACCEPTED:
            self.out.warn(ans.text)

    # ---- MISSION_CURRENT
    def current_key(self) -> tuple[int, int, int, int]:
        fl = self.fw.flight
        seq, total, started = fl.mission_progress
        if not total:
            state = ml.MISSION_STATE_NO_MISSION
        elif seq >= total:
            state = ml.MISSION_STATE_COMPLETE
        elif fl.state == FlightState.MISSION:
            state = ml.MISSION_STATE_ACTIVE
        else:
            state = ml.MISSION_STATE_PAUSED if started else ml.MISSION_STATE_NOT_STARTED
        mode = 1 if fl.state == FlightState.MISSION else 2
        return min(seq, max(total - 1, 0)), total, state, mode

    def current_changed(self) -> bool:
        """MISSION_CURRENT is sent when it changes, besides its stream."""
        return self.current_key() != self._current_sent

    def current_fields(self) -> Fields:
        """MISSION_CURRENT: the item flown next (the last one once the mission is complete), the count, the
        mission's state, and whether the vehicle is in the mission mode (1) or not (2)."""
        key = self._current_sent = self.current_key()
        return ml.MAVLink_mission_current_message, key
