"""Packets lost, from MAVLink sequence numbers that wrap at 256.

A gap in the sequence is a count of lost packets modulo 256: an outage of more than 255 packets (about
5 s of the vehicle's telemetry) would be undercounted. The vehicle's clock across the gap tells how many
packets it should have sent at the rate it had just before; the count taken is the one that agrees with
the sequence numbers (modulo 256) and comes nearest that estimate.
"""

from __future__ import annotations

import math


class LossCounter:
    def __init__(self) -> None:
        self.received = 0
        self.lost = 0
        self._seq: int | None = None
        self._t = math.nan  # vehicle time of the last timed message
        self._since = 0  # packets (received and lost) since then
        self._rate_n = 0  # packets over gap-free stretches, and their time: the telemetry rate
        self._rate_t = 0.0
        self._gap = False

    @property
    def rate(self) -> float | None:
        return self._rate_n / self._rate_t if self._rate_t >= 1.0 else None

    def feed(self, seq: int, t: float | None = None) -> int:
        """A packet with this sequence number (and, if it has one, the vehicle's time on it, s);
        the packets lost just before it."""
        lost = 0 if self._seq is None else (seq - self._seq - 1) % 256
        self._seq = seq
        self.received += 1
        self._since += 1 + lost
        self._gap |= lost > 0
        if t is not None:
            dt = t - self._t  # NaN at the first
            rate = self.rate
            if dt > 0 and rate is not None and dt > 200 / rate:  # long enough for the count to wrap
                lost += 256 * max(0, round((rate * dt - self._since) / 256))
            elif dt > 0 and not self._gap:
                self._rate_n += self._since
                self._rate_t += dt
            if dt != 0:  # a new instant (or the first, or a reboot's clock): the next stretch starts
                self._t, self._since, self._gap = t, 0, False
        self.lost += lost
        return lost
