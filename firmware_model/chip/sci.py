"""The SCI port into the AC4490 radio: 57600 baud 8N1 behind finite software ring buffers.

Transmit: the firmware queues whole messages into a software ring (default 512 bytes); the TX interrupt
moves one byte at a time into the SCI data register, which puts it on the line. A message that does not
fit the ring is dropped whole and counted, never queued without bound, so telemetry cannot eat the RAM
or delay the control loop. Each byte is 10 bit times (start, 8 data, stop); bytes leave back to back from
the moment the line became busy, timed in integer arithmetic so no rounding builds up. The byte on the
line sits in the data register, not in the ring (the TDR/shift-register pipeline is modelled as that one
byte: it changes neither throughput nor, beyond one byte, capacity).

With `cts` (the radio's room, its CTS line) the line stops while the radio is full and goes on from
the moment it has room again; the ring then fills and drops, as above.

Receive: bytes from the radio go into a finite ring (default 256 bytes); bytes arriving with the ring
full are lost and counted as overruns, as a real RX interrupt that finds no room would drop them.

The baud rate is the nominal one. The chip's divider SBR = round(bus / (16 baud)) = 43 at 40 MHz gives
58140 baud, 0.9 % fast, well inside the 8N1 receiver tolerance; `sbr` and `baud_error` report it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from firmware_model.chip.mcu import BUS_HZ

BAUD = 57_600
BITS_PER_BYTE = 10  # 8N1
TX_RING = 512
RX_RING = 256
_INDEX_BYTES = 8  # head and tail, one 16-bit word each, for both rings


@dataclass
class Sci:
    """SCI0 with its TX and RX rings; times are integer microseconds of firmware time."""

    baud: int = BAUD
    tx_ring: int = TX_RING
    rx_ring: int = RX_RING
    bus_hz: int = BUS_HZ
    cts: Callable[[int], int] | None = field(default=None, repr=False)  # room the far device has at t_us
    messages_sent: int = field(default=0, init=False)
    messages_dropped: int = field(default=0, init=False)
    bytes_dropped: int = field(default=0, init=False)
    bytes_sent: int = field(default=0, init=False)  # bytes whose stop bit has left the line
    high_water: int = field(default=0, init=False)  # most bytes ever waiting in the TX ring
    rx_bytes: int = field(default=0, init=False)
    rx_overruns: int = field(default=0, init=False)
    rx_high_water: int = field(default=0, init=False)
    _tx: bytearray = field(default_factory=bytearray, init=False, repr=False)  # head on the line
    _out: bytearray = field(default_factory=bytearray, init=False, repr=False)  # sent, not yet drained
    _t0: int | None = field(default=None, init=False, repr=False)  # when the line became busy
    _done: int = field(default=0, init=False, repr=False)  # bytes finished since _t0
    _now: int = field(default=0, init=False, repr=False)
    _rx: bytearray = field(default_factory=bytearray, init=False, repr=False)
    _rx_now: int = field(default=0, init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("baud", "tx_ring", "rx_ring", "bus_hz"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")

    # --- transmit ---------------------------------------------------------------------------------------

    @property
    def byte_time_s(self) -> float:
        return BITS_PER_BYTE / self.baud

    def _advance(self, t_us: int) -> None:
        if t_us < self._now:
            raise ValueError(f"SCI time went backwards ({t_us} us < {self._now} us)")
        self._now = t_us
        if self._t0 is None:
            return
        finished = (t_us - self._t0) * self.baud // (BITS_PER_BYTE * 1_000_000)
        k = min(finished - self._done, len(self._tx))
        stalled = False
        if self.cts is not None:  # CTS: no more than the radio can take (less what it has not been given)
            room = max(0, self.cts(t_us) - len(self._out))
            stalled, k = k > room, min(k, room)
        if k > 0:
            self._out += self._tx[:k]
            del self._tx[:k]
            self._done += k
            self.bytes_sent += k
        if not self._tx:
            self._t0, self._done = None, 0
        elif stalled:  # the line waited for CTS: it goes on from now
            self._t0, self._done = t_us, 0

    def _ring_used(self) -> int:
        return max(len(self._tx) - 1, 0)  # the head byte is in the data register

    def tx_free(self, t_us: int) -> int:
        """Room in the TX ring at t_us."""
        self._advance(t_us)
        return self.tx_ring - self._ring_used()

    def send(self, msg: bytes, t_us: int) -> bool:
        """Queue a whole message if it fits the ring at t_us; otherwise drop it, count it, return False."""
        self._advance(t_us)
        if len(msg) > self.tx_ring - self._ring_used():
            self.messages_dropped += 1
            self.bytes_dropped += len(msg)
            return False
        if msg:
            if self._t0 is None:
                self._t0, self._done = t_us, 0
            self._tx += msg
            self.high_water = max(self.high_water, self._ring_used())
        self.messages_sent += 1
        return True

    def drain(self, t_us: int) -> bytes:
        """The bytes whose stop bit has left the line by t_us and were not drained before."""
        self._advance(t_us)
        out = bytes(self._out)
        self._out.clear()
        return out

    def idle_at_us(self) -> int | None:
        """When the last queued byte will have left (ceiling us), or None if the line is idle."""
        if self._t0 is None:
            return None
        n = self._done + len(self._tx)
        return self._t0 + -(-n * BITS_PER_BYTE * 1_000_000 // self.baud)

    @property
    def tx_queued(self) -> int:
        """Bytes on the line or waiting (as of the last call)."""
        return len(self._tx)

    # --- receive ----------------------------------------------------------------------------------------

    def receive(self, data: bytes, t_us: int) -> int:
        """Bytes from the radio at t_us into the RX ring; those that find it full are lost. Returns the
        number kept."""
        if t_us < self._rx_now:
            raise ValueError(f"SCI receive time went backwards ({t_us} us < {self._rx_now} us)")
        self._rx_now = t_us
        kept = min(len(data), self.rx_ring - len(self._rx))
        self._rx += data[:kept]
        self.rx_bytes += kept
        self.rx_overruns += len(data) - kept
        self.rx_high_water = max(self.rx_high_water, len(self._rx))
        return kept

    def read(self, n: int | None = None) -> bytes:
        """Take up to n bytes (all if None) from the RX ring."""
        k = len(self._rx) if n is None else max(0, min(n, len(self._rx)))
        out = bytes(self._rx[:k])
        del self._rx[:k]
        return out

    # --- chip facts -------------------------------------------------------------------------------------

    @property
    def ram_bytes(self) -> int:
        """RAM the two rings take on the chip: their buffers plus a 16-bit head and tail each."""
        return self.tx_ring + self.rx_ring + _INDEX_BYTES

    @property
    def sbr(self) -> int:
        """The SCIBD divider the firmware would load for this baud rate."""
        return max(1, round(self.bus_hz / (16 * self.baud)))

    @property
    def baud_error(self) -> float:
        """Relative error of the chip's actual baud rate against the nominal one."""
        return self.bus_hz / (16 * self.sbr) / self.baud - 1.0
