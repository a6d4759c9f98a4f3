"""The client flows of MAVSDK-Python's examples, as scripts of our own, written once for both bindings
(tests/mavsdk_clients.py `Client`): what each calls is the examples' calls; what each checks is what the
example only prints or leaves to the eye, as figures with a bar. Each flight starts on the ground after
the examples' health wait and, where it lands, ends landed (`in_air` false) and disarmed. Each returns
its figures (printed by the tests, quoted in docs/clients.md)."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path
from typing import Any, NamedTuple

from mavdialect.geo import Origin, to_global, to_local
from tests import ROOT
from tests.mavsdk_clients import SPEED, SPEED_STREAM, Client, FlowError, Now, result_name

Figures = dict[str, Any]

POS_TOL = 0.2  # m: a position reached (the paper's disturbance, real sensors: hover is a few cm RMS)
YAW_TOL = 5.0  # deg
ALT_TOL = 0.3  # m: an altitude reached
VEL_TOL = 0.25  # m/s: a velocity flown, measured over seconds of flight
HOME_TOL = 1.0  # m: landed where it took off


def dist(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    return math.dist(a, b)


def yaw_err(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


async def ready(c: Client) -> Figures:
    """As every example waits: a global position estimate and a home (MAVSDK's health)."""
    t0 = c.now().t
    while not all(await c.health()):
        if c.now().t - t0 > 60:
            raise c.fail(f"health: global position and home not OK in 60 s: {await c.health()}")
        await asyncio.sleep(0.2)
    return {"ready_t_s": round(c.now().t, 1)}


async def offboard_on_the_ground(c: Client, setter: str, still: Any) -> None:
    """As the examples begin offboard: ready, armed on the ground, a first setpoint that keeps it still
    (`setter` with `still`), Offboard.start(), and the vehicle in OFFBOARD."""
    await ready(c)
    await c.call("action", "arm")
    await c.call("offboard", setter, still)
    await c.call("offboard", "start")
    await c.until(lambda n: n.mode == "OFFBOARD", 5, "OFFBOARD after Offboard.start() on the ground")


async def home(c: Client) -> Origin:
    """The home the vehicle reports (HOME_POSITION), the origin of its local frame."""
    t0 = c.now().t
    while True:
        h = await c.home()
        if all(math.isfinite(v) for v in h):
            return Origin(*h)
        if c.now().t - t0 > 30:
            raise c.fail("no HOME_POSITION in 30 s")
        await asyncio.sleep(0.2)


async def landed_and_disarmed(c: Client, within: float, at: tuple[float, float] | None = None) -> Figures:
    """The end of every flight that lands: `in_air` false, then disarmed; within HOME_TOL of `at`
    (north, east) where the flow says where."""
    n = await c.until(lambda n: n.in_air is False, within, "in_air false after the landing")
    n = await c.until(lambda n: n.armed is False, 15, "disarmed after touchdown")
    if at is not None:
        assert dist(n.ned[:2], at) < HOME_TOL, c.fail(f"landed {dist(n.ned[:2], at):.2f} m from {at}")
    return {"landed_from_home_m": round(math.hypot(*n.ned[:2]), 2)}


async def hold_then_land(c: Client, within: float, at: tuple[float, float] | None = None) -> Figures:
    """Offboard.stop() (HOLD), Action.land(), landed (at `at`) and disarmed."""
    await c.call("offboard", "stop")
    await c.until(lambda n: n.mode == "HOLD", 10, "HOLD after Offboard.stop()")
    await c.call("action", "land")
    return await landed_and_disarmed(c, within, at)


# --- the flows that need no flight ------------------------------------------------------------------

async def info_params_gripper(c: Client) -> Figures:
    """firmware_version, all_params and gripper: Info.get_version, Param.get_all_params, Gripper
    grab then release of instance 1."""
    v = await c.call("info", "get_version")
    ps = await c.call("param", "get_all_params", timeout=60)
    await c.call("gripper", "grab", 1)
    await c.call("gripper", "release", 1)
    n_params = len(ps.int_params) + len(ps.float_params)
    assert n_params > 20, c.fail(f"only {n_params} parameters")
    return {"version": f"{v.flight_sw_major}.{v.flight_sw_minor}.{v.flight_sw_patch}", "params": n_params}


# the example's square, degrees about home: +-11 m north, +-7.5 m east
FENCE_SQUARE = ((-1e-4, -1e-4), (1e-4, -1e-4), (1e-4, 1e-4), (-1e-4, 1e-4))


async def geofence(c: Client) -> Figures:
    """geofence: an inclusion square of +-0.0001 deg about home and the example's `Circle(Point(0, 0),
    0, INCLUSION)`, a zero radius meaning no circle. MAVSDK 4's Geofence plugin refuses a zero radius
    itself (INVALID_ARGUMENT, nothing sent: docs/clients.md), so the same items go up as MissionRaw
    fence items, as MAVSDK's Geofence assembles them; downloaded back the same; then, with
    FENCE_ENABLE 1, a goto inside the square is flown and one outside it refused, which a zero circle
    at 0, 0 kept as a circle would not allow (nothing would be inside); landed, disarmed."""
    g, o = c.mod("geofence"), await home(c)
    pts = [(o.lat + a, o.lon + b) for a, b in FENCE_SQUARE]
    data = g.GeofenceData([g.Polygon([g.Point(*p) for p in pts], g.FenceType.INCLUSION)],
                          [g.Circle(g.Point(0, 0), 0, g.FenceType.INCLUSION)])
    try:
        await c.do("geofence", "upload_geofence", data)
        plugin = "SUCCESS"
    except FlowError:
        raise
    except Exception as e:
        plugin = result_name(e)
    before = await _fence_items(c)
    expect = {"SUCCESS": len(pts) + 1, "INVALID_ARGUMENT": 0}  # the refusal is MAVSDK's: nothing sent
    assert expect.get(plugin) == len(before), c.fail(f"Geofence.upload_geofence: {plugin}, the vehicle "
                                                     f"holds {len(before)} fence items")
    r = c.mod("mission_raw")
    fence = 1  # MAV_MISSION_TYPE_FENCE
    items = [r.MissionItem(k, 5, 5001, int(k == 0), 0, 4.0, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7),
                           0.0, fence) for k, (lat, lon) in enumerate(pts)]
    items.append(r.MissionItem(4, 5, 5003, 0, 0, 0.0, 0.0, 0.0, 0.0, 0, 0, 0.0, fence))
    await c.call("mission_raw", "upload_geofence", items, timeout=60)
    back = await _fence_items(c)
    fields = ("seq", "command", "param1", "x", "y")

    def rows(its: Any) -> list[list[Any]]:
        return [[getattr(i, k) for k in fields] for i in its]

    assert rows(back) == rows(items), c.fail(f"the fence downloaded differs: {rows(back)}")
    await c.call("param", "set_param_float", "FENCE_ENABLE", 1.0)
    f = await ready(c)
    await c.call("action", "arm")
    await c.call("action", "takeoff")
    await c.settle(lambda n: n.mode == "HOLD" and n.alt_rel > 1.5, 2, 40, "held after the takeoff")
    inside = to_global(o, 5.0, 3.0, -2.0)
    await c.call("action", "goto_location", *inside, 0.0)
    n = await c.settle(lambda n: dist(n.ned[:2], (5.0, 3.0)) < 0.3, 2, 40, "the goto inside the fence flown")
    outside = to_global(o, 15.0, 3.0, -2.0)  # within FENCE_RADIUS (20 m), beyond the square
    try:
        await c.do("action", "goto_location", *outside, 0.0)
        refused = "ACCEPTED"
    except FlowError:
        raise
    except Exception as e:
        refused = result_name(e)
    await c.fly(1.0)
    assert refused == "COMMAND_DENIED", c.fail(f"a goto outside the fence: {refused}")
    assert dist(c.now().ned[:2], (5.0, 3.0)) < 0.5, c.fail("moved after the refused goto")
    await c.call("action", "land")
    f |= await landed_and_disarmed(c, 60, at=(5.0, 3.0))
    await c.call("param", "set_param_float", "FENCE_ENABLE", 0.0)
    return f | {"plugin_zero_circle": plugin, "fence_items": len(back), "goto_outside": refused,
                "inside_error_m": round(dist(n.ned[:2], (5.0, 3.0)), 2)}


