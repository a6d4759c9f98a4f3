"""The setpoint the controller holds (paper frame: x north, y west, z up, the heading) and how the
flight's modes move it: to a goto's position in a straight line at WPNAV_SPEED, home at the return speed,
and the paper's ORIENT for a new heading (the firmware turns level and still, then holds it)."""

from __future__ import annotations

import math

from firmware_model.app.flight.params import TOP_SPEED_MPS, FlightParams
from mavdialect import ned

HEADING_TOL_RAD = math.radians(1.0)  # a heading this close to the one held is no turn (a stream repeats it)
FLOOR_M = 0.1  # the lowest height setpoint hover flies (a velocity's floor); offboard goes on to the ground
TILT_SLEW_RAD_S = 1.0  # an attitude setpoint's roll and pitch are flown towards at this rate, never a step


def thrust_climb(thrust: float, hover: float, speed: float) -> float:
    """The climb rate (m/s, up) a normalized thrust asks: MPC_THR_HOVER holds the height, 1 climbs and 0
    descends at `speed`, linearly between, as ArduPilot reads SET_ATTITUDE_TARGET's thrust by default (the
    paper's height loop keeps the height; it is handed a climb, not a collective)."""
    if thrust >= hover:
        return (thrust - hover) / (1.0 - hover) * speed
    return (thrust - hover) / hover * speed


class Guidance:
    """The setpoint and its motion; the flight state machine is one (`firmware_model.app.flight.Flight`)."""

    def __init__(self, dt: float, params: FlightParams) -> None:
        self.dt = dt
        self._params = params
        self.sp = [0.0, 0.0, 0.0, 0.0]  # x, y, z, heading: what the controller holds now
        self.vel: tuple[float, float, float] | None = None  # a velocity setpoint moves sp at this rate
        self.goal: tuple[float, float, float] | None = None  # a position: sp moves to it at WPNAV_SPEED
        self.goal_mps = 0.0  # a reposition's ground speed for its goal (0: WPNAV_SPEED); a new state ends it
        # an attitude setpoint: phi, theta (paper frame, rad) and the climb (m/s) its thrust asks; the
        # position is not held, and the tilt flown (phi, theta) moves to the one asked at TILT_SLEW_RAD_S
        self.att: tuple[float, float, float] | None = None
        self.tilt = (0.0, 0.0)
        self.turn: float | None = None  # a heading asked for: the firmware turns to it (ORIENT), holds it
        self.turning = False
        self.events: list[str] = []  # STATUSTEXT for the vehicle link to send

    # ---- what the vehicle link and the firmware read and set
    @property
    def params(self) -> FlightParams:
        """The parameters flown by (the vehicle's parameters set them: `set_params`)."""
        return self._params

    def set_params(self, params: FlightParams) -> None:
        """New parameters, from the next control period on (a live parameter set)."""
        self._params = params

    @property
    def setpoint(self) -> tuple[float, float, float]:
        """Where the controller holds the aircraft now (x, y, z)."""
        return self.sp[0], self.sp[1], self.sp[2]

    @property
    def target_position(self) -> tuple[float, float, float]:
        """Where the aircraft flies to: a goto's position, else the setpoint held."""
        return self.goal if self.goal is not None else self.setpoint

    @property
    def target_velocity(self) -> tuple[float, float, float] | None:
        """How the setpoint moves now: a velocity setpoint's, or towards a goto's position at WPNAV_SPEED
        (None: it does not move)."""
        return self.vel if self.vel is not None else self.goal_velocity()

    @property
    def attitude_target(self) -> tuple[float, float] | None:
        """The roll and pitch the controller flies instead of its outer loop's (None: the outer loop's)."""
        return self.tilt if self.att is not None else None

    def tilt_step(self, phi: float, theta: float) -> None:
        """The tilt flown one control period towards (phi, theta), at TILT_SLEW_RAD_S."""
        step = TILT_SLEW_RAD_S * self.dt
        self.tilt = (self.tilt[0] + max(-step, min(step, phi - self.tilt[0])),
                     self.tilt[1] + max(-step, min(step, theta - self.tilt[1])))

    def take_turn(self) -> float | None:
        """The heading a turn asks for, handed to the controller (its ORIENT): from now on the flight is
        turning, until `turned`. None if no turn is asked for."""
        heading = self.turn
        if heading is not None:
            self.turn, self.turning = None, True
        return heading

    def turned(self, psi: float) -> None:
        """The turn is over (the controller left ORIENT): it holds this heading now."""
        self.turning = False
        self.say(f"turned: holding yaw {math.degrees(ned.yaw_to_ned(psi)):.0f} deg")

    # ---- what the modes move it with
    def say(self, text: str) -> None:
        """A STATUSTEXT (info) for the vehicle link to send."""
        self.events.append(text)

    @property
    def orienting(self) -> bool:
        """A turn asked for or under way: the paper's ORIENT, which has no lateral control."""
        return self.turning or self.turn is not None

    def new_heading(self, heading: float | None, held: float | None = None) -> bool:
        """A heading far enough from the one held (sp's, or `held`) to be a turn."""
        ref = self.sp[3] if held is None else held
        return heading is not None and abs(ned.wrap_pi(heading - ref)) >= HEADING_TOL_RAD

    def turn_to(self, heading: float) -> str:
        """The paper's ORIENT to `heading`: the firmware turns there (level, still) and holds it; said."""
        self.sp[3] = heading
        self.turn = heading
        text = f"turning to yaw {math.degrees(ned.yaw_to_ned(heading)):.0f} deg"
        self.say(text)
        return text

    def goal_velocity(self) -> tuple[float, float, float] | None:
        """How the setpoint moves towards a goto's position now (None: it does not: none, or a turn first)."""
        if self.goal is None or self.orienting:
            return None
        d = [g - s for g, s in zip(self.goal, self.sp[:3], strict=True)]
        n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        if n == 0.0:
            return None
        k = (self.goal_mps or self._params.max_speed_mps) / n
        return d[0] * k, d[1] * k, d[2] * k

    def capped_speed(self, speed: float) -> float:
        """A speed a mission asks for (DO_CHANGE_SPEED), flown at most at the airframe's top speed; a cap
        is said, as PX4 caps at MPC_XY_VEL_MAX rather than refuse."""
        if speed <= TOP_SPEED_MPS:
            return speed
        self.say(f"speed {speed:g} m/s capped at {TOP_SPEED_MPS:g} m/s, the airframe's top speed")
        return TOP_SPEED_MPS

    def goal_step(self, speed: float = 0.0) -> None:
        """The setpoint towards the position asked for, in a straight line at WPNAV_SPEED (or `speed`, or a
        reposition's): the
        paper's controller, designed for hover, is never handed a step of metres (with the disturbance one
        such step rolled it past 1.2 rad)."""
        assert self.goal is not None
        d = [g - s for g, s in zip(self.goal, self.sp[:3], strict=True)]
        n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        step = (speed or self.goal_mps or self._params.max_speed_mps) * self.dt
        if n <= step:
            self.sp[0], self.sp[1], self.sp[2] = self.goal
            self.goal = None
        else:
            for i in range(3):
                self.sp[i] += d[i] / n * step

    def return_step(self, to: tuple[float, float]) -> bool:
        """The setpoint towards `to` at the return speed, at its height; True on arrival."""
        dx, dy = to[0] - self.sp[0], to[1] - self.sp[1]
        d = math.hypot(dx, dy)
        step = self._params.return_mps * self.dt
        if d <= step:
            self.sp[0], self.sp[1] = to
            return True
        self.sp[0] += dx / d * step
        self.sp[1] += dy / d * step
        return False

