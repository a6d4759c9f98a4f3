"""Mission: the stored mission flown item by item (`firmware_model.app.mission.execution` steps it); its
end holds, its return and land items return and land, a way out of the fence stops it holding. And the
mission's commands: its start, and the item it flies next."""

from __future__ import annotations

from firmware_model.app.flight.answers import Answer
from firmware_model.app.flight.modes.base import Estimate, Mode
from firmware_model.app.flight.params import CEILING_M
from firmware_model.app.flight.vehicle import AIRBORNE, Vehicle
from firmware_model.app.mission import Outcome
from mavdialect.wire import FlightState, Result


class Mission(Mode):
    def enter(self) -> None:
        """What was flown stops; the current item begins again."""
        v = self.vehicle
        v.vel = v.goal = None
        v.returning = False
        v.mission.entered = False

    def exit(self) -> None:
        self.vehicle.mission.entered = False  # a mission left here starts its item again

    def run(self, est: Estimate) -> None:
        v = self.vehicle
        outcome = v.mission.tick(v, est.x, est.y, est.z, est.vxy)
        if outcome == Outcome.RETURN:
            v.switch(FlightState.HOVER)  # holding, if the return is refused
            v.rtl()
        elif outcome == Outcome.LAND:
            v.land()
        elif outcome == Outcome.COMPLETE:
            v.switch(FlightState.HOVER)
            v.goal = None
            v.say("mission complete: holding")
        elif outcome == Outcome.STOPPED:
            v.switch(FlightState.HOVER)


def start(v: Vehicle, z_now: float, first: int | None) -> Answer:
    """The mission flown from item `first`, or from its current item (from the first once it is
    complete); a refusal leaves the current item as it was. Armed on the ground it takes off from `z_now`
    (the height estimate): by its takeoff item, or, if the first item that flies is not one, straight up to
    MIS_TAKEOFF_ALT first, as PX4 does; in the air it starts where the aircraft is."""
    run = v.mission
    if not run.steps:
        return Answer(Result.DENIED, "mission refused: no mission stored (upload one first)")
    if v.state == FlightState.MISSION:
        if first is not None:
            run.seq = first
        return Answer(Result.ACCEPTED, "already flying the mission")
    if "fix" in v.faults:
        return Answer(Result.DENIED, "mission refused: the position fix is lost")
    seq = run.seq if first is None else first
    seq = 0 if seq >= len(run.steps) else seq
    lift_to = None
    if v.on_ground:  # armed, or offboard on the ground
        v.sp[2] = max(0.0, z_now)
        if not run.takes_off_from(seq):
            p = v.params
            lift_to = v.sp[2] + p.takeoff_alt_m
            top = p.max_alt_m if p.fence else CEILING_M
            if lift_to > top:
                return Answer(Result.DENIED, f"mission refused: its takeoff to MIS_TAKEOFF_ALT, "
                                             f"{p.takeoff_alt_m:g} m, is above {top:g} m")
    elif v.state not in AIRBORNE:
        return Answer(Result.DENIED, f"mission refused: not armed or flying ({v.name})")
    run.begin(seq, lift_to)
    v.switch(FlightState.MISSION)
    v.say(f"mission: item {run.seq} of {len(run.steps)}"
          + ("" if lift_to is None else f", after a takeoff to {lift_to:.2f} m (MIS_TAKEOFF_ALT)"))
    return Answer(Result.ACCEPTED, "mission")


def set_current(v: Vehicle, seq: int) -> Answer:
    """Item `seq` flown next (-1 keeps the current one); not during a mission's takeoff."""
    run = v.mission
    if seq == -1:
        return Answer(Result.ACCEPTED, f"mission item {run.seq} next")
    if not 0 <= seq < len(run.steps):
        return Answer(Result.FAILED, f"mission item {seq} does not exist (the mission has {len(run.steps)})")
    if v.state == FlightState.MISSION and run.climbing:
        return Answer(Result.TEMPORARILY_REJECTED, "mission item refused: the takeoff is not over")
    run.jump(seq)
    if v.state == FlightState.MISSION:
        v.goal = None
    return Answer(Result.ACCEPTED, f"mission item {seq} next")