async def _fence_items(c: Client) -> list[Any]:
    """The fence the vehicle holds (MissionRaw.download_geofence; none is an empty list)."""
    try:
        return list(await c.do("mission_raw", "download_geofence", timeout=60))
    except FlowError:
        raise
    except Exception as e:
        if result_name(e) == "NO_MISSION_AVAILABLE":
            return []
        raise c.fail(f"download_geofence -> {result_name(e)}") from e


# --- arm, take off, land ----------------------------------------------------------------------------

async def takeoff_and_land(c: Client, alt: float = 10.0) -> Figures:
    """takeoff_and_land and telemetry_takeoff_and_land: set_takeoff_altitude(10), arm, takeoff, held at
    10 m in HOLD with in_air true; land; in_air false; disarmed at home."""
    f = await ready(c)
    start = c.now().ned[:2]
    await c.call("action", "set_takeoff_altitude", alt)
    got = await c.call("action", "get_takeoff_altitude")
    assert abs(got - alt) < 1e-3, c.fail(f"get_takeoff_altitude() = {got}")
    await c.call("action", "arm")
    await c.call("action", "takeoff")
    n = await c.settle(lambda n: n.mode == "HOLD" and abs(n.alt_rel - alt) < ALT_TOL, 3, alt / 0.3 + 20,
                       f"held at {alt:g} m in HOLD after the takeoff")
    assert n.in_air, c.fail("in_air false at altitude")
    f |= {"alt_m": round(n.alt_rel, 2), "climb_s": round(n.t - f["ready_t_s"], 1)}
    await c.call("action", "land")
    return f | await landed_and_disarmed(c, alt / 0.2 + 20, at=start)


