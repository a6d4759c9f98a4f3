"""A stored mission flown item by item (`MissionRun`): which item is current, when it is entered (its turn
first, then the way to its position, if that keeps to the fence), when it is reached, and the items that
take no time (a speed, a command for the vehicle link). The flight state machine runs it once a control
period in its mission state, through the `Pilot` it is (the setpoint and its rules), and acts on the
`Outcome`: a return, a landing, a hold."""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import IntEnum
from typing import NamedTuple, Protocol

from firmware_model.app.mission.fence import Zone, crossing
from firmware_model.app.mission.steps import ACCEPT_RADIUS_M, Step, StepKind

STILL_MPS = 0.2  # a mission's turn waits for the aircraft to be this slow, within ACCEPT_RADIUS_M of its
#                  setpoint (the paper's disturbance keeps it moving at some cm/s)


class Rates(Protocol):
    """The height setpoint's rates a takeoff item climbs and descends at (TKOFF_SPD, LAND_SPEED)."""

    @property
    def climb_mps(self) -> float: ...

    @property
    def descend_mps(self) -> float: ...


class Pilot(Protocol):
    """What a mission flies through: the flight state machine's setpoint (paper frame) and its rules."""

    sp: list[float]  # x, y, z, heading: what the controller holds now
    goal: tuple[float, float, float] | None  # a position the setpoint moves to
    dt: float  # the control period, s
    alerts: list[str]  # critical STATUSTEXT for the vehicle link

    @property
    def params(self) -> Rates: ...

    @property
    def zones(self) -> Sequence[Zone]: ...

    @property
    def orienting(self) -> bool: ...

    def say(self, text: str) -> None: ...

    def new_heading(self, heading: float | None) -> bool: ...

    def turn_to(self, heading: float) -> str: ...

    def goal_step(self, speed: float) -> None: ...

    def capped_speed(self, speed: float) -> float: ...


class Outcome(IntEnum):
    """What a mission's control period asks of the flight state machine."""

    FLYING = 0  # the mission flies on
    COMPLETE = 1  # no item left: hold
    RETURN = 2  # a return-to-launch item: return
    LAND = 3  # a land item, over its position: land
    STOPPED = 4  # the way to the item leaves the fence's zones: hold before it (said)


class Progress(NamedTuple):
    """A mission's progress, as MISSION_CURRENT reports it."""

    current: int  # the item flown next, its seq (the count, once the mission is complete)
    total: int  # the count of items
    started: bool  # flown since it was stored (paused, not not started)


