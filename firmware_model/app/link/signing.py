"""MAVLink 2 signing on the vehicle link (as ArduPilot's GCS_Signing): the key, kept in the EEPROM; the
timestamps' bound, kept ahead of every one accepted so that a reboot cannot be replayed into; the key
changed by SETUP_SIGNING; and the refusals counted and said."""

from __future__ import annotations

import secrets
import time
from typing import Any

from firmware_model.app.link.out import Out
from firmware_model.app.params import Params
from mavdialect import mavlink as ml
from mavdialect.receiver import VerifyingMAVLink

SIGNING_RESERVE = 100_000  # 1 s of signing timestamp (10 us units): how far the persisted bound leads


class Signing:
    """The link's signing: `mav` signs what goes out, `rx` verifies what comes in."""

    def __init__(self, out: Out, rx: VerifyingMAVLink, params: Params, setup_signing: bool) -> None:
        self.out = out
        self.mav = out.mav
        self.rx = rx
        self.params = params
        # the newest timestamp accepted before this boot: nothing at or below it is accepted again
        self._reserved = self.rx.floor = params.signing_floor()
        self.rx.on_accept = self._accepted
        self.setup_signing = setup_signing  # SETUP_SIGNING unsigned: only where the operator allows it
        self.key_corrupt = False
        self.refused_unsigned = 0  # messages refused for a missing or wrong signature (signing on)
        self._refused_said = 0
        self._refused_said_s = -1  # the second of sim time in which the refusals were last said
        self.set_key(params.signing_key())
        if params.key_state() == "corrupt":  # fail closed: signing stays required and no key verifies
            self.key_corrupt = True
            self.set_key(secrets.token_bytes(32))

    @property
    def on(self) -> bool:
        return self.rx.signing.secret_key is not None

    def set_key(self, key: bytes | None) -> None:
        """Signing on with this 32-byte key (telemetry signed, unsigned commands refused), or off (None)."""
        for m in (self.mav, self.rx):
            m.signing.secret_key = key
            m.signing.sign_outgoing = key is not None
        # the spec's timestamp: 10 us units since 2015-01-01, from the host's clock (it must only increase,
        # across restarts too; MAVLink counts on it, not on sim time)
        now = max(int((time.time() - 1420070400) * 1e5), self.rx.floor + 1)  # the spec: max(clock, stored)
        self.mav.signing.timestamp = max(self.mav.signing.timestamp, now)
        # incoming: a stream the link has not seen may be at most a minute old (pymavlink's rule, against
        # replays, measured from this clock)
        self.rx.signing.timestamp = max(self.rx.signing.timestamp, now)
        # unsigned, still accepted: heartbeats and the local radio's RADIO_STATUS, as ArduPilot does
        # on a trusted link (setup_signing), SETUP_SIGNING too: a key record that failed closed is mended
        # there, as the operator can with --signing-passphrase
        unsigned = {ml.MAVLINK_MSG_ID_HEARTBEAT, ml.MAVLINK_MSG_ID_RADIO_STATUS}
        if self.setup_signing:
            unsigned.add(ml.MAVLINK_MSG_ID_SETUP_SIGNING)
        self.rx.signing.allow_unsigned_callback = lambda mav, msgid: msgid in unsigned

    def _accepted(self, ts: int) -> None:
        """A verified frame's timestamp: the EEPROM keeps a bound above every one accepted, a second ahead
        (so it is written about once a second of timestamps, not once a message)."""
        if ts > self._reserved:
            self._reserved = ts + SIGNING_RESERVE
            self.params.store_signing_floor(self._reserved)

    def refused(self, bad_data: Any) -> None:
        """A frame the parser could not take: counted when it failed its signature."""
        if self.on and "signature" in str(getattr(bad_data, "reason", "")):
            self.refused_unsigned += 1

    def tick(self, t_us: int) -> None:
        """The refusals said, at most once a second."""
        if self.refused_unsigned != self._refused_said and t_us // 1_000_000 != self._refused_said_s:
            self._refused_said_s = t_us // 1_000_000
            self.out.statustext(ml.MAV_SEVERITY_WARNING,
                                f"signing: refused {self.refused_unsigned} unsigned/badly signed/replayed")
            self._refused_said = self.refused_unsigned

    def setup(self, m: Any) -> None:
        """SETUP_SIGNING: a new key, taken when the message was signed with the current key (the key's
        holder changes it), or, unsigned, only on a link the operator trusts (`setup_signing`: a cable, or
        the command line's say-so); over the radio an unsigned SETUP_SIGNING is refused. All zeros turn
        signing off."""
        if not m.get_signed() and not self.setup_signing:
            self.out.statustext(ml.MAV_SEVERITY_WARNING, "SETUP_SIGNING refused: not on a trusted link "
                                                         "(quadsitl-fw --signing-setup allow)")
            return
        key = bytes(m.secret_key)
        off = key == bytes(len(key))
        self.params.set_signing_key(None if off else key)
        self.key_corrupt = False
        self.set_key(None if off else key)
        self.out.statustext(ml.MAV_SEVERITY_NOTICE, "signing off" if off else "signing on: unsigned commands "
                                                                              "are refused")
