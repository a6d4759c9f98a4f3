"""The AC4490 radio link: the vehicle's radio on the MCU's SCI, the ground radio at the GCS, and the air.

What the model keeps of the AC4490-900 (Laird/Aerocomm) in addressed point-to-point mode:
- Each radio takes bytes from its serial port (57600 baud 8N1, 10 bits a byte) into its 256-byte
  interface buffer, where a packet stays until it is acknowledged or given up. CTS flow control holds
  the vehicle's SCI while the buffer is full (`vehicle_room`), so no byte is lost there: a sender that
  outpaces the link (a lossy or out-of-range link retrying) backs up into the MCU's SCI ring, which drops
  whole messages and counts them. At the ground radio the PC's serial driver buffers what the radio
  cannot take yet (`host_buffer`); a write that does not fit there either is dropped whole and counted
  (`gcs_dropped`). `high_water` is the most a radio's buffer held.
- It sends an RF packet when the buffer holds a full packet (`packet_max`, 80 bytes) or when no byte has
  come for the interface timeout (2 ms).
- RF at 76.8 kbps, `overhead` bytes of preamble, header and CRC a packet. The channel is half-duplex and
  shared by both directions: a packet waits until the air is free.
- Each attempt is lost with probability `loss`. A lost packet is retried (addressed mode, `retries`
  times) after its missing acknowledgement's time; it is dropped after the last.
- A delivered packet leaves the receiving radio after `hop_latency` (the frequency-hopping slot it waits
  for) and goes out its serial port at 57600 baud.
- Range: within 80% of `range_m` of the ground radio (at the takeoff point) the loss is `loss`; it grows
  linearly to every attempt lost at `range_m` and beyond, so an aircraft flown out of range loses the link
  both ways and gets it back as it returns. The distance is the firmware's position estimate (the model
  lives in the firmware process), within centimetres of the truth. The default range is unlimited.
- `ber`: bit errors the RF CRC does not catch, on the delivered bytes: a corrupted MAVLink frame then
  fails its own CRC at the receiver, as on a real link.
The ground radio reports RADIO_STATUS at 1 Hz as SiK radios do (sysid 51, compid 68): rssi and remrssi
from the loss, txbuf the free percentage of its buffer, rxerrors the packets lost for good, fixed those
that got through on a retry.

Times are seconds of sim time (the firmware's clock), so the link behaves the same at every sim speed.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from mavdialect import mavlink as ml
from mavdialect.wire import RADIO


@dataclass(frozen=True)
class RadioParams:
    baud: int = 57_600
    rf_bps: float = 76_800.0
    packet_max: int = 80
    interface_timeout_s: float = 0.002
    overhead: int = 12  # bytes of preamble, sync, header and CRC per RF packet
    hop_latency_s: float = 0.004
    buffer: int = 256
    host_buffer: int = 4096  # the ground PC's serial driver, in front of the ground radio's CTS
    loss: float = 0.0
    ber: float = 0.0
    retries: int = 4
    range_m: float = math.inf
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 <= self.loss < 1.0:
            raise ValueError(f"radio loss must be in [0, 1), got {self.loss}")
        if not 0.0 <= self.ber < 0.01:
            raise ValueError(f"radio bit error rate must be in [0, 0.01), got {self.ber}")
        for name in ("baud", "packet_max", "buffer"):
            if getattr(self, name) <= 0:
                raise ValueError(f"radio {name} must be positive")
        if not self.range_m > 0.0:
            raise ValueError(f"radio range must be positive, got {self.range_m}")
        if self.retries < 0 or not math.isfinite(self.hop_latency_s) or self.hop_latency_s < 0:
            raise ValueError("radio retries and hop latency must be >= 0")

    @property
    def byte_s(self) -> float:
        return 10.0 / self.baud

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    def loss_at(self, distance_m: float) -> float:
        """Loss per attempt at this distance from the ground radio."""
        near = 0.8 * self.range_m
        if distance_m <= near:
            return self.loss
        reach = max(0.0, (self.range_m - distance_m) / (self.range_m - near))
        return 1.0 - (1.0 - self.loss) * reach


class _Side:
    """One radio's transmit path: the packet being filled from the serial port, and those formed."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.cur = bytearray()
        self.cur_last = 0.0  # arrival of the last byte in `cur`
        self.packets: deque[tuple[float, bytes]] = deque()  # (ready time, bytes), in order
        self.queued = 0  # bytes in `cur` and `packets`
        self.inflight: deque[tuple[float, int]] = deque()  # (released at, bytes): on the air, unacknowledged
        self.high_water = 0  # most bytes waiting in the interface buffer
        self.sent = 0  # packets delivered
        self.lost = 0  # packets dropped after the last retry
        self.fixed = 0  # packets delivered on a retry
        self.line_free = 0.0  # when the serial line into this radio is free (for bytes given as a burst)

    def close(self, ready: float) -> None:
        self.packets.append((ready, bytes(self.cur)))
        self.cur.clear()


