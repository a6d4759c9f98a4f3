"""The MC9S12XDP512's fixed facts that several peripherals and the firmware share.

The bus clock drives the CPU (its cycles are what the controller's primitives charge and what a 20 ms tick
can spend), the PIT, the PWM and the SCI's baud divider; the chip has 32 KB of RAM.
"""

from __future__ import annotations

BUS_HZ = 40_000_000  # the bus clock: the S12XD family's highest, as the flight computer runs it
RAM_BYTES = 32 * 1024