# --- Offboard from the ground -----------------------------------------------------------------------

async def offboard_loss_for_speed(c: Client) -> Figures:
    """COM_OF_LOSS_T for a sim faster than real time: MAVSDK streams at 20 Hz of wall time, so at N x
    the vehicle sees 20 / N setpoints a second, and its 1 s is 1 / N s of wall time; 0.6 N s keeps
    0.6 s of wall time and 12 setpoints (tests/mavsdk_clients.py, SPEED_STREAM)."""
    loss = max(1.0, c.speed * 0.6)
    await c.call("param", "set_param_float", "COM_OF_LOSS_T", loss)
    got = await c.call("param", "get_param_float", "COM_OF_LOSS_T")
    assert abs(got - loss) < 1e-3, c.fail(f"COM_OF_LOSS_T is {got}")
    return {"COM_OF_LOSS_T_s": loss}


async def offboard_position(c: Client) -> Figures:
    """offboard_position_ned: armed on the ground, a first setpoint, Offboard.start() there; up 3 m, 4 m
    north turning east (yaw 90), 4 m east, back over home facing north; each reached within POS_TOL
    (and YAW_TOL); stop, land."""
    o = c.mod("offboard")
    await offboard_on_the_ground(c, "set_position_ned", o.PositionNedYaw(0.0, 0.0, 0.0, 0.0))
    worst = 0.0
    for ned, yaw in (((0.0, 0.0, -3.0), 0.0), ((4.0, 0.0, -3.0), 90.0), ((4.0, 4.0, -3.0), 90.0),
                     ((0.0, 0.0, -3.0), 0.0)):
        await c.call("offboard", "set_position_ned", o.PositionNedYaw(*ned, yaw))

        def there(n: Now, p: tuple[float, float, float] = ned, y: float = yaw) -> bool:
            return dist(n.ned, p) < POS_TOL and yaw_err(n.yaw, y) < YAW_TOL

        n = await c.settle(there, 2, 60, f"{ned} yaw {yaw:g} reached")
        worst = max(worst, dist(n.ned, ned))
    return {"worst_error_m": round(worst, 3)} | await hold_then_land(c, 60, at=(0.0, 0.0))


