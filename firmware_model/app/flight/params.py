"""The flight state machine's parameters (the vehicle's parameters set them: firmware_model/app/params.py)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FlightParams:
    climb_mps: float = 0.5  # takeoff: height setpoint rate
    descend_mps: float = 0.3  # land: height setpoint rate
    max_alt_m: float = 10.0  # takeoff and setpoints above this are refused
    max_dist_m: float = 20.0  # horizontal setpoints further than this from the takeoff point are refused
    max_speed_mps: float = 2.0  # velocity setpoints
    touchdown_alt_m: float = 0.05  # land: below this estimate, still for touchdown_s, is landed
    touchdown_s: float = 1.0
    # land without a position fix: the height estimate (accelerometers alone) drifts, so the setpoint
    # leads the estimate down by at most land_lead_m, and ground contact lands it: the z accelerometer
    # reading contact_mps2 more than the commanded thrust gives (the ground's reaction), for touchdown_s
    land_lead_m: float = 0.5
    contact_mps2: float = 3.0
    idle_throttle: float = 0.05  # armed on the ground: the rotors turn slowly
    gcs_failsafe: bool = False  # GCS silent for gcs_timeout_s while hovering: fly home and hold there
    gcs_timeout_s: float = 5.0
    return_mps: float = 0.5  # the failsafe's and return-to-launch's speed home
    offboard_loss_s: float = 1.0  # COM_OF_LOSS_T: offboard without a setpoint this long holds
    # what a failsafe does (firmware_model.app.failsafe detects): 0 only says so, 1 acts
    imu_act: int = 1  # FS_IMU_ACT: a failed gyro or accelerometer lands (disarms on the ground)
    fix_act: int = 1  # FS_FIX_ACT: a lost fix holds on the estimator for fix_hold_s, then lands
    fix_hold_s: float = 5.0  # FS_FIX_HOLD
    batt_act: int = 1  # BATT_FS_LOW_ACT: a low battery lands (disarms on the ground)
