"""The flight state machine: what the firmware does with its controller, and what commands it takes when.

    boot -> disarmed -> armed -> takeoff -> hover (position or velocity setpoints) -> land -> disarmed
                                            hover <-> offboard (a setpoint stream), mission, rtl -> land

Pure logic on the estimator's state (paper frame, Z0 up), run once per 50 Hz tick; the vehicle link
turns MAVLink commands into calls here and the answers (a MAV_RESULT and the reason) into COMMAND_ACK and
STATUSTEXT. Takeoff and landing move the height setpoint at a bounded rate, so the paper's controller,
designed for hover, is never handed a step it was not designed for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from firmware_model.app.mission import ACCEPT_RADIUS_M, Step, StepKind, Zone, outside
from mavdialect import ned
from mavdialect.wire import FlightState, Result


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


class Refusal(IntEnum):
    """Why a setpoint was refused, as a type: a stream of refusals for one cause is said once."""

    NONE = 0
    NOT_FINITE = 1
    NOT_HOVERING = 2
    NO_FIX = 3
    ALTITUDE = 4  # outside (0, FENCE_ALT_MAX]
    DISTANCE = 5  # past FENCE_RADIUS from the takeoff point
    SPEED = 6  # faster than WPNAV_SPEED
    FRAME = 7  # a coordinate frame the vehicle does not take
    EMPTY = 8  # neither position nor velocity given
    TURN_MOVING = 9  # a velocity with a new heading: the law turns level and still (ORIENT)
    ZONE = 10  # outside the fence's inclusion zones, or in an exclusion zone


# in the air holding a setpoint the controller flies: where position and velocity setpoints act (hover,
# offboard), a mission flies its items, a return flies home
AIRBORNE = frozenset((FlightState.HOVER, FlightState.MISSION, FlightState.RTL, FlightState.OFFBOARD))
TAKES_SETPOINTS = frozenset((FlightState.HOVER, FlightState.OFFBOARD))
ZONE_STEP_M = 0.1  # a goto's way is checked against the fence's zones every this far
HEADING_TOL_RAD = math.radians(1.0)  # a heading this close to the one held is no turn (a stream repeats it)
STILL_MPS = 0.2  # a mission's turn waits for the aircraft to be this slow, within ACCEPT_RADIUS_M of its
#                  setpoint (the paper's disturbance keeps it moving at some cm/s)


@dataclass
class Answer:
    """A command's outcome: the MAV_RESULT for its acknowledgement, the reason a person reads, and for a
    refused setpoint its cause."""

    result: Result
    text: str
    cause: Refusal = Refusal.NONE


class Flight:
    """The state, the setpoint (paper frame) and the rules; `tick` once per control period."""

    def __init__(self, dt: float, params: FlightParams | None = None, autostart: bool = False) -> None:
        self.p = params or FlightParams()
        self.dt = dt
        self.autostart = autostart  # the paper's runs: flying from the end of the boot calibration
        self.state: FlightState = FlightState.BOOT
        self.sp = [0.0, 0.0, 0.0, 0.0]  # x, y, z, heading: what the controller holds now
        self.target_z = 0.0
        self.vel: tuple[float, float, float] | None = None  # a velocity setpoint moves sp at this rate
        self.goal: tuple[float, float, float] | None = None  # a position: sp moves to it at WPNAV_SPEED
        self.home = (0.0, 0.0)
        self._still = 0.0
        self.gcs_silent_s: float | None = None  # since the ground station's last HEARTBEAT (None: never)
        self.returning = False  # the GCS failsafe is flying home
        self._gcs_acted = False  # the GCS failsafe has acted in this silence
        self.turn: float | None = None  # a heading asked for: the firmware turns to it (ORIENT), holds it
        self.turning = False
        self.events: list[str] = []  # STATUSTEXT for the vehicle link to send
        self.alerts: list[str] = []  # the same, critical: failsafes
        # the monitor's faults now (firmware_model.app.failsafe): arming waits
        self.faults: dict[str, str] = {}
        self.fix_hold: float | None = None  # seconds left holding without a fix before landing
        self.setpoint_age: float | None = None  # s since a position or velocity setpoint was taken
        self.zones: list[Zone] = []  # the geofence's zones (fence items), besides FENCE_RADIUS
        self.rally: list[tuple[float, float]] = []  # where a return may go instead of home: the nearest
        self.rtl_to = (0.0, 0.0)
        # the mission: its steps (one per item: its index is the item's seq), the current one, whether it
        # has been entered, how long it has held there, the speed a DO_CHANGE_SPEED set (0: WPNAV_SPEED);
        # the items reached and the project's commands due, for the vehicle link
        self.steps: list[Step] = []
        self.seq = 0
        self._entered = False
        self._held = 0.0
        self.mission_speed = 0.0
        self.reached: list[int] = []
        self.actions: list[tuple[int, float, float]] = []
        self.mission_started = False  # flown since it was stored (MISSION_CURRENT: paused, not not started)
        self._pending_turn: float | None = None  # a takeoff item's heading, turned to once at its height

    # ---- what the firmware asks
    @property
    def armed(self) -> bool:
        return self.state == FlightState.ARMED or self.controller_on

    @property
    def controller_on(self) -> bool:
        return self.state in (FlightState.TAKEOFF, FlightState.LAND) or self.state in AIRBORNE

    @property
    def name(self) -> str:
        return self.state.label

    @property
    def airborne(self) -> bool:
        """In the air on the controller's hover (not climbing from the ground: a mission's takeoff)."""
        climbing = self.state == FlightState.MISSION and self.seq < len(self.steps) \
            and self.steps[self.seq].kind == StepKind.TAKEOFF
        return self.state in AIRBORNE and not climbing

    def _say(self, text: str) -> None:
        self.events.append(text)

    def booted(self, x: float, y: float, z: float, psi: float) -> None:
        """The boot calibration is done: disarmed on the ground, or (autostart) holding where it is."""
        self.sp = [x, y, z, psi]
        self.target_z = z
        self.home = (x, y)
        if self._new_heading(psi, held=0.0):  # not facing north: the controller's flying frame is turned
            self.turn = psi  # to the boot heading (ORIENT, at the first tick it flies)
        if self.autostart:
            self.state = FlightState.HOVER
            self._say("calibrated: flying (autostart)")
        else:
            self.state = FlightState.DISARMED
            self._say("calibrated: ready to arm")

    def gcs_seen(self) -> None:
        """A ground station's HEARTBEAT came."""
        if self.gcs_silent_s is not None and self.gcs_silent_s > self.p.gcs_timeout_s:
            self._say(f"GCS back after {self.gcs_silent_s:.1f} s")
        self.gcs_silent_s = 0.0
        self._gcs_acted = False

    def _failsafe(self) -> None:
        if self.gcs_silent_s is None:
            return
        self.gcs_silent_s += self.dt
        if (self.p.gcs_failsafe and self.state in TAKES_SETPOINTS and not self.returning
                and not self._gcs_acted and self.gcs_silent_s > self.p.gcs_timeout_s):
            self._gcs_acted = True  # once per silence: it acts on entering hover or offboard, too
            self.state = FlightState.HOVER  # offboard's stream came from the GCS too
            far = math.hypot(self.sp[0] - self.home[0], self.sp[1] - self.home[1])
            self.vel = None
            self.goal = None
            self.returning = far > 0.0
            self._say(f"GCS lost for {self.p.gcs_timeout_s:g} s: "
                      + (f"returning home ({far:.1f} m)" if far > 0.0 else "holding at home"))

    def _return_step(self, to: tuple[float, float]) -> bool:
        """The setpoint towards `to` at the return speed, at its height; True on arrival."""
        dx, dy = to[0] - self.sp[0], to[1] - self.sp[1]
        d = math.hypot(dx, dy)
        step = self.p.return_mps * self.dt
        if d <= step:
            self.sp[0], self.sp[1] = to
            return True
        self.sp[0] += dx / d * step
        self.sp[1] += dy / d * step
        return False

    def goal_velocity(self) -> tuple[float, float, float] | None:
        """How the setpoint moves towards a goto's position now (None: it does not: none, or a turn first)."""
        if self.goal is None or self.turning or self.turn is not None:
            return None
        d = [g - s for g, s in zip(self.goal, self.sp[:3], strict=True)]
        n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        if n == 0.0:
            return None
        k = self.p.max_speed_mps / n
        return d[0] * k, d[1] * k, d[2] * k

    def _goal_step(self, speed: float = 0.0) -> None:
        """The setpoint towards the position asked for, in a straight line at WPNAV_SPEED (or `speed`): the
        paper's controller, designed for hover, is never handed a step of metres (with the disturbance one
        such step rolled it past 1.2 rad)."""
        assert self.goal is not None
        d = [g - s for g, s in zip(self.goal, self.sp[:3], strict=True)]
        n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        step = (speed or self.p.max_speed_mps) * self.dt
        if n <= step:
            self.sp[0], self.sp[1], self.sp[2] = self.goal
            self.goal = None
        else:
            for i in range(3):
                self.sp[i] += d[i] / n * step

    # ---- failsafes
    def failsafe(self, kind: str, text: str) -> None:
        """A fault the monitor found: said, and acted on per FS_IMU_ACT, FS_FIX_ACT or BATT_FS_LOW_ACT."""
        self.alerts.append(text)
        act = self.p.fix_act if kind == "fix" else self.p.batt_act if kind == "battery" else self.p.imu_act
        if not act:
            return
        if self.state == FlightState.ARMED:  # on the ground, rotors idling: stop them
            self.state = FlightState.DISARMED
            self.alerts.append("failsafe: disarmed")
        elif self.state == FlightState.TAKEOFF or self.state in AIRBORNE:
            if kind == "fix":  # hold where it is (a takeoff stops climbing there, a mission there), then land
                if self.state == FlightState.TAKEOFF:
                    self.target_z = self.sp[2]
                self.state = FlightState.HOVER
                self.vel, self.goal, self.returning = None, None, False
                self.fix_hold = self.p.fix_hold_s
                self.alerts.append(f"failsafe: holding on the estimator, landing in {self.p.fix_hold_s:g} s")
            else:
                self.land()
                self.alerts.append("failsafe: landing")

    def fix_back(self) -> None:
        if self.fix_hold is not None:
            self.fix_hold = None
            self.alerts.append("position fix back: holding")

    def tick(self, x: float, y: float, z: float, vz: float, excess: float = math.nan,
             vxy: float = 0.0) -> None:
        """One control period: move the setpoint, detect the end of takeoff and the touchdown. `excess`:
        what the z accelerometer reads beyond the commanded thrust, m/s^2 (nan: not known); `vxy` the
        horizontal speed (a mission's turn waits for the aircraft to be still)."""
        self._failsafe()
        if self.fix_hold is not None and self.state == FlightState.HOVER:
            self.fix_hold -= self.dt
            if self.fix_hold <= 0.0:
                self.fix_hold = None
                self.land()
                self.alerts.append("failsafe: no position fix: landing")
        if self.setpoint_age is not None:
            self.setpoint_age += self.dt
        if self.state == FlightState.OFFBOARD and (self.setpoint_age or 0.0) > self.p.offboard_loss_s:
            self.state = FlightState.HOVER  # the stream stopped: hold where the setpoint is
            self.vel = self.goal = None
            self.alerts.append(f"offboard: no setpoint for {self.p.offboard_loss_s:g} s: holding")
        if self.state in (FlightState.HOVER, FlightState.RTL) and (self.turning or self.turn is not None):
            pass  # a return waits for a turn to end, as a goto does: ORIENT has no lateral control
        elif self.state == FlightState.HOVER and self.returning:
            if self._return_step(self.home):
                self.returning = False
                self._say("home: holding")
        elif self.state == FlightState.RTL:
            if self._return_step(self.rtl_to):
                self.state = FlightState.LAND
                self._still = 0.0
                self._say("home: landing" if self.rtl_to == self.home else "rally point: landing")
        elif self.state == FlightState.MISSION:
            self._mission_tick(x, y, z, vxy)
        elif self.state == FlightState.TAKEOFF:
            self.sp[2] = min(self.target_z, self.sp[2] + self.p.climb_mps * self.dt)
            if self.sp[2] >= self.target_z:
                self.state = FlightState.HOVER
                self._say(f"takeoff complete: holding {self.target_z:.2f} m")
        elif self.state in TAKES_SETPOINTS and self.goal is not None:
            if not (self.turning or self.turn is not None):  # ORIENT has no lateral control: wait for it
                self._goal_step()
        elif self.state in TAKES_SETPOINTS and self.vel is not None:
            vx, vy, vz_sp = self.vel
            nx, ny = self.sp[0] + vx * self.dt, self.sp[1] + vy * self.dt
            if math.hypot(nx - self.home[0], ny - self.home[1]) > self.p.max_dist_m:
                self.vel = None  # the fence: stop there
                self._say(f"velocity stopped at the {self.p.max_dist_m:g} m fence")
            elif self.zones and (why := outside(self.zones, nx, ny)):
                self.vel = None
                self._say(f"velocity stopped: {why}")
            else:
                self.sp[0], self.sp[1] = nx, ny
                self.sp[2] = min(self.p.max_alt_m, max(0.1, self.sp[2] + vz_sp * self.dt))
        elif self.state == FlightState.LAND:
            blind = "fix" in self.faults and math.isfinite(excess)  # no height: ground contact lands it
            floor = z - self.p.land_lead_m if blind else -0.5
            self.sp[2] = max(floor, self.sp[2] - self.p.descend_mps * self.dt)
            down = (excess > self.p.contact_mps2) if blind else (z < self.p.touchdown_alt_m and abs(vz) < 0.1)
            if down:
                self._still += self.dt
            else:
                self._still = 0.0
            if self._still >= self.p.touchdown_s:
                self.state = FlightState.DISARMED
                self._say("landed: disarmed")

    # ---- commands
    def arm(self, on: bool, force: bool = False) -> Answer:
        if on:
            if self.state == FlightState.BOOT:
                return Answer(Result.TEMPORARILY_REJECTED, "arm refused: calibrating the gyros, keep still")
            if self.armed:
                return Answer(Result.ACCEPTED, "already armed")
            if self.faults:
                return Answer(Result.DENIED, "arm refused: " + "; ".join(self.faults.values()))
            self.state = FlightState.ARMED
            self._say("armed")
            return Answer(Result.ACCEPTED, "armed")
        if not self.armed:
            return Answer(Result.ACCEPTED, "already disarmed")
        in_flight = self.state != FlightState.ARMED
        if in_flight and not force:
            return Answer(Result.DENIED, f"disarm refused: in flight ({self.name}); land first, or force")
        self.state = FlightState.DISARMED
        self.vel = None
        self.goal = None
        self._say("disarmed" + (" (forced in flight)" if in_flight else ""))
        return Answer(Result.ACCEPTED, "disarmed")

    def takeoff(self, alt: float, z_now: float) -> Answer:
        if not math.isfinite(alt) or alt <= 0.0 or alt > self.p.max_alt_m:
            return Answer(Result.DENIED,
                          f"takeoff refused: altitude {alt} m is outside (0, {self.p.max_alt_m:g}] m")
        if self.state == FlightState.BOOT:
            return Answer(Result.TEMPORARILY_REJECTED, "takeoff refused: calibrating the gyros")
        if self.state == FlightState.DISARMED:
            return Answer(Result.DENIED, "takeoff refused: disarmed; arm first")
        if self.state != FlightState.ARMED:
            return Answer(Result.DENIED, f"takeoff refused: already flying ({self.name})")
        self.sp[2] = max(0.0, z_now)
        self.target_z = alt
        self.vel = None
        self.state = FlightState.TAKEOFF
        self._say(f"taking off to {alt:.2f} m")
        return Answer(Result.ACCEPTED, f"taking off to {alt:.2f} m")

    def land(self) -> Answer:
        if self.state == FlightState.TAKEOFF or self.state in AIRBORNE:
            self.state = FlightState.LAND
            self._entered = False
            self.vel = None
            self.goal = None
            self.returning = False
            self.fix_hold = None
            self._still = 0.0
            self._say("landing")
            return Answer(Result.ACCEPTED, "landing")
        if self.state == FlightState.LAND:
            return Answer(Result.ACCEPTED, "already landing")
        return Answer(Result.DENIED, f"land refused: not flying ({self.name})")

    def _setpoint_refused(self, what: str, vals: tuple[float, ...]) -> Answer | None:
        """What refuses any setpoint, position or velocity: not a number, a state that takes none (a
        mission or a return still sees the stream, for offboard), no position fix."""
        if not all(math.isfinite(v) for v in vals):
            return Answer(Result.DENIED, f"{what} refused: not a finite number", Refusal.NOT_FINITE)
        if self.state not in TAKES_SETPOINTS:
            if self.state in (FlightState.MISSION, FlightState.RTL):
                self.setpoint_age = 0.0
            return Answer(Result.DENIED, f"{what} refused: not hovering or offboard ({self.name})",
                          Refusal.NOT_HOVERING)
        if "fix" in self.faults:
            return Answer(Result.DENIED, f"{what} refused: the position fix is lost", Refusal.NO_FIX)
        return None

    def _new_heading(self, heading: float | None, held: float | None = None) -> bool:
        """A heading far enough from the one held (sp's, or `held`) to be a turn."""
        ref = self.sp[3] if held is None else held
        return heading is not None and abs(ned.wrap_pi(heading - ref)) >= HEADING_TOL_RAD

    def _turn_to(self, heading: float) -> str:
        """The paper's ORIENT to `heading`: the firmware turns there (level, still) and holds it; said."""
        self.sp[3] = heading
        self.turn = heading
        text = f"turning to yaw {math.degrees(ned.yaw_to_ned(heading)):.0f} deg"
        self._say(text)
        return text

    def goto(self, x: float, y: float, z: float, heading: float | None) -> Answer:
        refused = self._setpoint_refused("setpoint", (x, y, z) if heading is None else (x, y, z, heading))
        if refused is not None:
            return refused
        if not (0.0 < z <= self.p.max_alt_m):
            return Answer(Result.DENIED, f"setpoint refused: altitude {z:.2f} m is outside "
                                  f"(0, {self.p.max_alt_m:g}] m", Refusal.ALTITUDE)
        if math.hypot(x - self.home[0], y - self.home[1]) > self.p.max_dist_m:
            return Answer(Result.DENIED, f"setpoint refused: more than {self.p.max_dist_m:g} m from the "
                                  "takeoff point", Refusal.DISTANCE)
        if why := outside(self.zones, x, y):
            return Answer(Result.DENIED, f"setpoint refused: {why}", Refusal.ZONE)
        if why := self._crossing(x, y):
            return Answer(Result.DENIED, f"setpoint refused: the way there is {why}", Refusal.ZONE)
        self.returning = False
        self.vel = None
        self.goal = (x, y, z)
        self.setpoint_age = 0.0
        if heading is None or not self._new_heading(heading):
            return Answer(Result.ACCEPTED, "position setpoint")
        return Answer(Result.ACCEPTED, f"position setpoint; {self._turn_to(heading)}")

    def turned(self, psi: float) -> None:
        """The turn is over (the controller left ORIENT): it holds this heading now."""
        self.turning = False
        self._say(f"turned: holding yaw {math.degrees(ned.yaw_to_ned(psi)):.0f} deg")

    def velocity(self, vx: float, vy: float, vz: float, heading: float | None = None) -> Answer:
        vals = (vx, vy, vz) if heading is None else (vx, vy, vz, heading)
        refused = self._setpoint_refused("velocity", vals)
        if refused is not None:
            return refused
        if math.sqrt(vx * vx + vy * vy + vz * vz) > self.p.max_speed_mps:
            return Answer(Result.DENIED, f"velocity refused: faster than {self.p.max_speed_mps:g} m/s",
                          Refusal.SPEED)
        if self._new_heading(heading):
            return Answer(Result.DENIED, "velocity refused: a new heading while moving (the law turns "
                                         "level and still: give a position with the heading)",
                          Refusal.TURN_MOVING)
        nx, ny = self.sp[0] + vx * self.dt, self.sp[1] + vy * self.dt
        if (vx or vy) and math.hypot(nx - self.home[0], ny - self.home[1]) > self.p.max_dist_m:
            return Answer(Result.DENIED, f"velocity refused: at the {self.p.max_dist_m:g} m fence",
                          Refusal.DISTANCE)
        if (vx or vy) and (why := outside(self.zones, nx, ny)):
            return Answer(Result.DENIED, f"velocity refused: {why}", Refusal.ZONE)
        self.returning = False
        self.goal = None
        self.vel = None if vx == vy == vz == 0.0 else (vx, vy, vz)
        self.setpoint_age = 0.0
        return Answer(Result.ACCEPTED, "velocity setpoint")

    def hold(self, x: float, y: float, z: float) -> Answer:
        """Hold where the aircraft is (hover): a takeoff, a velocity, a goto, a mission, offboard or a
        return stop."""
        if self.state not in AIRBORNE and self.state != FlightState.TAKEOFF:
            return Answer(Result.DENIED, f"hold refused: not flying ({self.name})")
        if self.state == FlightState.TAKEOFF:  # the climb stops where the setpoint is
            z = self.target_z = self.sp[2]
        was = self.state
        self.state = FlightState.HOVER
        self._entered = False  # a mission left here starts its item again
        self.returning = False
        self.vel = None
        self.goal = None
        self.sp[0], self.sp[1], self.sp[2] = x, y, max(0.1, z)
        if was != FlightState.HOVER:
            self._say(f"{was.label} stopped: holding")
        return Answer(Result.ACCEPTED, "holding")

    def rtl(self) -> Answer:
        """Return to launch: home at the return speed, at the height it flies, then land."""
        if self.state == FlightState.RTL:
            return Answer(Result.ACCEPTED, "already returning")
        if not (self.state == FlightState.TAKEOFF or self.state in AIRBORNE):
            return Answer(Result.DENIED, f"return refused: not flying ({self.name})")
        if "fix" in self.faults:  # the fix failsafe holds, then lands: a return would fly on dead reckoning
            return Answer(Result.DENIED, "return refused: the position fix is lost")
        if self.state == FlightState.TAKEOFF:
            self.target_z = self.sp[2]
        self.state = FlightState.RTL
        self.vel = self.goal = None
        self.returning = False
        self.fix_hold = None
        self._entered = False  # a mission left here starts its item again
        # home, or a rally point nearer than it (as ArduPilot's RTL takes the nearest)
        self.rtl_to = min((self.home, *self.rally),
                          key=lambda p: math.hypot(p[0] - self.sp[0], p[1] - self.sp[1]))
        far = math.hypot(self.sp[0] - self.rtl_to[0], self.sp[1] - self.rtl_to[1])
        where = "launch" if self.rtl_to == self.home else "the nearest rally point"
        self._say(f"returning to {where} ({far:.1f} m)")
        return Answer(Result.ACCEPTED, f"returning to {where}")

    def _crossing(self, x: float, y: float) -> str:
        """Why the straight way from the setpoint to (x, y) leaves the fence's zones ("" if it does not)."""
        if not self.zones:
            return ""
        x0, y0 = self.sp[0], self.sp[1]
        n = max(1, math.ceil(math.hypot(x - x0, y - y0) / ZONE_STEP_M))
        for k in range(1, n):
            why = outside(self.zones, x0 + (x - x0) * k / n, y0 + (y - y0) * k / n)
            if why:
                return why
        return ""

    def offboard(self) -> Answer:
        """Follow a setpoint stream; entered only while one streams (a setpoint within COM_OF_LOSS_T), as PX4
        asks, so the aircraft is never left in offboard with nothing to follow."""
        if self.state == FlightState.OFFBOARD:
            return Answer(Result.ACCEPTED, "already offboard")
        if self.state not in AIRBORNE:
            return Answer(Result.DENIED, f"offboard refused: not flying ({self.name})")
        if "fix" in self.faults:
            return Answer(Result.DENIED, "offboard refused: the position fix is lost")
        if self.setpoint_age is None or self.setpoint_age > self.p.offboard_loss_s:
            return Answer(Result.DENIED, "offboard refused: no setpoint in the last "
                                         f"{self.p.offboard_loss_s:g} s (stream SET_POSITION_TARGET first)")
        if self.state != FlightState.HOVER:  # from a mission or a return: the stream's setpoint is taken next
            self.vel = self.goal = None
            self.returning = False
        self.state = FlightState.OFFBOARD
        self._say("offboard")
        return Answer(Result.ACCEPTED, "offboard")

    # ---- the mission
    def start_mission(self, z_now: float) -> Answer:
        """Fly the mission from its current item (from the first once it is complete). Armed on the ground,
        its first flying item must be a takeoff; in the air it starts where the aircraft is."""
        if not self.steps:
            return Answer(Result.DENIED, "mission refused: no mission stored (upload one first)")
        if self.state == FlightState.MISSION:
            return Answer(Result.ACCEPTED, "already flying the mission")
        if "fix" in self.faults:
            return Answer(Result.DENIED, "mission refused: the position fix is lost")
        seq = 0 if self.seq >= len(self.steps) else self.seq
        if self.state == FlightState.ARMED:
            flying = (s for s in self.steps[seq:] if s.kind not in (StepKind.SPEED, StepKind.ACTION))
            first = next(flying, None)
            if first is None or first.kind != StepKind.TAKEOFF:
                return Answer(Result.DENIED, "mission refused: on the ground it must start with a takeoff "
                                             "item")
            self.sp[2] = max(0.0, z_now)
        elif self.state not in AIRBORNE:
            return Answer(Result.DENIED, f"mission refused: not armed or flying ({self.name})")
        if seq == 0:
            self.mission_speed = 0.0  # from its start, at WPNAV_SPEED until a DO_CHANGE_SPEED
        self.seq = seq
        self.state = FlightState.MISSION
        self.mission_started = True
        self.vel = self.goal = None
        self.returning = False
        self._entered = False
        self._say(f"mission: item {self.seq} of {len(self.steps)}")
        return Answer(Result.ACCEPTED, "mission")

    def set_current(self, seq: int) -> Answer:
        """The item a mission flies next (MISSION_SET_CURRENT, DO_SET_MISSION_CURRENT; -1 keeps it)."""
        if seq == -1:
            return Answer(Result.ACCEPTED, f"mission item {self.seq} next")
        if not 0 <= seq < len(self.steps):
            return Answer(Result.FAILED, f"mission item {seq} does not exist (the mission has "
                                         f"{len(self.steps)})")
        if self.state == FlightState.MISSION and self.seq < len(self.steps) \
                and self.steps[self.seq].kind == StepKind.TAKEOFF:
            return Answer(Result.TEMPORARILY_REJECTED, "mission item refused: the takeoff is not over")
        self.seq = seq
        self._entered = False
        if self.state == FlightState.MISSION:
            self.goal = None
        return Answer(Result.ACCEPTED, f"mission item {seq} next")

    def set_mission(self, steps: list[Step]) -> None:
        """A new mission stored: it starts from its first item (the vehicle link refuses one while flying)."""
        self.steps = steps
        self.seq = 0
        self._entered = False
        self.mission_speed = 0.0
        self.mission_started = False

    def _next(self) -> None:
        self.reached.append(self.seq)
        self.seq += 1
        self._entered = False
        self._held = 0.0
        self._pending_turn = None

    def _mission_tick(self, x: float, y: float, z: float, vxy: float) -> None:
        """One control period of the mission: the steps that take no time, then the current item."""
        while self.seq < len(self.steps):
            s = self.steps[self.seq]
            if s.kind == StepKind.SPEED:
                if s.speed >= 0.0:  # (0: WPNAV_SPEED again; below 0: unchanged)
                    self.mission_speed = s.speed
            elif s.kind == StepKind.ACTION:
                self.actions.append(s.action)
            elif s.kind == StepKind.RTL:
                self._next()
                self.state = FlightState.HOVER  # rtl() takes it from a flying state
                self.rtl()
                return
            else:
                break
            self._next()
        else:
            self.state = FlightState.HOVER
            self.goal = None
            self._say("mission complete: holding")
            return
        if not self._entered and not self._enter(s, x, y, z, vxy):
            return
        if s.kind == StepKind.TAKEOFF:
            assert s.z is not None
            rate = self.p.climb_mps if s.z >= self.sp[2] else self.p.descend_mps
            dz = s.z - self.sp[2]
            self.sp[2] = s.z if abs(dz) <= rate * self.dt else self.sp[2] + math.copysign(rate * self.dt, dz)
            if self.sp[2] == s.z:
                self._say(f"takeoff complete: {s.z:.2f} m")
                self._next()
                self._pending_turn = s.heading  # a takeoff's heading: turned to at the height, still
            return
        if self.goal is not None or self.turning or self.turn is not None:
            if self.goal is not None and not (self.turning or self.turn is not None):
                self._goal_step(self.mission_speed)
            return
        if s.kind == StepKind.LAND:
            self._next()
            self.state = FlightState.HOVER  # land() takes it from a flying state
            self.land()
            return
        if s.kind == StepKind.LOITER_UNLIM:
            return
        if self._held == 0.0 and math.dist((x, y, z), self.sp[:3]) > s.radius_m:
            return  # the setpoint is there: the aircraft not yet
        self._held += self.dt
        if self._held >= s.hold_s:
            self._say(f"mission item {self.seq} reached")
            self._next()

    def _enter(self, s: Step, x: float, y: float, z: float, vxy: float) -> bool:
        """An item begins: its heading first (the paper's ORIENT turns level and still, so a turn waits for
        the aircraft to be within the acceptance radius of the setpoint and slower than STILL_MPS), then
        the position it flies to (at the height flown, for a land), if the way there keeps to the fence.
        False while it waits."""
        heading = s.heading if s.kind != StepKind.TAKEOFF else None
        if heading is None and self._pending_turn is not None:
            heading = self._pending_turn  # the takeoff's, before this item
        if heading is not None and self._new_heading(heading):
            if self.turning or self.turn is not None:
                return False
            if math.dist((x, y, z), self.sp[:3]) > ACCEPT_RADIUS_M or vxy > STILL_MPS:
                return False  # not still yet
            self._turn_to(heading)
            return False
        if self.turning or self.turn is not None:
            return False
        self._pending_turn = None
        if s.kind != StepKind.TAKEOFF:
            gx = self.sp[0] if s.x is None else s.x
            gy = self.sp[1] if s.y is None else s.y
            why = self._crossing(gx, gy)
            if why:  # a fence uploaded since, or a way that cuts a zone's corner: stop before it
                self.state = FlightState.HOVER
                self.alerts.append(f"mission stopped at item {self.seq}: the way there is {why}")
                return False
            self.goal = (gx, gy, self.sp[2] if s.z is None else s.z)
        self._entered = True
        self._held = 0.0
        return True
