"""What the flight state machine does about a fault (`firmware_model.app.failsafe` finds them, once a tick):
a failed gyro or accelerometer and a low battery land, or disarm on the ground (FS_IMU_ACT,
BATT_FS_LOW_ACT); a lost position fix holds on the estimator for FS_FIX_HOLD, then lands (FS_FIX_ACT);
the ground station silent for the GCS failsafe's timeout flies home and holds there; offboard without a
setpoint for COM_OF_LOSS_T holds. Each is said as a critical STATUSTEXT."""

from __future__ import annotations

import math

from firmware_model.app.flight.vehicle import AIRBORNE, TAKES_SETPOINTS, Vehicle
from mavdialect.wire import FlightState


class Failsafes:
    """The reactions, and the ground station's silence they time."""

    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self.gcs_silent_s: float | None = None  # since the ground station's last HEARTBEAT (None: never)
        self.gcs_acted = False  # the GCS failsafe has acted in this silence

    def gcs_seen(self) -> None:
        """A ground station's HEARTBEAT came."""
        v = self.vehicle
        if self.gcs_silent_s is not None and self.gcs_silent_s > v.params.gcs_timeout_s:
            v.say(f"GCS back after {self.gcs_silent_s:.1f} s")
        self.gcs_silent_s = 0.0
        self.gcs_acted = False

    def fault(self, kind: str, text: str) -> None:
        """A fault the monitor found: said, and acted on per FS_IMU_ACT, FS_FIX_ACT or BATT_FS_LOW_ACT."""
        v, p = self.vehicle, self.vehicle.params
        v.alerts.append(text)
        act = p.fix_act if kind == "fix" else p.batt_act if kind == "battery" else p.imu_act
        if not act:
            return
        if v.on_ground:  # on the ground, rotors idling (armed, or offboard before it rises): stop them
            v.switch(FlightState.DISARMED)
            v.alerts.append("failsafe: disarmed")
        elif v.state == FlightState.TAKEOFF or v.state in AIRBORNE:
            if kind == "fix":  # hold where it is (a takeoff stops climbing there, a mission there), then land
                if v.state == FlightState.TAKEOFF:
                    v.target_z = v.sp[2]
                v.switch(FlightState.HOVER)
                v.vel, v.goal, v.att, v.returning = None, None, None, False
                v.fix_hold = p.fix_hold_s
                v.alerts.append(f"failsafe: holding on the estimator, landing in {p.fix_hold_s:g} s")
            else:
                v.land()
                v.alerts.append("failsafe: landing")

    def fix_back(self) -> None:
        """The position fix came back: a hold waiting to land holds on."""
        v = self.vehicle
        if v.fix_hold is not None:
            v.fix_hold = None
            v.alerts.append("position fix back: holding")

    def tick(self) -> None:
        """One control period, before the state's: the GCS silence, the fix failsafe's hold, offboard's
        stream."""
        self._gcs()
        v, p = self.vehicle, self.vehicle.params
        if v.fix_hold is not None and v.state == FlightState.HOVER:
            v.fix_hold -= v.dt
            if v.fix_hold <= 0.0:
                v.fix_hold = None
                v.land()
                v.alerts.append("failsafe: no position fix: landing")
        if v.state == FlightState.OFFBOARD and (v.setpoint_age or 0.0) > p.offboard_loss_s:
            ground = v.on_ground  # the stream stopped: hold where the setpoint is, or stay on the ground
            v.switch(FlightState.ARMED if ground else FlightState.HOVER)
            v.vel = v.goal = None
            v.alerts.append(f"offboard: no setpoint for {p.offboard_loss_s:g} s: "
                            + ("on the ground" if ground else "holding"))

    def _gcs(self) -> None:
        if self.gcs_silent_s is None:
            return
        v, p = self.vehicle, self.vehicle.params
        self.gcs_silent_s += v.dt
        guided = v.state in TAKES_SETPOINTS or v.state == FlightState.ORBIT  # what the GCS flies
        if (p.gcs_failsafe and guided and not v.on_ground and not v.returning
                and not self.gcs_acted and self.gcs_silent_s > p.gcs_timeout_s):
            self.gcs_acted = True  # once per silence: it acts on entering hover, offboard or an orbit, too
            v.switch(FlightState.HOVER)  # offboard's stream came from the GCS too, an orbit's command
            far = math.hypot(v.sp[0] - v.home[0], v.sp[1] - v.home[1])
            v.vel = v.att = None
            v.goal = None
            v.returning = far > 0.0
            v.say(f"GCS lost for {p.gcs_timeout_s:g} s: "
                  + (f"returning home ({far:.1f} m)" if far > 0.0 else "holding at home"))