async def _velocity(c: Client, legs: list[tuple[Any, float, tuple[float, float, float] | None]],
                    setter: str) -> Figures:
    """Each leg: a setpoint; the NED velocity `expect` reached within `seconds` and then flown 2 s, its
    mean from the positions within VEL_TOL (None: `seconds` flown unchecked, a turn)."""
    worst = 0.0
    for sp, seconds, expect in legs:
        await c.call("offboard", setter, sp)
        if expect is None:
            await c.fly(seconds)
            continue
        def flying(n: Now, e: tuple[float, float, float] = expect) -> bool:
            return dist(n.vel, e) < VEL_TOL

        a = await c.settle(flying, 1, seconds, f"{sp}: {expect} m/s")
        b = await c.fly(2.0)
        v = tuple((q - p) / (b.t - a.t) for p, q in zip(a.ned, b.ned, strict=True))
        err = dist(v, expect)
        worst = max(worst, err)
        assert err < VEL_TOL, c.fail(f"{sp}: flew {[round(x, 2) for x in v]} m/s, not {expect}")
    return {"worst_velocity_error_m_s": round(worst, 3)}


async def offboard_velocity_ned(c: Client) -> Figures:
    """offboard_velocity_ned: from the ground, up at 1 m/s, north then east at 1.5 m/s, back south-west,
    stopped, down at 0.5 m/s; each velocity measured from the positions; stop, land."""
    o = c.mod("offboard")
    V = o.VelocityNedYaw
    await offboard_on_the_ground(c, "set_velocity_ned", V(0.0, 0.0, 0.0, 0.0))
    f = await _velocity(c, [(V(0.0, 0.0, -1.0, 0.0), 10, (0.0, 0.0, -1.0)),
                            (V(1.5, 0.0, 0.0, 0.0), 10, (1.5, 0.0, 0.0)),
                            (V(0.0, 1.5, 0.0, 0.0), 10, (0.0, 1.5, 0.0)),
                            (V(-1.5, -1.5, 0.0, 0.0), 10, (-1.5, -1.5, 0.0)),
                            (V(0.0, 0.0, 0.0, 0.0), 10, (0.0, 0.0, 0.0)),
                            (V(0.0, 0.0, 0.5, 0.0), 10, (0.0, 0.0, 0.5))], "set_velocity_ned")
    return f | await hold_then_land(c, 60)


async def offboard_velocity_body(c: Client) -> Figures:
    """offboard_velocity_body: from the ground, up at 1 m/s in the body frame; turned to face east (a
    position setpoint with yaw 90: the vehicle refuses a yaw rate, docs/clients.md); forward and right
    at 1.5 m/s, which must be east and south; back over home facing north; stop, land."""
    o = c.mod("offboard")
    B, P = o.VelocityBodyYawspeed, o.PositionNedYaw
    await offboard_on_the_ground(c, "set_velocity_body", B(0.0, 0.0, 0.0, 0.0))
    f = await _velocity(c, [(B(0.0, 0.0, -1.0, 0.0), 10, (0.0, 0.0, -1.0)),
                            (B(0.0, 0.0, 0.0, 0.0), 10, (0.0, 0.0, 0.0))], "set_velocity_body")
    here = c.now().ned
    await c.call("offboard", "set_position_ned", P(*here, 90.0))
    n = await c.settle(lambda n: yaw_err(n.yaw, 90.0) < YAW_TOL and math.hypot(*n.vel) < 0.1, 1, 30,
                       "turned to face east")
    r = math.radians(n.yaw)
    fwd, right = (1.5 * math.cos(r), 1.5 * math.sin(r), 0.0), (-1.5 * math.sin(r), 1.5 * math.cos(r), 0.0)
    f |= await _velocity(c, [(B(1.5, 0.0, 0.0, 0.0), 10, fwd),
                             (B(0.0, 1.5, 0.0, 0.0), 10, right),
                             (B(0.0, 0.0, 0.0, 0.0), 10, (0.0, 0.0, 0.0))], "set_velocity_body")
    await c.call("offboard", "set_position_ned", P(0.0, 0.0, here[2], 0.0))
    await c.settle(lambda n: math.hypot(*n.ned[:2]) < POS_TOL and yaw_err(n.yaw, 0.0) < YAW_TOL, 1, 40,
                   "back over home facing north")
    return f | {"yaw_east_deg": round(n.yaw, 1)} | await hold_then_land(c, 60, at=(0.0, 0.0))


