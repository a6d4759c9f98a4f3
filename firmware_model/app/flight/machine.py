"""The flight state machine: what the firmware does with its controller, and what commands it takes when.

    boot -> disarmed -> armed -> takeoff -> hover (position or velocity setpoints) -> land -> disarmed
                                            hover <-> offboard (a setpoint stream), mission, orbit,
                                                      rtl -> land

Pure logic on the estimator's state (paper frame, Z0 up), run once per 50 Hz tick: the failsafes first,
then the handler of the state (`firmware_model.app.flight.modes`, a table keyed by the state). The
vehicle link turns MAVLink commands into calls here and the answers (a MAV_RESULT and the reason) into
COMMAND_ACK and STATUSTEXT. Takeoff and landing move the height setpoint at a bounded rate, so the paper's
controller, designed for hover, is never handed a step it was not designed for.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from firmware_model.app.flight.answers import Answer, Refusal
from firmware_model.app.flight.failsafes import Failsafes
from firmware_model.app.flight.guidance import FLOOR_M, Guidance, thrust_climb
from firmware_model.app.flight.limits import (
    attitude_refused,
    breach,
    position_refused,
    setpoint_refused,
    velocity_capped,
    velocity_refused,
)
from firmware_model.app.flight.modes import MODES, Estimate, Mode
from firmware_model.app.flight.modes import mission as mission_mode
from firmware_model.app.flight.modes.offboard import LIFT_M
from firmware_model.app.flight.modes.orbit import Orbit
from firmware_model.app.flight.modes.rtl import destination
from firmware_model.app.flight.params import CEILING_M, FlightParams
from firmware_model.app.flight.vehicle import AIRBORNE, TAKES_SETPOINTS
from firmware_model.app.mission import MissionRun, Progress, Step, Zone
from mavdialect.wire import FlightState, Result


class Flight(Guidance):
    """The state, the setpoint (paper frame) and the rules; `tick` once per control period."""

    def __init__(self, dt: float, params: FlightParams | None = None, autostart: bool = False) -> None:
        super().__init__(dt, params or FlightParams())
        self.autostart = autostart  # the paper's runs: flying from the end of the boot calibration
        self.state: FlightState = FlightState.BOOT
        self.target_z = 0.0
        self._home = (0.0, 0.0)
        self.returning = False  # the GCS failsafe is flying home
        self.alerts: list[str] = []  # STATUSTEXT too, critical: the failsafes
        self._faults: dict[str, str] = {}  # the monitor's faults now: arming waits
        self.fix_hold: float | None = None  # seconds left holding without a fix before landing
        self.setpoint_age: float | None = None  # s since a position or velocity setpoint was taken
        self.grounded = False  # offboard on the ground: armed, rotors idling, until the stream lifts it
        self.lifting = False  # offboard rising from the ground (a takeoff's, for the landed state)
        self.settling = False  # offboard coming down onto the ground (a landing's: against it at the end)
        self._kept_said = False  # armed: a setpoint kept for offboard has been said
        self._zones: tuple[Zone, ...] = ()  # the geofence's zones (fence items), besides FENCE_RADIUS
        self.breached = ""  # why the aircraft is outside the fence now, said once ("": inside, or no fence)
        self.capped = ""  # the last velocity setpoint's cap, said once while it lasts
        self._rally: tuple[tuple[float, float], ...] = ()  # where a return may go instead of home
        self.rtl_to = (0.0, 0.0)
        self.mission = MissionRun()
        self._failsafes = Failsafes(self)
        self._modes: dict[FlightState, Mode] = {state: mode(self) for state, mode in MODES.items()}

    # ---- what the vehicle link and the firmware read and set
    @property
    def home(self) -> tuple[float, float]:
        """The takeoff point, x and y: where the boot calibration ended (FENCE_RADIUS is about it)."""
        return self._home

    @property
    def zones(self) -> tuple[Zone, ...]:
        """The geofence's zones (the fence items), besides FENCE_RADIUS: none with FENCE_ENABLE 0 (the
        items stay stored, as ArduPilot keeps a fence it does not enforce)."""
        return self._zones if self._params.fence else ()

    def set_fence(self, zones: Sequence[Zone]) -> None:
        """The geofence's zones, as the fence list stored now gives them."""
        self._zones = tuple(zones)

    @property
    def rally(self) -> tuple[tuple[float, float], ...]:
        """The rally points (x, y): a return goes to the nearest of them and home."""
        return self._rally

    def set_rally(self, points: Sequence[tuple[float, float]]) -> None:
        """The rally points, as the rally list stored now gives them."""
        self._rally = tuple(points)

    @property
    def faults(self) -> dict[str, str]:
        """The sensor and battery monitor's faults now (firmware_model.app.failsafe): arming waits."""
        return self._faults

    def use_faults(self, faults: dict[str, str]) -> None:
        """Read the monitor's faults from its own dict, as it changes them."""
        self._faults = faults

    @property
    def mission_progress(self) -> Progress:
        """The mission's current item (its seq; the count once complete), its count and whether it has been
        flown since it was stored."""
        return self.mission.progress

    def take_reached(self) -> list[int]:
        """The mission items reached since last asked (MISSION_ITEM_REACHED)."""
        return self.mission.take_reached()

    def take_actions(self) -> list[tuple[int, float, float]]:
        """The mission's commands due since last asked (command, param1, param2): the vehicle link does
        them."""
        return self.mission.take_actions()

    @property
    def armed(self) -> bool:
        return self.state not in (FlightState.BOOT, FlightState.DISARMED)

    @property
    def controller_on(self) -> bool:
        return (self.state in (FlightState.TAKEOFF, FlightState.LAND) or self.state in AIRBORNE) \
            and not self.grounded

    @property
    def on_ground(self) -> bool:
        """Armed on the ground, the controller off: armed, or offboard before the stream lifts it."""
        return self.state == FlightState.ARMED or (self.state == FlightState.OFFBOARD and self.grounded)

    @property
    def name(self) -> str:
        return self.state.label

    @property
    def airborne(self) -> bool:
        """In the air on the controller's hover (not climbing from the ground: a mission's takeoff, or
        offboard's rising from it or coming down onto it)."""
        climbing = self.state == FlightState.MISSION and self.mission.climbing
        near = self.grounded or self.lifting or self.settling  # offboard's ground
        return self.state in AIRBORNE and not climbing and not near

    # ---- the transitions
    def switch(self, state: FlightState) -> None:
        """To `state`: the handler of the state left exits, the new one enters."""
        if state != self.state:
            self._modes[self.state].exit()
            if state not in TAKES_SETPOINTS:  # an attitude is flown in hover and offboard only
                self.att = None
            self.goal_mps = 0.0  # a reposition's speed ends with its state
            self._kept_said = False
            self.state = state
            self._modes[state].enter()

    # ---- the firmware's calls
    def booted(self, x: float, y: float, z: float, psi: float) -> None:
        """The boot calibration is done: disarmed on the ground, or (autostart) holding where it is."""
        self.sp = [x, y, z, psi]
        self.target_z = z
        self._home = (x, y)
        if self.new_heading(psi, held=0.0):  # not facing north: the controller's flying frame is turned
            self.turn = psi  # to the boot heading (ORIENT, at the first tick it flies)
        if self.autostart:
            self.switch(FlightState.HOVER)
            self.say("calibrated: flying (autostart)")
        else:
            self.switch(FlightState.DISARMED)
            self.say("calibrated: ready to arm")

    def gcs_seen(self) -> None:
        """A ground station's HEARTBEAT came."""
        self._failsafes.gcs_seen()

    def failsafe(self, kind: str, text: str) -> None:
        """A fault the monitor found: said, and acted on per FS_IMU_ACT, FS_FIX_ACT or BATT_FS_LOW_ACT."""
        self._failsafes.fault(kind, text)

    def fix_back(self) -> None:
        """The position fix came back: the fix failsafe's hold no longer lands."""
        self._failsafes.fix_back()

    def tick(self, x: float, y: float, z: float, vz: float, excess: float = math.nan,
             vxy: float = 0.0) -> None:
        """One control period: the failsafes, then the state's handler (it moves the setpoint and ends its
        state: a takeoff's climb, a touchdown). `excess`: what the z accelerometer reads beyond the
        commanded thrust, m/s^2 (nan: not known); `vxy` the horizontal speed (a mission's turn waits for
        the aircraft to be still)."""
        if self.setpoint_age is not None:
            self.setpoint_age += self.dt
        self._failsafes.tick()
        self._fence(x, y, z)
        self._modes[self.state].run(Estimate(x, y, z, vz, excess, vxy))

    def _fence(self, x: float, y: float, z: float) -> None:
        """The aircraft found outside the fence (`limits.breach`, the estimate) in the air: said once per
        breach, and with FENCE_ACTION 1 a return (a landing if the return is refused), as ArduPilot's
        FENCE_ACTION 1 does. A return or a landing under way is left to fly on."""
        flying = self.state in AIRBORNE and self.state != FlightState.RTL
        why = breach(self, x, y, z) if flying else ""
        if why and not self.breached:
            act = self._params.fence_action == 1
            self.alerts.append(f"fence breached: {why}" + ("; returning" if act else ""))
            if act and self.rtl().result != Result.ACCEPTED:
                self.land()
        self.breached = why if flying else ""

    # ---- commands
    def arm(self, on: bool, force: bool = False) -> Answer:
        if on:
            if self.state == FlightState.BOOT:
                return Answer(Result.TEMPORARILY_REJECTED, "arm refused: calibrating the gyros, keep still")
            if self.armed:
                return Answer(Result.ACCEPTED, "already armed")
            if self._faults:
                return Answer(Result.DENIED, "arm refused: " + "; ".join(self._faults.values()))
            self.switch(FlightState.ARMED)
            self.say("armed")
            return Answer(Result.ACCEPTED, "armed")
        if not self.armed:
            return Answer(Result.ACCEPTED, "already disarmed")
        in_flight = not self.on_ground
        if in_flight and not force:
            return Answer(Result.DENIED, f"disarm refused: in flight ({self.name}); land first, or force")
        self.switch(FlightState.DISARMED)
        self.say("disarmed" + (" (forced in flight)" if in_flight else ""))
        return Answer(Result.ACCEPTED, "disarmed")

    def takeoff(self, alt: float, z_now: float) -> Answer:
        """Climb to `alt` m above the takeoff point: the command's param7, as ArduPilot takes it; NaN (no
        altitude given, as MAVSDK sends it to PX4) climbs to MIS_TAKEOFF_ALT, as PX4 does."""
        p = self._params
        source = " (MIS_TAKEOFF_ALT)" if math.isnan(alt) else ""
        alt = p.takeoff_alt_m if source else alt
        top = p.max_alt_m if p.fence else CEILING_M  # FENCE_ALT_MAX, or the aircraft's ceiling
        if not math.isfinite(alt) or alt <= 0.0 or alt > top:
            return Answer(Result.DENIED,
                          f"takeoff refused: altitude {alt} m{source} is outside (0, {top:g}] m")
        if self.state == FlightState.BOOT:
            return Answer(Result.TEMPORARILY_REJECTED, "takeoff refused: calibrating the gyros")
        if self.state == FlightState.DISARMED:
            return Answer(Result.DENIED, "takeoff refused: disarmed; arm first")
        if not self.on_ground:
            return Answer(Result.DENIED, f"takeoff refused: already flying ({self.name})")
        self.sp[2] = max(0.0, z_now)
        self.target_z = alt
        self.vel = self.goal = None  # what a stream on the ground left is not flown after a takeoff
        self.switch(FlightState.TAKEOFF)
        self.say(f"taking off to {alt:.2f} m{source}")
        return Answer(Result.ACCEPTED, f"taking off to {alt:.2f} m{source}")

    def land(self) -> Answer:
        if self.grounded and self.state == FlightState.OFFBOARD:  # offboard on the ground: landed already
            self.switch(FlightState.DISARMED)
            self.say("landed: disarmed")
            return Answer(Result.ACCEPTED, "landed: disarmed")
        if self.state == FlightState.TAKEOFF or self.state in AIRBORNE:
            self.switch(FlightState.LAND)
            self.say("landing")
            return Answer(Result.ACCEPTED, "landing")
        if self.state == FlightState.LAND:
            return Answer(Result.ACCEPTED, "already landing")
        return Answer(Result.DENIED, f"land refused: not flying ({self.name})")

    def goto(self, x: float, y: float, z: float, heading: float | None) -> Answer:
        """A position to fly to. Offboard, and armed for it, a height at or below the takeoff point's is the
        ground: offboard descends to it and stays there, armed (modes/offboard.py)."""
        vals = (x, y, z) if heading is None else (x, y, z, heading)
        ground = z <= 0.0 and self.state in (FlightState.OFFBOARD, FlightState.ARMED)
        refused = setpoint_refused(self, "setpoint", vals) \
            or position_refused(self, x, y, FLOOR_M if ground else z) or self._turn_refused(heading)
        if refused is not None:
            return refused
        self.returning = False
        self.vel = self.att = None
        self.goal = (x, y, 0.0 if ground else z)
        self._taken()
        if heading is None or not self.new_heading(heading):
            return Answer(Result.ACCEPTED, "position setpoint")
        return Answer(Result.ACCEPTED, f"position setpoint; {self.turn_to(heading)}")

    def reposition(self, x: float, y: float, z: float, heading: float | None, speed: float,
                   change_mode: bool) -> Answer:
        """MAV_CMD_DO_REPOSITION: fly to (x, y, z) in hover at `speed` (0: WPNAV_SPEED), turning to
        `heading` first (None: the heading held), as PX4 flies it in Hold. From another flying state only with
        MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, which PX4 asks to switch to Hold; the place is checked first, so
        a refusal changes nothing."""
        if not (self.state == FlightState.TAKEOFF or self.state in AIRBORNE) or self.on_ground:
            return Answer(Result.DENIED, f"reposition refused: not flying ({self.name})")
        if self.state != FlightState.HOVER and not change_mode:
            return Answer(Result.DENIED, f"reposition refused: {self.name}, not hover (set param2 "
                                         "MAV_DO_REPOSITION_FLAGS_CHANGE_MODE to switch to hover)")
        if "fix" in self._faults:
            return Answer(Result.DENIED, "reposition refused: the position fix is lost")
        refused = position_refused(self, x, y, z)
        if refused is not None:
            return Answer(refused.result, refused.text.replace("setpoint refused", "reposition refused"),
                          refused.cause)
        speed = self.capped_speed(speed) if speed > 0.0 else 0.0
        if self.state != FlightState.HOVER:  # the setpoint stops where it is: the line starts there
            self.hold(*self.setpoint)
        ans = self.goto(x, y, z, heading)
        if ans.result == Result.ACCEPTED:
            self.goal_mps = speed
            far = math.dist(self.setpoint, (x, y, z))
            ans.text = f"repositioning {far:.1f} m" + ans.text.removeprefix("position setpoint")
            self.say(ans.text.split(";")[0])  # a command, not a stream's setpoint: said (a turn says itself)
        return ans

    def orbit(self, radius: float, speed: float, yaw: float, angle: float,
              centre: tuple[float, float] | None, z: float) -> Answer:
        """MAV_CMD_DO_ORBIT (modes/orbit.py): a circle about `centre` (None: where the aircraft is) at a
        radius (positive clockwise), a speed, a yaw behaviour, for `angle` rad (0: on until stopped), at
        height `z`; NaN keeps the orbit's own while orbiting, else takes the vehicle's default."""
        mode = self._modes[FlightState.ORBIT]
        assert isinstance(mode, Orbit)
        return mode.start(radius, speed, yaw, angle, centre, z)

    def velocity(self, vx: float, vy: float, vz: float, heading: float | None = None) -> Answer:
        vals = (vx, vy, vz) if heading is None else (vx, vy, vz, heading)
        refused = setpoint_refused(self, "velocity", vals)
        capped = ""
        if refused is None:
            (vx, vy, vz), capped = velocity_capped(vx, vy, vz)
            refused = velocity_refused(self, vx, vy, vz, heading)
        if refused is not None:
            return refused
        if capped and capped != self.capped:  # a stream says it once, not at its rate
            self.say(capped)
        self.capped = capped
        self.returning = False
        self.goal = self.att = None
        self.vel = None if vx == vy == vz == 0.0 else (vx, vy, vz)
        self._taken()
        return Answer(Result.ACCEPTED, "velocity setpoint" + (f"; {capped}" if capped else ""))

    def attitude(self, phi: float, theta: float, heading: float, thrust: float, tilt_max: float) -> Answer:
        """An attitude and a normalized thrust (SET_ATTITUDE_TARGET), flown in hover and offboard as PX4's
        offboard attitude: roll and pitch replace the outer loop's (5)-(6), slewed to at TILT_SLEW_RAD_S, so
        the position is not held; the thrust is a climb about MPC_THR_HOVER (`thrust_climb`). A new yaw is
        turned to level (ORIENT); roll and pitch past `tilt_max`, the outer loop's clip, are refused."""
        refused = setpoint_refused(self, "attitude", (phi, theta, heading, thrust)) \
            or attitude_refused(self, phi, theta, heading, thrust, tilt_max) or self._turn_refused(heading)
        if refused is not None:
            return refused
        if self.att is None:
            self.tilt = (0.0, 0.0)
        self.returning = False
        self.vel = self.goal = None
        p = self._params
        self.att = (phi, theta, thrust_climb(thrust, p.hover_thrust, p.max_speed_mps))
        self._taken()
        if not self.new_heading(heading):
            return Answer(Result.ACCEPTED, "attitude setpoint")
        return Answer(Result.ACCEPTED, f"attitude setpoint; {self.turn_to(heading)}")

    def _taken(self) -> None:
        """A setpoint taken: the stream's age restarts. Armed on the ground it is kept for offboard, not
        flown: said once (a stream repeats it)."""
        self.setpoint_age = 0.0
        if self.state == FlightState.ARMED and not self._kept_said:
            self._kept_said = True
            self.say("setpoint kept for offboard: armed on the ground")

    def _turn_refused(self, heading: float | None) -> Answer | None:
        """A new heading on the ground, or offboard's setpoint within LIFT_M of it: the law turns in the air
        (ORIENT: the rotors' thrust changing against the ground reads as a stuck accelerometer)."""
        low = self.on_ground or (self.state == FlightState.OFFBOARD and self.sp[2] < LIFT_M)
        if heading is None or not low or not self.new_heading(heading):
            return None
        return Answer(Result.DENIED, "setpoint refused: a new heading near the ground", Refusal.TURN_GROUND)

    def hold(self, x: float, y: float, z: float) -> Answer:
        """Hold where the aircraft is (hover): a takeoff, a velocity, a goto, a mission, offboard or a
        return stop."""
        if self.state not in AIRBORNE and self.state != FlightState.TAKEOFF:
            return Answer(Result.DENIED, f"hold refused: not flying ({self.name})")
        if self.on_ground:  # offboard on the ground stops there: armed, the rotors idling
            self.switch(FlightState.ARMED)
            self.say("offboard stopped: on the ground")
            return Answer(Result.ACCEPTED, "on the ground")
        if self.state == FlightState.TAKEOFF:  # the climb stops where the setpoint is
            z = self.target_z = self.sp[2]
        was = self.state
        self.switch(FlightState.HOVER)
        self.returning = False
        self.vel = self.att = None
        self.goal = None
        self.sp[0], self.sp[1], self.sp[2] = x, y, max(0.1, z)
        if was != FlightState.HOVER:
            self.say(f"{was.label} stopped: holding")
        return Answer(Result.ACCEPTED, "holding")

    def rtl(self) -> Answer:
        """Return to launch: home (or the nearest rally point) at the return speed, at the height it flies,
        then land."""
        if self.state == FlightState.RTL:
            return Answer(Result.ACCEPTED, "already returning")
        if not (self.state == FlightState.TAKEOFF or self.state in AIRBORNE) or self.on_ground:
            return Answer(Result.DENIED, f"return refused: not flying ({self.name})")
        if "fix" in self._faults:  # the fix failsafe holds, then lands: a return would fly on dead reckoning
            return Answer(Result.DENIED, "return refused: the position fix is lost")
        if self.state == FlightState.TAKEOFF:
            self.target_z = self.sp[2]
        self.switch(FlightState.RTL)
        far = math.hypot(self.sp[0] - self.rtl_to[0], self.sp[1] - self.rtl_to[1])
        self.say(f"returning to {destination(self)} ({far:.1f} m)")
        return Answer(Result.ACCEPTED, f"returning to {destination(self)}")

    def offboard(self) -> Answer:
        """Follow a setpoint stream; entered only while one streams (a setpoint within COM_OF_LOSS_T), as PX4
        asks, so the aircraft is never left in offboard with nothing to follow. Armed on the ground, as PX4
        too: it stays there until the stream asks it up (modes/offboard.py)."""
        if self.state == FlightState.OFFBOARD:
            return Answer(Result.ACCEPTED, "already offboard")
        if self.state not in AIRBORNE and self.state != FlightState.ARMED:
            return Answer(Result.DENIED, f"offboard refused: not flying or armed ({self.name})")
        if "fix" in self._faults:
            return Answer(Result.DENIED, "offboard refused: the position fix is lost")
        loss_s = self._params.offboard_loss_s
        if self.setpoint_age is None or self.setpoint_age > loss_s:
            return Answer(Result.DENIED, "offboard refused: no setpoint in the last "
                                         f"{loss_s:g} s (stream SET_POSITION_TARGET first)")
        if self.state != FlightState.HOVER:  # from a mission or a return: the stream's setpoint is taken next
            self.vel = self.goal = None
            self.returning = False
        ground = self.state == FlightState.ARMED
        self.switch(FlightState.OFFBOARD)
        self.grounded = ground
        self.say("offboard on the ground: the stream takes it off" if ground else "offboard")
        return Answer(Result.ACCEPTED, "offboard")

    # ---- the mission (the mission mode's: firmware_model/app/flight/modes/mission.py)
    def start_mission(self, z_now: float, first: int | None = None) -> Answer:
        """Fly the mission from item `first`, or from its current item (from the first once it is complete);
        a refusal leaves the current item as it was. Armed on the ground, its first flying item must be a
        takeoff; in the air it starts where the aircraft is."""
        return mission_mode.start(self, z_now, first)

    def set_current(self, seq: int) -> Answer:
        """The item a mission flies next (MISSION_SET_CURRENT, DO_SET_MISSION_CURRENT; -1 keeps it)."""
        return mission_mode.set_current(self, seq)

    def set_mission(self, steps: list[Step]) -> None:
        """A new mission stored: it starts from its first item (the vehicle link refuses one while flying)."""
        self.mission.load(steps)
