"""The flight state machine's parameters (the vehicle's parameters set them: firmware_model/app/params.py)."""

from __future__ import annotations

from dataclasses import dataclass

# the fastest this airframe flies under the paper's controller (measured, docs/envelope.md): at 12 m/s
# the outer loop's tilt is at its 30 deg clip and 100 m legs are flown clean at 25 m and 50 m in the
# paper's disturbance; at 15 m/s it overshoots its speed, at 20 m/s it is lost. A speed asked above it
# (a velocity setpoint, a mission's DO_CHANGE_SPEED) is flown at it and said, as PX4 caps at
# MPC_XY_VEL_MAX (also 12 m/s)
TOP_SPEED_MPS = 12.0
# the fastest climb or descent a velocity setpoint flies (capped and said likewise): PX4's
# MPC_Z_VEL_MAX_UP; 5 m/s is flown clean, at 12 m/s up the climb tilts the airframe 28 deg, down it is lost
TOP_VZ_MPS = 3.0
# what the aircraft can reach at all, fence or none (the tops of FENCE_RADIUS and FENCE_ALT_MAX): a battery
# of minutes at the top speed flies a few km, and Q15.16 positions hold +-32 km; a setpoint or a mission
# item past these is refused, not flown
REACH_M = 10_000.0  # from the takeoff point
CEILING_M = 1_000.0  # above it


@dataclass(frozen=True)
class FlightParams:
    climb_mps: float = 0.5  # takeoff: height setpoint rate
    descend_mps: float = 0.3  # land: height setpoint rate
    fence: bool = False  # FENCE_ENABLE: the fence (max_alt_m, max_dist_m, the fence items' zones) kept to
    fence_action: int = 1  # FENCE_ACTION: a breach 0 is said, 1 returns (lands if it cannot)
    max_alt_m: float = 10.0  # the fence on: takeoff and setpoints above this are refused
    takeoff_alt_m: float = 2.5  # MIS_TAKEOFF_ALT: a takeoff command without an altitude climbs to this
    max_dist_m: float = 20.0  # the fence on: horizontal setpoints further from the takeoff point refused
    max_speed_mps: float = 2.0  # WPNAV_SPEED: a goto's and a mission's speed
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
    hover_thrust: float = 0.5  # MPC_THR_HOVER: an attitude setpoint's thrust at this holds the height
    offboard_loss_s: float = 1.0  # COM_OF_LOSS_T: offboard without a setpoint this long holds
    # what a failsafe does (firmware_model.app.failsafe detects): 0 only says so, 1 acts
    imu_act: int = 1  # FS_IMU_ACT: a failed gyro or accelerometer lands (disarms on the ground)
    fix_act: int = 1  # FS_FIX_ACT: a lost fix holds on the estimator for fix_hold_s, then lands
    fix_hold_s: float = 5.0  # FS_FIX_HOLD
    batt_act: int = 1  # BATT_FS_LOW_ACT: a low battery lands (disarms on the ground)