async def offboard_attitude(c: Client) -> Figures:
    """offboard_attitude: from the ground, level at a climbing thrust, then rolled right and left by 10
    deg, level again; the vehicle climbs, rolls as asked and drifts the way it leans; stop (HOLD),
    land."""
    o = c.mod("offboard")
    A = o.Attitude
    await offboard_on_the_ground(c, "set_attitude", A(0.0, 0.0, 0.0, 0.0))
    await c.call("offboard", "set_attitude", A(0.0, 0.0, 0.0, 0.7))
    n = await c.until(lambda n: n.alt_rel > 3.0, 20, "a climb at thrust 0.7")
    f: Figures = {"climbed_m": round(n.alt_rel, 2)}
    for roll, sign in ((10.0, 1.0), (-10.0, -1.0)):
        a = c.now()
        await c.call("offboard", "set_attitude", A(roll, 0.0, 0.0, 0.6))
        b = await c.fly(2.0)
        assert abs(b.roll - roll) < 3.0, c.fail(f"rolled {b.roll:.1f} deg, not {roll:g}")
        assert sign * (b.vel[1] - a.vel[1]) > 0.2, c.fail(f"roll {roll:g}: no drift east/west")
        f[f"roll_{roll:+g}_deg"] = round(b.roll, 1)
    await c.call("offboard", "set_attitude", A(0.0, 0.0, 0.0, 0.6))
    await c.fly(2.0)
    return f | await hold_then_land(c, 90)


# --- goto, orbit ------------------------------------------------------------------------------------

GOTO_NED = (15.0, -20.0, -10.0)  # 25 m north-west of home, 10 m up
ORBIT_R, ORBIT_V = 10.0, 2.0


async def goto_and_orbit(c: Client) -> Figures:
    """goto and do_orbit: takeoff (MAVSDK's default altitude), goto_location 25 m away 10 m up; held
    there within 0.5 m; an orbit of radius 10 m at 2 m/s, front to the centre, about a centre 10 m north;
    one whole turn within 1 m of the circle, 0.5 m/s of the speed and 0.5 m of the height;
    return_to_launch: home, landed, disarmed."""
    f = await ready(c)
    o = await home(c)
    await c.call("action", "arm")
    await c.call("action", "takeoff")
    takeoff_alt = await c.call("action", "get_takeoff_altitude")
    await c.settle(lambda n: n.mode == "HOLD" and abs(n.alt_rel - takeoff_alt) < ALT_TOL, 2, 60,
                   f"held at the takeoff altitude {takeoff_alt:g} m")
    lat, lon, alt = to_global(o, *GOTO_NED)
    await c.call("action", "goto_location", lat, lon, alt, 0.0)

    def off(n: Now, p: tuple[float, float, float] = GOTO_NED) -> float:
        return dist(n.ned, p)

    n = await c.settle(lambda n: off(n) < 0.5, 3, 120, f"goto_location's {GOTO_NED} reached")
    f |= {"goto_error_m": round(off(n), 3), "takeoff_alt_m": takeoff_alt}
    centre = (GOTO_NED[0] + ORBIT_R, GOTO_NED[1])
    clat, clon, _ = to_global(o, *centre, 0.0)
    a = c.mod("action")
    await c.call("action", "do_orbit", ORBIT_R, ORBIT_V, a.OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER,
                 clat, clon, alt)
    f |= await _orbit(c, centre, -GOTO_NED[2])
    await c.call("action", "return_to_launch")
    return f | await landed_and_disarmed(c, 400, at=(0.0, 0.0))