class MissionRun:
    """The mission's steps (one per item: its index is the item's seq), the current one, whether it has
    been entered, how long it has held there, the speed a DO_CHANGE_SPEED set (0: WPNAV_SPEED), whether it
    has been flown since it was stored; the items reached and the project's commands due, for the vehicle
    link."""

    def __init__(self) -> None:
        self.steps: list[Step] = []
        self.seq = 0
        self.entered = False
        self.held = 0.0
        self.speed = 0.0
        self.started = False  # flown since it was stored (MISSION_CURRENT: paused, not not started)
        self.pending_turn: float | None = None  # a takeoff item's heading, turned to once at its height
        self.lift_to: float | None = None  # a climb before the current item: started on the ground without
        self.reached: list[int] = []  # a takeoff item, as PX4 climbs to MIS_TAKEOFF_ALT first
        self.actions: list[tuple[int, float, float]] = []

    def load(self, steps: list[Step]) -> None:
        """A new mission stored: it starts from its first item."""
        self.steps = steps
        self.seq = 0
        self.entered = False
        self.speed = 0.0
        self.started = False
        self.lift_to = None

    @property
    def progress(self) -> Progress:
        return Progress(self.seq, len(self.steps), self.started)

    @property
    def climbing(self) -> bool:
        """A takeoff climbs (a takeoff item's, or the one before a mission started on the ground without
        one)."""
        return self.lift_to is not None or (self.seq < len(self.steps)
                                            and self.steps[self.seq].kind == StepKind.TAKEOFF)

    def takes_off_from(self, seq: int) -> bool:
        """The first item from `seq` that flies (not a speed or a command) is a takeoff."""
        flying = (s for s in self.steps[seq:] if s.kind not in (StepKind.SPEED, StepKind.ACTION))
        first = next(flying, None)
        return first is not None and first.kind == StepKind.TAKEOFF

    def begin(self, seq: int, lift_to: float | None = None) -> None:
        """Flown from item `seq`: from its first, at WPNAV_SPEED until a DO_CHANGE_SPEED; after a climb to
        `lift_to` (paper frame z) if given."""
        if seq == 0:
            self.speed = 0.0
        self.seq = seq
        self.started = True
        self.lift_to = lift_to

    def jump(self, seq: int) -> None:
        """Item `seq` next, begun again."""
        self.seq = seq
        self.entered = False

    def take_reached(self) -> list[int]:
        """The items reached since last asked."""
        out, self.reached = self.reached, []
        return out

    def take_actions(self) -> list[tuple[int, float, float]]:
        """The commands (command, param1, param2) the mission's items have made due since last asked."""
        out, self.actions = self.actions, []
        return out

    def next(self) -> None:
        """The current item is done: the next one."""
        self.reached.append(self.seq)
        self.seq += 1
        self.entered = False
        self.held = 0.0
        self.pending_turn = None

    def tick(self, pilot: Pilot, x: float, y: float, z: float, vxy: float) -> Outcome:
        """One control period of the mission: the steps that take no time, then the current item. (x, y, z)
        is the estimate, `vxy` the horizontal speed."""
        if self.lift_to is not None:  # the climb before the first item, straight up
            if self._climb(pilot, self.lift_to):
                pilot.say(f"takeoff complete: {self.lift_to:.2f} m")
                self.lift_to = None
            return Outcome.FLYING
        while self.seq < len(self.steps):
            s = self.steps[self.seq]
            if s.kind == StepKind.SPEED:
                if s.speed >= 0.0:  # (0: WPNAV_SPEED again; below 0: unchanged; above the top: the top)
                    self.speed = pilot.capped_speed(s.speed)
            elif s.kind == StepKind.ACTION:
                self.actions.append(s.action)
            elif s.kind == StepKind.RTL:
                self.next()
                return Outcome.RETURN
            else:
                break
            self.next()
        else:
            return Outcome.COMPLETE
        if not self.entered:
            waiting = self._enter(pilot, s, x, y, z, vxy)
            if waiting is not None:
                return waiting
        sp = pilot.sp
        if s.kind == StepKind.TAKEOFF:
            assert s.z is not None
            if self._climb(pilot, s.z):
                pilot.say(f"takeoff complete: {s.z:.2f} m")
                self.next()
                self.pending_turn = s.heading  # a takeoff's heading: turned to at the height, still
            return Outcome.FLYING
        if pilot.goal is not None or pilot.orienting:
            if pilot.goal is not None and not pilot.orienting:
                pilot.goal_step(self.speed)
            return Outcome.FLYING
        if s.kind == StepKind.LAND:
            self.next()
            return Outcome.LAND
        if s.kind == StepKind.LOITER_UNLIM:
            return Outcome.FLYING
        if self.held == 0.0 and math.dist((x, y, z), sp[:3]) > s.radius_m:
            return Outcome.FLYING  # the setpoint is there: the aircraft not yet
        self.held += pilot.dt
        if self.held >= s.hold_s:
            pilot.say(f"mission item {self.seq} reached")
            self.next()
        return Outcome.FLYING

    @staticmethod
    def _climb(pilot: Pilot, z: float) -> bool:
        """The height setpoint a control period on towards `z` at TKOFF_SPD (LAND_SPEED down); there yet."""
        sp = pilot.sp
        rate = pilot.params.climb_mps if z >= sp[2] else pilot.params.descend_mps
        dz = z - sp[2]
        sp[2] = z if abs(dz) <= rate * pilot.dt else sp[2] + math.copysign(rate * pilot.dt, dz)
        return sp[2] == z

    def _enter(self, pilot: Pilot, s: Step, x: float, y: float, z: float, vxy: float) -> Outcome | None:
        """An item begins: its heading first (the paper's ORIENT turns level and still, so a turn waits for
        the aircraft to be within the acceptance radius of the setpoint and slower than STILL_MPS), then
        the position it flies to (at the height flown, for a land), if the way there keeps to the fence.
        None once entered; while it waits, FLYING; STOPPED before a way out of the fence."""
        heading = s.heading if s.kind != StepKind.TAKEOFF else None
        if heading is None and self.pending_turn is not None:
            heading = self.pending_turn  # the takeoff's, before this item
        if heading is not None and pilot.new_heading(heading):
            if pilot.orienting:
                return Outcome.FLYING
            if math.dist((x, y, z), pilot.sp[:3]) > ACCEPT_RADIUS_M or vxy > STILL_MPS:
                return Outcome.FLYING  # not still yet
            pilot.turn_to(heading)
            return Outcome.FLYING
        if pilot.orienting:
            return Outcome.FLYING
        self.pending_turn = None
        if s.kind != StepKind.TAKEOFF:
            sp = pilot.sp
            gx = sp[0] if s.x is None else s.x
            gy = sp[1] if s.y is None else s.y
            why = crossing(pilot.zones, sp[0], sp[1], gx, gy)
            if why:  # a fence uploaded since, or a way that cuts a zone's corner: stop before it
                pilot.alerts.append(f"mission stopped at item {self.seq}: the way there is {why}")
                return Outcome.STOPPED
            pilot.goal = (gx, gy, sp[2] if s.z is None else s.z)
        self.entered = True
        self.held = 0.0
        return None
