"""quadsitl's MAVLink: the project dialect (generated from quadsitl.xml) and the NED conventions on the wire.

Every process talks MAVLink 2 through `connect`, which puts pymavlink's mavutil on this dialect, so
common.xml messages and the project's own parse alike.
"""

from __future__ import annotations

from typing import Any

from pymavlink import mavutil

from mavdialect import quadsitl as mavlink

__all__ = ["connect", "mavlink", "use"]


def use() -> None:
    """Make mavutil build its connections with this dialect (MAVLink 2)."""
    mavutil.mavlink = mavlink
    mavutil.current_dialect = mavlink.DIALECT


def connect(url: str, source_system: int, source_component: int, **kw: Any) -> Any:
    """A mavutil connection (any connection string: udpin:, udpout:, tcp:, a serial device) on the dialect."""
    use()
    return mavutil.mavlink_connection(url, source_system=source_system, source_component=source_component,
                                      **kw)