async def _orbit(c: Client, centre: tuple[float, float], alt: float) -> Figures:
    """One whole turn about `centre` once on the circle: radius, speed, height and heading, worst over
    the turn. The heading is held, not turned to the centre: the vehicle says so when it takes the
    orbit (the paper's law turns only level and still, docs/clients.md)."""
    def radius(n: Now) -> float:
        return math.hypot(n.ned[0] - centre[0], n.ned[1] - centre[1])

    def angle(n: Now) -> float:
        return math.atan2(n.ned[1] - centre[1], n.ned[0] - centre[0])

    await c.settle(lambda n: n.mode != "HOLD" and abs(radius(n) - ORBIT_R) < 1.0, 3, 60, "on the circle")
    turned, last, worst = 0.0, angle(c.now()), {"radius": 0.0, "speed": 0.0, "alt": 0.0, "yaw": 0.0}
    t0, heading = c.now().t, c.now().yaw
    while abs(turned) < 2 * math.pi:
        n = await c.fly(0.2)
        step = (angle(n) - last + math.pi) % (2 * math.pi) - math.pi
        turned, last = turned + step, angle(n)
        for k, e in (("radius", abs(radius(n) - ORBIT_R)), ("speed", abs(math.hypot(*n.vel[:2]) - ORBIT_V)),
                     ("alt", abs(n.alt_rel - alt)), ("yaw", yaw_err(n.yaw, heading))):
            worst[k] = max(worst[k], e)
        if n.t - t0 > 3 * 2 * math.pi * ORBIT_R / ORBIT_V:
            raise c.fail(f"the orbit turned {math.degrees(turned):.0f} deg in {n.t - t0:.0f} s")
    assert worst["radius"] < 1.0 and worst["speed"] < 0.5 and worst["alt"] < 0.5 and worst["yaw"] < YAW_TOL, \
        c.fail(f"orbit off: {worst}")
    return {f"orbit_worst_{k}": round(v, 2) for k, v in worst.items()} | {
        "orbit_turn_s": round(c.now().t - t0, 1)}


# --- missions ---------------------------------------------------------------------------------------

# The paper's aircraft climbs at 0.5 m/s, lands at 0.3 m/s and flies at 2 m/s by default: a 50 m plan is
# seven minutes of flight. The mission flights first set the climb to its upper bound and the descent
# to 1 m/s, as a user sets PX4's MPC_* speeds, and the speed to the plan's hoverSpeed (a .plan carries
# it as no item), so that they take two.
MISSION_SPEEDS = {"TKOFF_SPD": 2.0, "LAND_SPEED": 1.0, "WPNAV_SPEED": 5.0}


async def mission_speeds(c: Client) -> Figures:
    """MISSION_SPEEDS, set with Param.set_param_float and read back."""
    for name, v in MISSION_SPEEDS.items():
        await c.call("param", "set_param_float", name, v)
        got = await c.call("param", "get_param_float", name)
        assert abs(got - v) < 1e-3, c.fail(f"{name} is {got}, not {v}")
    return dict(MISSION_SPEEDS)


# ours, of example-mission.plan's size: a takeoff to 50 m, three waypoints 100 m and 50 m apart, a
# return; two rally points
PLAN = ROOT / "tests/plans/box_at_px4_home.plan"

# mission.py's three waypoints (about PX4 SITL's home, to 8 decimals: a millimetre), ours at 25 m and 10 m/s
FLY_THROUGH_M = 3.0  # the acceptance radius MAVSDK's Mission sends for a fly-through waypoint (param2)
MISSION_WPS = ((47.39803986, 8.54557254), (47.39803622, 8.54501464), (47.39782562, 8.54500928))


async def mission(c: Client, alt: float = 25.0, speed: float = 10.0) -> Figures:
    """mission: three fly-through waypoints at 25 m and 10 m/s, return to launch after; armed on the
    ground and started there (the vehicle climbs to MIS_TAKEOFF_ALT first, as PX4); the progress runs
    to the end, each waypoint passed within MAVSDK's fly-through acceptance radius (3 m), the legs
    flown at 10 m/s (a top speed of 8.5 - 10.5 m/s: legs of 23 to 44 m leave little to cruise); home,
    landed, disarmed."""
    m, o = c.mod("mission"), await home(c)
    nan = float("nan")
    items = [m.MissionItem(lat, lon, alt, speed, True, nan, nan, m.MissionItem.CameraAction.NONE, nan, nan,
                           nan, nan, nan, m.MissionItem.VehicleAction.NONE) for lat, lon in MISSION_WPS]
    await c.call("mission", "set_return_to_launch_after_mission", True)
    await c.call("mission", "upload_mission", m.MissionPlan(items), timeout=60)
    c.watch_progress("mission")
    f = await ready(c)
    await c.call("action", "arm")
    await c.call("mission", "start_mission")
    wps = [to_local(o, lat, lon, o.alt + alt) for lat, lon in MISSION_WPS]
    f |= await _track(c, wps, "progress", len(items), 600, FLY_THROUGH_M)
    top = f["top_speed_m_s"]
    assert speed - 1.5 < top < speed + 0.5, c.fail(f"the legs flown at {top} m/s, not {speed}")
    return f | await landed_and_disarmed(c, 400, at=(0.0, 0.0))


