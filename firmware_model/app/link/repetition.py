"""How the link recognises a message sent again (a command's retransmission, a setpoint streamed into
the same refusal): field by field, with NaN, a "leave as is" field as ground stations send it, the same
as NaN."""

from __future__ import annotations


def same(v: float) -> float | str:
    """A field as a repetition is compared."""
    return "nan" if v != v else v
