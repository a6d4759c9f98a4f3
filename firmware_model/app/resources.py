"""RAM of the MC9S12XDP512 (32 KB) and what the firmware keeps in it.

Counted item by item as the firmware lays it out: per CMAC slot a w and a p of the weights' storage word
(32 or 16 bits), a 16-bit cell tag and one bit of the "shared" map; per layer the activated slot and its
Gamma; the estimator's state and position history; the controller's signals; the ATD accumulators; the
SCI buffers to the radio (on the TX side, the SCI's ring and the vehicle link's queue of asked-for
messages in front of it: firmware_model/app/link/out.py); MAVLink's packet buffers and the parameter
table; a stack reserve. Constants and tables live in flash (512 KB).
"""

from __future__ import annotations

from autopilot.params import ControllerParams
from firmware_model.app.estimator import N_STATE

SCI_TX_BYTES = 512  # the TX ring and the link's queue (out.QUEUE_BYTES) share it: the host splits it
SCI_RX_BYTES = 256
MAVLINK_BUFFERS = 2 * 280  # one frame being parsed, one being built (MAVLink 2's largest is 280 bytes)
PARAM_TABLE = 96 * 4  # float values of the parameters; names are in flash
STACK = 1536


def ram_budget(cp: ControllerParams, weight_bits: int = 32) -> dict[str, int]:
    """Bytes of RAM per item for a controller configuration and weight word, and their total."""
    per_slot_bits = 2 * weight_bits + 16 + 1
    cmac = 4 * (cp.hash_size * per_slot_bits + 7) // 8 + 4 * cp.layers * (2 + 2)
    items = {
        "cmac": cmac,
        "per_slot_bits": per_slot_bits,
        "estimator": 4 * N_STATE,
        "controller_signals": 4 * (6 * 2 + 4 * 4 + 12) + 2 * 12,
        "atd": 2 * 16 + 2 * 10,
        "sci_tx": SCI_TX_BYTES,
        "sci_rx": SCI_RX_BYTES,
        "mavlink": MAVLINK_BUFFERS,
        "params": PARAM_TABLE,
        "stack": STACK,
    }
    items["total"] = sum(v for k, v in items.items() if k != "per_slot_bits")
    return items