async def _track(c: Client, wps: list[tuple[float, float, float]], which: str, total: int,
                 within: float, accept: float = 2.0) -> Figures:
    """The flight until the vehicle is back on the ground: the closest pass to each waypoint (within
    `accept`), the highest speed, and the progress seen (`which`: Mission's or MissionRaw's) reaching
    `total`."""
    closest, top, seen = [math.inf] * len(wps), 0.0, list[tuple[int, int]]()
    t0 = c.now().t
    while True:
        n = await c.fly(0.2)
        closest = [min(d, dist(n.ned, w)) for d, w in zip(closest, wps, strict=True)]
        top = max(top, math.hypot(*n.vel[:2]))
        p = getattr(n, which)
        if not seen or seen[-1] != p:
            seen.append(p)
        if n.in_air is False and n.t - t0 > 10:
            break
        if n.t - t0 > within:
            raise c.fail(f"the mission did not end in {within:g} s: progress {seen}")
    assert seen[-1][0] == total, c.fail(f"the progress ended at {seen[-1]}, not {total}: {seen}")
    assert max(closest) < accept, c.fail(f"waypoints passed at {[round(d, 1) for d in closest]} m")
    return {"closest_m": [round(d, 2) for d in closest], "top_speed_m_s": round(top, 2),
            "progress_last": seen[-1], "mission_s": round(c.now().t - t0, 1)}


async def plan(c: Client, path: Path = PLAN) -> Figures:
    """mission_import: a QGroundControl .plan (a takeoff, three waypoints, a return; two rally points)
    imported by MissionRaw, uploaded with its rally points, and flown from the ground to the end:
    each waypoint passed within 2 m; the return to the nearest of home and the rally points (as PX4's
    RTL_TYPE 0 and ArduPilot's RALLY_INCL_HOME), landed there, disarmed."""
    o = await home(c)
    out = await c.call("mission_raw", "import_qgroundcontrol_mission", str(path))
    await c.call("mission_raw", "upload_mission", out.mission_items, timeout=60)
    await c.call("mission_raw", "upload_rally_points", out.rally_items, timeout=60)
    c.watch_progress("mission_raw")
    f = await ready(c)
    await c.call("action", "arm")
    await c.call("mission_raw", "start_mission")
    wps = [to_local(o, it.x / 1e7, it.y / 1e7, o.alt + it.z) for it in out.mission_items if it.command == 16]
    f |= await _track(c, wps, "raw_progress", len(out.mission_items), 900)
    cruise = MISSION_SPEEDS["WPNAV_SPEED"]
    assert abs(f["top_speed_m_s"] - cruise) < 0.5, c.fail(f"flown at {f['top_speed_m_s']} m/s, not {cruise}")
    f |= await landed_and_disarmed(c, 400)
    places = [(0.0, 0.0)] + [to_local(o, it.x / 1e7, it.y / 1e7, o.alt)[:2] for it in out.rally_items]
    last = wps[-1][:2]
    goal = min(places, key=lambda p: dist(p, last))
    n = c.now()
    assert dist(n.ned[:2], goal) < HOME_TOL, c.fail(f"landed at {n.ned[:2]}, not at {goal}")
    return f | {"items": len(out.mission_items), "rally": len(out.rally_items),
                "landed_from_return_point_m": round(dist(n.ned[:2], goal), 2)}


class Flight(NamedTuple):
    """One vehicle flown through a run of flows: the sim's speed, the flows, the flight's wall limit."""

    speed: float
    flows: list[Any]
    wall_s: float


# the flights each binding's test file flies (tests/test_client_flows_grpc.py, _native.py): a few vehicles
# each flying several flows end to end, rather than one per check
FLIGHTS = {
    "info_params_gripper_geofence_takeoff_land_goto_orbit": Flight(
        SPEED, [info_params_gripper, geofence, takeoff_and_land, goto_and_orbit], 400),
    "offboard_from_the_ground": Flight(
        SPEED_STREAM, [offboard_loss_for_speed, offboard_position, offboard_velocity_ned,
                       offboard_velocity_body, offboard_attitude], 300),
    "mission_at_25_m_at_10_m_s_and_qgroundcontrol_plan": Flight(SPEED, [mission_speeds, mission, plan], 400),
}
