"""The tests' ground station: the project's `groundstation.Link` with a few waits the tests need."""

from __future__ import annotations

import time
from typing import Any

from groundstation.link import Link
from mavdialect import mavlink as ml


class Gcs(Link):
    def __init__(self, url: str, target: tuple[int, int] = (1, 1)) -> None:
        super().__init__(url, target)

    def recv(self, types: list[str] | str | None = None, timeout: float = 10.0) -> Any:
        """The next message of these types (everything seen on the way is noted)."""
        if types is None:
            end = time.monotonic() + timeout
            while time.monotonic() < end:
                m = self.c.recv_match(blocking=True, timeout=min(0.5, max(0.01, end - time.monotonic())))
                if m is not None and m.get_type() != "BAD_DATA":
                    self._note(m)
                    return m
            return None
        return self.pump(timeout, types)

    def wait_heartbeat(self, timeout: float = 30.0) -> Any:
        return self.recv("HEARTBEAT", timeout)

    def command(self, cmd: int, *params: float, timeout: float = 10.0,  # type: ignore[override]
                retries: int = 0) -> tuple[int | None, list[str]]:
        r = super().command(cmd, *params, timeout=timeout, retries=retries)
        return r.result, r.texts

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
