"""`quadsitl-fw`: the MC9S12XDP512 as a process, the firmware end of the lockstep (design.md).

It finds the sim at 127.0.0.1:9002 (+10 per instance), answers its frames, and reboots when the sim
restarts (time going backwards, or a new run number). An error inside the firmware is logged and
reboots it; the process keeps serving. SIGINT or SIGTERM stop it cleanly.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
from collections.abc import Sequence
from typing import Any

from autopilot.params import DEFAULT_PRESET, PRESETS, preset
from firmware_model.estimator import EstimatorParams
from firmware_model.firmware import Firmware, FirmwareConfig
from harness.frames import ActuatorFrame, SensorFrame
from harness.options import HARNESS_PORT, fraction, instance, nonneg, port
from harness.udp import UdpFirmwareEnd

log = logging.getLogger("quadsitl-fw")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="quadsitl-fw", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--instance", type=instance, default=0, help="shifts every port by 10 per instance")
    ap.add_argument("--sim-port", type=int, default=None, help="the sim's lockstep port (default 9002)")
    ap.add_argument("--preset", choices=sorted(PRESETS), default=DEFAULT_PRESET)
    ap.add_argument("--adapt", choices=("alt", "emod"), default="alt")
    ap.add_argument("--nu", type=nonneg, default=None, help="e-modification gain")
    ap.add_argument("--arith", choices=("fixed", "float"), default="fixed")
    ap.add_argument("--boot", type=nonneg, default=2.0, help="gyro calibration time at boot, s")
    ap.add_argument("--fix-latency-ms", type=nonneg, default=20.0,
                    help="age of the position fix the estimator compensates (0 for ideal sensors)")
    ap.add_argument("--harness-loss", type=fraction, default=0.0, help="drop this fraction of answers sent")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    return ap


def config_from(a: argparse.Namespace) -> FirmwareConfig:
    over: dict[str, object] = {"adapt": a.adapt}
    if a.nu is not None:
        over["nu"] = a.nu
    est = EstimatorParams(fix_latency_s=a.fix_latency_ms / 1e3, calib_s=a.boot)
    return FirmwareConfig(controller=preset(a.preset).with_(**over), arith=a.arith, estimator=est)


class FirmwareHost:
    """Holds the running firmware and reboots it: on a sim restart, or after an error inside it."""

    def __init__(self, cfg: FirmwareConfig) -> None:
        self.cfg = cfg
        self.fw = Firmware(cfg)
        self.boots = 1

    def reboot(self, why: str) -> None:
        log.warning("%s: rebooting the firmware", why)
        self.fw = Firmware(self.cfg)
        self.boots += 1

    def on_frame(self, frame: SensorFrame) -> ActuatorFrame:
        try:
            return self.fw.on_frame(frame)
        except Exception as e:  # a firmware fault must not take the process down: reboot, as a watchdog would
            log.exception("firmware fault at %d us", frame.time_us)
            self.reboot(f"fault ({type(e).__name__}: {e})")
            return self.fw.on_frame(frame)


def main(argv: Sequence[str] | None = None) -> int:
    a = build_parser().parse_args(argv)
    logging.basicConfig(level=a.log_level, format="%(asctime)s quadsitl-fw %(levelname)s %(message)s",
                        stream=sys.stderr)
    try:
        host = FirmwareHost(config_from(a))
    except ValueError as e:
        log.error("%s", e)
        return 2
    sport = a.sim_port if a.sim_port is not None else port(HARNESS_PORT, a.instance)
    end = UdpFirmwareEnd(host.on_frame, "127.0.0.1", sport, loss=a.harness_loss, seed=a.seed + 202)
    end.on_restart = host.reboot
    stopping = [False]

    def on_signal(signum: int, _frame: Any) -> None:
        stopping[0] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    print(f"quadsitl-fw: lockstep client of udp 127.0.0.1:{sport} from udp 127.0.0.1:"
          f"{end.sock.getsockname()[1]}", flush=True)
    while not stopping[0]:
        end.poll(0.2)
    end.close()
    st = end.stats
    log.info("stopped: %d frames answered, %d repeats answered from the cache, %d sim restarts", st.frames,
             st.duplicates, st.restarts)
    return 0


if __name__ == "__main__":
    sys.exit(main())
