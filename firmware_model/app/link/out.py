"""What every sub-protocol of the vehicle link sends through: the vehicle's MAVLink identity, the count of
messages sent, STATUSTEXT in chunks, and the link's clock (the last control tick's time)."""

from __future__ import annotations

from typing import Any

from mavdialect import mavlink as ml
from mavdialect.framing import send_fields


class Out:
    """The link's output side, shared by its sub-protocols."""

    def __init__(self, mav: ml.MAVLink) -> None:
        self.mav = mav
        self.now_us = 0  # the firmware's clock at the last tick: telemetry and timeouts run on it
        self.tx_messages = 0
        self._status_seq = 0

    def send(self, msg: Any) -> None:
        self.mav.send(msg)
        self.tx_messages += 1

    def send_fields(self, cls: type[ml.MAVLink_message], *args: Any) -> None:
        """`send(cls(*args))`, without the message object where the link is unsigned (telemetry)."""
        send_fields(self.mav, cls, *args)
        self.tx_messages += 1

    def statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT, in 50-byte chunks with an id when longer (MAVLink 2's extension)."""
        data = text.encode("ascii", "replace")
        if len(data) <= 50:
            self.send(ml.MAVLink_statustext_message(severity, data, 0, 0))
            return
        self._status_seq = (self._status_seq % 0xFFFF) + 1
        for k in range(0, len(data), 50):
            self.send(ml.MAVLink_statustext_message(severity, data[k:k + 50], self._status_seq, k // 50))

    def warn(self, text: str) -> None:
        self.statustext(ml.MAV_SEVERITY_WARNING, text)

    @property
    def t_ms(self) -> int:
        """The clock as MAVLink's time_boot_ms fields carry it."""
        return (self.now_us // 1000) & 0xFFFFFFFF
