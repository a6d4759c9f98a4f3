"""Missions: a QGroundControl .plan or a QGC WPL file up to the vehicle, its mission back, flown or
cleared; the protocol itself is `groundstation.missions`."""

from __future__ import annotations

from pathlib import Path

from groundstation.commands.base import Base, Command, CommandError, UsageError, number
from groundstation.missions import (
    MISSION,
    TYPES,
    MissionClient,
    PlanError,
    PlanUpload,
    load_plan,
    wpl_text,
)
from groundstation.missions import result_name as mission_result
from mavdialect import mavlink as ml
from mavdialect.mission_items import GLOBAL_FRAMES, Item, xy_scale
from mavdialect.wire import FlightState

FRAME_WORDS = {ml.MAV_FRAME_GLOBAL: "alt amsl", ml.MAV_FRAME_GLOBAL_INT: "alt amsl",
               ml.MAV_FRAME_GLOBAL_RELATIVE_ALT: "alt", ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: "alt",
               ml.MAV_FRAME_GLOBAL_TERRAIN_ALT: "agl", ml.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: "agl",
               ml.MAV_FRAME_LOCAL_NED: "D", ml.MAV_FRAME_MISSION: "z"}


class Missions(Base):
    def c_wp(self, a: list[str]) -> str:
        if not a:
            raise UsageError("what: load, list, save, clear, start or set")
        sub, rest = a[0].lower(), a[1:]
        client = MissionClient(self.st.vehicle)
        if sub == "load":
            self._argc(rest, 1)
            try:
                plan = load_plan(Path(rest[0]))
            except PlanError as e:
                raise CommandError(str(e)) from None
            up = client.upload_plan(plan)
            if not up.ok:
                raise CommandError(_not_loaded(up))
            done = [f"{TYPES[t]} {n} item{'s' if n != 1 else ''}" for t, n in up.sent]
            return f"wp load {rest[0]}: uploaded {', '.join(done)}"
        if sub in ("list", "save"):
            self._argc(rest, 0 if sub == "list" else 1)
            r = client.download(MISSION)
            if not r.ok:
                raise CommandError(f"mission download: {mission_result(r.result)}"
                                   + (f" ({'; '.join(r.texts)})" if r.texts else ""))
            if sub == "list":
                return "\n".join([f"mission: {len(r.items)} items", *(_item_line(k, it) for k, it in
                                                                    enumerate(r.items))])
            path = Path(rest[0])
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(wpl_text(r.items))
            except OSError as e:
                raise CommandError(f"cannot write {path}: {e.strerror}") from None
            return f"saved {len(r.items)} mission items to {path}"
        if sub == "clear":
            self._argc(rest, 0, 1)
            which = rest[0].lower() if rest else "mission"
            lists = {name: t for t, name in TYPES.items()} | {"all": ml.MAV_MISSION_TYPE_ALL}
            if which not in lists:
                raise UsageError(f"clear what: {', '.join(lists)}")
            r = client.clear(lists[which])
            if not r.ok:
                raise CommandError(f"{which} clear: {mission_result(r.result)}"
                                   + (f" ({'; '.join(r.texts)})" if r.texts else ""))
            return f"{'mission, fence and rally' if which == 'all' else which} cleared"
        if sub == "start":
            self._argc(rest, 0)
            return self._set_mode("wp start", FlightState.MISSION)
        if sub == "set":
            self._argc(rest, 1)
            n = number(rest[0], "N")
            return self._vcmd(f"next item {n:g}", ml.MAV_CMD_DO_SET_MISSION_CURRENT, n)
        raise UsageError(f"unknown wp command '{a[0]}'")


def _not_loaded(up: PlanUpload) -> str:
    """A plan not loaded: the vehicle's refusal, and what it holds now (all of what it held before, unless
    a list could not be put back)."""
    assert up.refused is not None and up.answer is not None
    r, what = up.answer, TYPES[up.refused]
    why = mission_result(r.result) + (f" ({'; '.join(r.texts)})" if r.texts else "")
    if up.before:
        return (f"nothing uploaded: the vehicle's {what} could not be read first ({why}), to be put back "
                f"if a later list of the plan were refused")
    text = f"{what} upload: {why}"
    if not up.sent:
        return f"{text}; nothing of the plan was uploaded"
    if up.restored:
        text += (f"; the plan is not loaded: {' and '.join(TYPES[t] for t in up.restored)} put back as the "
                 f"vehicle held them (read from it before the upload)")
    for t, back in up.not_restored:
        text += (f"; the {TYPES[t]} could NOT be put back ({mission_result(back.result)}"
                 + (f": {'; '.join(back.texts)}" if back.texts else "") + f"): the vehicle holds this plan's "
                 f"{TYPES[t]}")
    return text


def _item_line(k: int, it: Item) -> str:
    """One mission item, as `wp list` shows it: its command, where (degrees or local metres), its height."""
    e = ml.enums["MAV_CMD"].get(it.command)
    name = e.name.removeprefix("MAV_CMD_") if e is not None else str(it.command)
    frame = FRAME_WORDS.get(it.frame, f"frame {it.frame}")
    unit = xy_scale(it.frame)
    if it.frame in GLOBAL_FRAMES:
        where = "here" if it.x == it.y == 0 else f"{it.x / unit:.7f} {it.y / unit:.7f}"
    elif it.frame == ml.MAV_FRAME_LOCAL_NED:
        where = f"N {it.x / unit:+.2f} E {it.y / unit:+.2f}"
    else:
        where = ""
    params = " ".join(f"p{i}={v:g}" for i, v in enumerate((it.param1, it.param2, it.param3, it.param4), 1)
                      if v != 0)
    return f"{k:3d} {name:<22} {where:<24} {frame} {it.z:g} m {params}".rstrip()


COMMANDS: tuple[Command[Missions], ...] = (
    Command("wp", Missions.c_wp,
            "wp load FILE | list | save FILE | clear [mission|fence|rally|all] | start | set N",
            "missions: upload a QGroundControl .plan (mission, fence, rally) or a QGC WPL file (MAVProxy's), "
            "list or save the vehicle's mission (WPL), clear a list, fly the mission (mode mission), or fly "
            "item N next",
            ("load", "list", "save", "clear", "start", "set")),
)
