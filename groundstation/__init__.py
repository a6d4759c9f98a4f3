"""The ground station, `quadsitl-gcs`: the MAVLink links to the vehicle and to the sim's bench, the shell
and its commands, the tlogs and their plots."""

from groundstation.link import Link, Reply

__all__ = ["Link", "Reply"]
