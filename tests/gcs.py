"""A minimal pymavlink ground station for the tests: what any MAVLink GCS would send, and nothing of ours
but the dialect (to read QS_* messages)."""

from __future__ import annotations

import time
from typing import Any

from pymavlink import mavutil

from mavdialect import mavlink as ml
from mavdialect import use


class Gcs:
    def __init__(self, url: str, target: tuple[int, int] = (1, 1)) -> None:
        use()
        self.c = mavutil.mavlink_connection(url, source_system=255, source_component=190)
        self.target = target
        self.texts: list[str] = []
        self.last: dict[str, Any] = {}
        self._chunks: dict[int, str] = {}

    def close(self) -> None:
        self.c.close()

    def _note(self, m: Any) -> None:
        t = m.get_type()
        self.last[t] = m
        if t == "STATUSTEXT":
            if not m.id:
                self.texts.append(m.text)
                return
            part = self._chunks.get(m.id, "") + m.text  # MAVLink 2's chunks: joined by id, the last short
            if len(m.text) < 50:
                self._chunks.pop(m.id, None)
                self.texts.append(part)
            else:
                self._chunks[m.id] = part

    def recv(self, types: list[str] | str | None = None, timeout: float = 10.0) -> Any:
        """The next message of these types (everything seen on the way is noted)."""
        want = [types] if isinstance(types, str) else types
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.c.recv_match(blocking=True, timeout=min(0.5, max(0.01, end - time.monotonic())))
            if m is None or m.get_type() == "BAD_DATA":
                continue
            self._note(m)
            if want is None or m.get_type() in want:
                return m
        return None

    def wait_heartbeat(self, timeout: float = 30.0) -> Any:
        return self.recv("HEARTBEAT", timeout)

    def ping(self) -> None:
        """A GCS heartbeat: udpin links learn where to send from it."""
        self.c.mav.heartbeat_send(ml.MAV_TYPE_GCS, ml.MAV_AUTOPILOT_INVALID, 0, 0, ml.MAV_STATE_ACTIVE)

    def command(self, cmd: int, *params: float, timeout: float = 10.0) -> tuple[int | None, list[str]]:
        """COMMAND_LONG; the ACK's result and the STATUSTEXTs that came with it."""
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        n0 = len(self.texts)
        self.c.mav.command_long_send(self.target[0], self.target[1], cmd, 0, *p)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.recv("COMMAND_ACK", end - time.monotonic())
            if m is not None and m.command == cmd:
                self.recv("STATUSTEXT", 0.3)  # a refusal's reason follows its ACK
                return m.result, self.texts[n0:]
        return None, self.texts[n0:]

    def params(self, timeout: float = 20.0) -> dict[str, float]:
        self.c.mav.param_request_list_send(*self.target)
        got: dict[str, float] = {}
        count = None
        end = time.monotonic() + timeout
        while time.monotonic() < end and (count is None or len(got) < count):
            m = self.recv("PARAM_VALUE", end - time.monotonic())
            if m is not None:
                got[m.param_id] = m.param_value
                count = m.param_count
        return got

    def set_param(self, name: str, value: float, timeout: float = 10.0) -> tuple[float | None, list[str]]:
        n0 = len(self.texts)
        self.c.mav.param_set_send(self.target[0], self.target[1], name.encode(), value,
                                  ml.MAV_PARAM_TYPE_REAL32)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.recv("PARAM_VALUE", end - time.monotonic())
            if m is not None and m.param_id == name:
                self.recv("STATUSTEXT", 0.2)
                return float(m.param_value), self.texts[n0:]
        return None, self.texts[n0:]

    def wait_mode(self, custom_mode: int, timeout: float = 60.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.recv("HEARTBEAT", end - time.monotonic())
            if m is not None and m.get_srcComponent() == self.target[1] and m.custom_mode == custom_mode:
                return True
        return False

    def wait_time(self, t_s: float, timeout: float = 120.0) -> list[Any]:
        """LOCAL_POSITION_NED messages until the vehicle's clock reaches t_s."""
        out = []
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.recv("LOCAL_POSITION_NED", end - time.monotonic())
            if m is None:
                continue
            out.append(m)
            if m.time_boot_ms >= t_s * 1000:
                break
        return out

    def goto_ned(self, n: float, e: float, d: float) -> None:
        mask = 0x0DF8  # position only (velocity, acceleration, yaw, yaw rate ignored)
        self.c.mav.set_position_target_local_ned_send(0, self.target[0], self.target[1],
                                                      ml.MAV_FRAME_LOCAL_NED, mask, n, e, d, 0, 0, 0, 0, 0, 0,
                                                      0, 0)