class _Frames:
    """Where MAVLink frames end in a byte stream, so the ground radio injects RADIO_STATUS between frames
    (as SiK firmware does) and never into one that a packet boundary split."""

    def __init__(self) -> None:
        self.left = 0  # bytes of the current frame still to come
        self.head = bytearray()  # the start of a frame whose length is not known yet

    def feed(self, data: bytes) -> bool:
        """True if the stream is at a frame boundary after these bytes."""
        i = 0
        n = len(data)
        while i < n:
            if self.left:
                k = min(self.left, n - i)
                self.left -= k
                i += k
                continue
            if not self.head and data[i] not in (0xFD, 0xFE):
                i += 1  # junk between frames (bit errors): skip
                continue
            self.head.append(data[i])
            i += 1
            h = self.head
            if h[0] == 0xFE and len(h) >= 2:
                self.left, self.head = 8 + h[1] - len(h), bytearray()
            elif h[0] == 0xFD and len(h) >= 3:
                self.left, self.head = 12 + h[1] + (13 if h[2] & 1 else 0) - len(h), bytearray()
        return self.left == 0 and not self.head


class Ac4490:
    """Both radios and the air. Feed bytes with `from_vehicle` / `from_gcs`, then `advance(t)`."""

    def __init__(self, p: RadioParams | None = None) -> None:
        self.p = p or RadioParams()
        self._rng = random.Random(self.p.seed)
        self.up = _Side("vehicle")  # vehicle -> ground
        self.down = _Side("ground")  # ground -> vehicle
        self.air_free = 0.0
        self.air_busy_s = 0.0
        self._out: list[tuple[float, str, bytes]] = []  # (time the last byte is out, to, bytes)
        self.bit_errors = 0
        self.now = 0.0
        self._next_status = 0.0
        self.mav = ml.MAVLink(None, srcSystem=RADIO.sysid, srcComponent=RADIO.compid)
        self._to_gcs = _Frames()
        self._serial_out = {"gcs": 0.0, "vehicle": 0.0}  # when each receiving radio's serial line is free
        self.loss = self.p.loss  # per attempt, at the present distance
        self.gcs_dropped = 0  # GCS writes that found the ground radio's buffer full
        self.distance_m = 0.0
        self._cuts = np.zeros(64, dtype=np.int64)  # `_line_in`'s packet closes: byte index, time
        self._cut_at = np.zeros(64)
        self._due = -math.inf  # `advance` has nothing to do before this time (`_next_due`)

    def set_distance(self, d: float) -> None:
        """The aircraft's distance from the ground radio now."""
        self.distance_m = d
        self.loss = self.p.loss_at(d)

    # ---- serial in
    def _serial_in(self, side: _Side, data: bytes, t_last: float) -> None:
        """Bytes that came over the serial line, the last at t_last, back to back before it. A packet
        closes when it is full or when the interface timeout passes without a byte (`_line_in` times the
        bytes and finds where packets close, compiled: telemetry crosses here byte by byte)."""
        n = len(data)
        if n == 0:
            return
        p = self.p
        if 2 * n > len(self._cuts):  # room for every close these bytes can make (two a byte at most)
            self._cuts = np.zeros(2 * n, dtype=np.int64)
            self._cut_at = np.zeros(2 * n)
        cut, at, state = _line_in(n, p.byte_s, p.interface_timeout_s, p.packet_max, t_last, side.line_free,
                                  len(side.cur), side.cur_last, self._cuts, self._cut_at)
        i = 0
        for k in range(cut):  # the packets that closed: the bytes before each cut complete the open one
            j = int(self._cuts[k])
            side.cur += data[i:j]
            side.close(float(self._cut_at[k]))
            i = j
        side.cur += data[i:]
        side.line_free, side.cur_last = float(at), float(state)
        side.queued += n
        side.high_water = max(side.high_water, side.queued)

    def from_vehicle(self, data: bytes, t_last: float) -> None:
        """What the MCU's SCI put on the line, the last stop bit at t_last."""
        self._serial_in(self.up, data, t_last)
        self._due = -math.inf

    def from_gcs(self, data: bytes, t: float) -> None:
        """What the GCS wrote to the ground radio's serial port at t: it arrives at the baud rate; a write
        the buffer has no room for is dropped whole."""
        if len(data) > self._room(self.down, t, self.p.host_buffer):
            self.gcs_dropped += 1
            return
        self._serial_in(self.down, data, t + len(data) * self.p.byte_s)
        self._due = -math.inf

    # ---- the air
    def _ready(self, side: _Side, t: float) -> tuple[float, bytes] | None:
        """The next packet of this side ready by t, or None."""
        if side.cur and t >= side.cur_last + self.p.interface_timeout_s:
            side.close(side.cur_last + self.p.interface_timeout_s)
        if side.packets and side.packets[0][0] <= t:
            return side.packets[0]
        return None

    def _transmit(self, side: _Side, ready: float, data: bytes, to: str) -> None:
        p = self.p
        side.packets.popleft()
        n = len(data)
        side.queued -= n
        dur = (n + p.overhead) * 8.0 / p.rf_bps
        ack = p.overhead * 8.0 / p.rf_bps + 0.0005  # the acknowledgement's air time and the turnaround
        start = max(ready, self.air_free)
        for attempt in range(p.retries + 1):
            end = start + dur
            self.air_busy_s += dur
            self.air_free = end + ack
            if self._rng.random() >= self.loss:
                side.inflight.append((end + ack, n))
                side.sent += 1
                if attempt:
                    side.fixed += 1
                if p.ber > 0.0:
                    data = self._corrupt(data)
                # out of the receiving radio's serial port, after what it is still sending
                first = max(end + p.hop_latency_s, self._serial_out[to])
                out = first + n * p.byte_s
                self._serial_out[to] = out
                self._out.append((out, to, data))
                return
            start = end + ack  # no acknowledgement: try again
        side.inflight.append((start, n))
        side.lost += 1

    def _room(self, side: _Side, t: float, extra: int = 0) -> int:
        while side.inflight and side.inflight[0][0] <= t:
            side.inflight.popleft()
        return max(0, self.p.buffer + extra - side.queued - sum(n for _, n in side.inflight))

    def vehicle_room(self, t: float) -> int:
        """Free bytes in the vehicle radio's interface buffer at t: CTS for the MCU's SCI."""
        return self._room(self.up, t)

    def _corrupt(self, data: bytes) -> bytes:
        out = bytearray(data)
        for i in range(len(out)):
            for bit in range(8):
                if self._rng.random() < self.p.ber:
                    out[i] ^= 1 << bit
                    self.bit_errors += 1
        return bytes(out)

    def advance(self, t: float) -> tuple[bytes, bytes]:
        """Run the air to t; the bytes delivered by t: (to the GCS, to the vehicle's SCI)."""
        self.now = t
        if t < self._due:  # nothing can happen before then (the firmware asks every 5 ms frame)
            return b"", b""
        while True:
            a, b = self._ready(self.up, t), self._ready(self.down, t)
            if a is None and b is None:
                break
            if b is None or (a is not None and a[0] <= b[0]):
                assert a is not None
                self._transmit(self.up, a[0], a[1], "gcs")
            else:
                self._transmit(self.down, b[0], b[1], "vehicle")
        gcs, veh = bytearray(), bytearray()
        keep = []
        for item in self._out:
            if item[0] <= t:
                (gcs if item[1] == "gcs" else veh).extend(item[2])
            else:
                keep.append(item)
        self._out = keep
        boundary = self._to_gcs.feed(bytes(gcs))
        if t >= self._next_status and boundary:
            self._next_status = t + 1.0
            gcs.extend(self.radio_status().pack(self.mav))
        self._due = self._next_due()
        return bytes(gcs), bytes(veh)

    def _next_due(self) -> float:
        """The earliest time `advance` can have something to do, with no new bytes coming in: a packet
        timing out or ready, a delivery, the status report."""
        due = self._next_status
        for side in (self.up, self.down):
            if side.cur:
                due = min(due, side.cur_last + self.p.interface_timeout_s)
            if side.packets:
                due = min(due, side.packets[0][0])
        for item in self._out:
            due = min(due, item[0])
        return due

    def radio_status(self) -> ml.MAVLink_radio_status_message:
        rssi = max(0, min(254, round(200 * (1.0 - self.loss))))
        free = max(0, 100 * (self.p.buffer - self.down.queued) // self.p.buffer)
        lost = (self.up.lost + self.down.lost) & 0xFFFF
        fixed = (self.up.fixed + self.down.fixed) & 0xFFFF
        return ml.MAVLink_radio_status_message(rssi, rssi, free, 30, 30, lost, fixed)

    def stats(self) -> dict[str, float]:
        return {"up_sent": self.up.sent, "up_lost": self.up.lost, "up_fixed": self.up.fixed,
                "up_high_water": self.up.high_water, "down_sent": self.down.sent, "down_lost": self.down.lost,
                "down_fixed": self.down.fixed, "down_high_water": self.down.high_water,
                "bit_errors": self.bit_errors, "air_busy_s": self.air_busy_s, "gcs_dropped": self.gcs_dropped}


@njit(cache=True)
def _line_in(n: int, bt: float, timeout: float, pm: int, t_last: float, line_free: float, cur_len: int,
             cur_last: float, cuts: np.ndarray, cut_at: np.ndarray) -> tuple[int, float, float]:
    """n bytes over a serial line, the last at t_last, each a byte time bt after the previous one at the
    earliest: byte i arrives at max(t_last - (n - 1 - i) bt, the line free + bt). The open packet (cur_len
    bytes, its last at cur_last) closes before a byte that comes more than `timeout` after it (at its
    last byte + timeout), and as its pm-th byte arrives (then). Returns (closes, the line free, the last
    byte's time); close k is before byte cuts[k] at cut_at[k]. A byte closes at most two packets (the
    timed-out one before it, the full one it ends), so cuts holds 2 n."""
    m = 0
    for i in range(n):
        t = t_last - (n - 1 - i) * bt
        lf = line_free + bt
        if lf > t:
            t = lf
        line_free = t
        if cur_len and t - cur_last > timeout:
            cuts[m] = i
            cut_at[m] = cur_last + timeout
            m += 1
            cur_len = 0
        cur_len += 1
        cur_last = t
        if cur_len == pm:
            cuts[m] = i + 1
            cut_at[m] = t
            m += 1
            cur_len = 0
    return m, line_free, cur_last
