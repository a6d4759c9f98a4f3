"""The ground station: its MAVLink links to the vehicle and to the sim's bench (the shell comes next)."""

from groundstation.link import Link, Reply

__all__ = ["Link", "Reply"]
