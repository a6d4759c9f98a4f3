"""MAVSDK as a client of the vehicle, in both Python bindings, for the client-flow tests: the gRPC one
(`mavsdk_grpc`, MAVSDK-Python's examples' `System`, talking to a `mavsdk_server` child) and the native one
(`mavsdk` 4.x, synchronous, in this process). A flow (tests/client_flows.py) is written once against
`Client`: the binding's own plugin calls by name (`do`), its types (`mod`), and the vehicle's state as the
binding last heard it (`now`). Every call and every wait has a deadline, so a MAVSDK that hangs fails
the test; the server and the stack stop however the test ends."""

from __future__ import annotations

import asyncio
import importlib
import importlib.util
import math
import os
import subprocess
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import AsyncIterator, Awaitable, Callable, Iterator
from contextlib import asynccontextmanager, contextmanager, suppress
from dataclasses import dataclass, field, replace
from types import ModuleType
from typing import Any

from tests.processes import Stack, free_tcp_port, popen, stop_process

# The sim's speed for these flights, over the AC4490 as `quadsitl up` flies. MAVSDK's clocks are wall
# clocks; the vehicle's and its radio's are the sim's. A flight with no stream from the client (takeoff,
# goto, orbit, missions) runs at SPEED: MAVSDK's requests and their retries are answered within a few
# ticks; its heartbeats (1 Hz wall) reach the vehicle every SPEED sim seconds, beyond FS_GCS_TIMEOUT
# (5 s), so the vehicle says "GCS back after 8.0 s", which only a failsafe would act on (FS_GCS_ENABLE is
# off). Offboard runs at SPEED_STREAM: MAVSDK resends the setpoint at 20 Hz of wall time, 4 a second of
# the vehicle's at 5x, and COM_OF_LOSS_T's 1 s is then 0.2 s of wall time, within a loaded machine's
# jitter: the vehicle held. The offboard flights first set it to 3 s (client_flows.offboard_loss_for_speed),
# 12 setpoints, 0.6 s of wall time. tests/test_mavsdk.py flies offboard in real time at 1 s.
SPEED = 8.0
SPEED_STREAM = 5.0
# PX4 SITL's default home (MAVSDK-Python's examples' coordinates are about it), as a new user starts
# `quadsitl up --no-shell --home=47.397742,8.545594,488`.
HOME = (47.397742, 8.545594, 488.0)
# The paper's disturbance and the real sensors: what every client flow flies in.
SIM_ARGS = ("--sensors", "real", "--wind", "paper")
CALL_S = 20.0  # wall seconds a single request may take (MAVSDK's own retries end well before)
CONNECT_S = 30.0


def flight_stack(vehicle_stack: Callable[..., Stack], speed: float) -> Stack:
    """The sim and the fixed-point firmware at PX4 SITL's home, in the paper's disturbance, with real
    sensors, at `speed`, the vehicle link through the AC4490 model (quadsitl-fw's default); started by
    the client (it must listen first)."""
    return vehicle_stack(speed=repr(speed), sim_args=SIM_ARGS, start=False,
                         fw_args=(f"--home={HOME[0]!r},{HOME[1]!r},{HOME[2]!r}",))


@dataclass
class Now:
    """The vehicle as the binding last heard it: local NED (m, m/s) and the height above home (the
    local frame's origin), attitude (deg), the vehicle's clock (ATTITUDE's time, s), its flags and the
    missions' progress."""

    t: float = 0.0
    ned: tuple[float, float, float] = (math.nan,) * 3
    vel: tuple[float, float, float] = (math.nan,) * 3
    alt_rel: float = math.nan
    roll: float = math.nan
    pitch: float = math.nan
    yaw: float = math.nan
    in_air: bool | None = None
    armed: bool | None = None
    mode: str = "UNKNOWN"
    progress: tuple[int, int] = (0, 0)  # Mission's (current, total)
    raw_progress: tuple[int, int] = (0, 0)  # MissionRaw's

    def brief(self) -> str:
        n, e, d = self.ned
        return (f"t {self.t:.1f} s {self.mode} armed {self.armed} in_air {self.in_air} ned "
                f"{n:.2f},{e:.2f},{d:.2f} v {math.hypot(*self.vel[:2]):.2f} yaw {self.yaw:.1f}")


class FlowError(AssertionError):
    """A flow's check failed, or a call did not return: what, the vehicle's state, what it said."""


def result_name(exc: BaseException) -> str:
    """The result a binding's error carries (gRPC: `_result.result`; native: `result`), by name."""
    r = getattr(getattr(exc, "_result", None), "result", None) or getattr(exc, "result", None)
    return getattr(r, "name", str(r)) if r is not None else type(exc).__name__


@dataclass
class Client(ABC):
    """What a flow asks of a binding (GrpcClient and NativeClient say how). `texts` are the vehicle's
    STATUSTEXTs as the binding received them (the reason of a refusal is in them)."""

    name: str
    speed: float
    texts: list[str] = field(default_factory=list)
    state: Now = field(default_factory=Now)

    @abstractmethod
    async def do(self, plugin: str, method: str, *args: Any, timeout: float = CALL_S) -> Any:
        """The binding's own."""

    @abstractmethod
    def mod(self, plugin: str) -> ModuleType:
        """The binding's own."""

    @abstractmethod
    def now(self) -> Now:
        """The binding's own."""

    @abstractmethod
    async def health(self) -> tuple[bool, bool]:
        """MAVSDK's health: (is_global_position_ok, is_home_position_ok)."""

    @abstractmethod
    async def home(self) -> tuple[float, float, float]:
        """HOME_POSITION as the binding has it: lat, lon (deg), alt (m AMSL); NaN before one came."""

    def watch_progress(self, plugin: str) -> None:  # noqa: B027 (a hook: a binding that polls needs none)
        """Keep `Now.progress` (plugin "mission") or `Now.raw_progress` ("mission_raw") current; the native
        binding reads both each time it is asked (`now`), so only a streaming one does anything here."""

    def fail(self, what: str) -> FlowError:
        return FlowError(f"[{self.name}] {what}; {self.now().brief()}; vehicle said: {self.texts[-6:]}"
                         f"{self.troubles()}")

    def troubles(self) -> str:
        """What went wrong in the binding itself (a stream that ended), for a failure's message."""
        return ""

    async def call(self, plugin: str, method: str, *args: Any, timeout: float = CALL_S) -> Any:
        """`do`, and a refusal raised as a failure that says the result and what the vehicle said."""
        try:
            return await self.do(plugin, method, *args, timeout=timeout)
        except (TimeoutError, FlowError):
            raise
        except Exception as e:  # the binding's own error type: ActionError, OffboardError, ...
            await asyncio.sleep(0.5)  # the STATUSTEXT that explains it follows the ACK
            raise self.fail(f"{plugin}.{method}{args} -> {result_name(e)}") from e

    def wall_for(self, sim_s: float) -> float:
        """A wall-clock bound for `sim_s` of flight: at SPEED with room for a loaded machine (a quarter
        of it), and never under 15 s."""
        return 15.0 + sim_s / max(self.speed / 4.0, 1.0)

    async def until(self, cond: Callable[[Now], bool], within: float, what: str) -> Now:
        """Wait until `cond` holds, at most `within` seconds of the vehicle's clock (and a wall bound)."""
        t0, end = self.now().t, time.monotonic() + self.wall_for(within)
        while True:
            n = self.now()
            if cond(n):
                return n
            if n.t - t0 > within or time.monotonic() > end:
                raise self.fail(f"not within {within:g} s: {what}")
            await asyncio.sleep(0.05)

    async def fly(self, seconds: float) -> Now:
        """Let `seconds` of the vehicle's clock pass."""
        t0 = self.now().t
        return await self.until(lambda n: n.t - t0 >= seconds, seconds + 5, f"{seconds:g} s to pass")

    async def settle(self, cond: Callable[[Now], bool], hold: float, within: float, what: str) -> Now:
        """Wait until `cond` has held for `hold` s of the vehicle's clock on end (reached, not passed
        through)."""
        since: list[float] = []

        def held(n: Now) -> bool:
            since[:] = (since or [n.t]) if cond(n) else []
            return bool(since) and n.t - since[0] >= hold

        return await self.until(held, within, what)


# --- the gRPC binding -------------------------------------------------------------------------------

def mavsdk_server() -> str:
    """The mavsdk_server binary inside the mavsdk_grpc package (what `System.connect()` would start)."""
    import mavsdk_grpc.bin

    return os.path.join(os.path.dirname(mavsdk_grpc.bin.__file__), "mavsdk_server")


class GrpcClient(Client):
    """mavsdk_grpc's `System` on a mavsdk_server started here, as tests/processes.py's `popen` starts
    every child (its own group, dying with this process), rather than by `System.connect()`, which would
    leave it to an atexit hook: the same server, the same gRPC calls. Telemetry streams into `state`."""

    def __init__(self, drone: Any, speed: float) -> None:
        super().__init__("mavsdk_grpc", speed)
        self.drone = drone
        self.tasks: list[asyncio.Task[None]] = []
        self.progress: asyncio.Task[None] | None = None
        self.errors: list[str] = []

    def mod(self, plugin: str) -> ModuleType:
        return importlib.import_module(f"mavsdk_grpc.{plugin}")

    async def do(self, plugin: str, method: str, *args: Any, timeout: float = CALL_S) -> Any:
        fn = getattr(getattr(self.drone, plugin), method)
        try:
            return await asyncio.wait_for(fn(*args), timeout)
        except TimeoutError:
            raise self.fail(f"{plugin}.{method} did not return in {timeout:g} s") from None

    def now(self) -> Now:
        return replace(self.state)

    def troubles(self) -> str:
        return f"; streams ended: {self.errors}" if self.errors else ""

    def watch(self) -> None:
        """The telemetry streams every flow reads, each into `state`: six, and a mission's progress, no
        more (mavsdk_server stopped feeding some streams in one start of six when thirteen were open at
        once: the others are read once, when needed)."""
        tel, s = self.drone.telemetry, self.state

        def pv(x: Any) -> None:
            s.ned = (x.position.north_m, x.position.east_m, x.position.down_m)
            s.vel = (x.velocity.north_m_s, x.velocity.east_m_s, x.velocity.down_m_s)
            s.alt_rel = -x.position.down_m

        def att(x: Any) -> None:
            s.roll, s.pitch, s.yaw, s.t = x.roll_deg, x.pitch_deg, x.yaw_deg, x.timestamp_us / 1e6

        for stream, put in ((tel.position_velocity_ned, pv), (tel.attitude_euler, att),
                            (tel.in_air, lambda x: setattr(s, "in_air", x)),
                            (tel.armed, lambda x: setattr(s, "armed", x)),
                            (tel.flight_mode, lambda x: setattr(s, "mode", x.name)),
                            (tel.status_text, lambda x: self.texts.append(x.text))):
            self.tasks.append(asyncio.ensure_future(self._feed(stream, put)))

    def watch_progress(self, plugin: str) -> None:
        """One progress stream at a time: a new one ends the last (the streams stay few)."""
        field = "progress" if plugin == "mission" else "raw_progress"
        if self.progress is not None:
            self.progress.cancel()
        self.progress = asyncio.ensure_future(self._feed(
            getattr(self.drone, plugin).mission_progress,
            lambda x: setattr(self.state, field, (x.current, x.total))))
        self.tasks.append(self.progress)

    async def _first(self, stream: Callable[[], AsyncIterator[Any]]) -> Any:
        async def first() -> Any:
            async for x in stream():
                return x

        try:
            return await asyncio.wait_for(first(), CALL_S)
        except TimeoutError:
            raise self.fail(f"no {getattr(stream, '__name__', stream)} in {CALL_S:g} s") from None

    async def health(self) -> tuple[bool, bool]:
        h = await self._first(self.drone.telemetry.health)
        return h.is_global_position_ok, h.is_home_position_ok

    async def home(self) -> tuple[float, float, float]:
        h = await self._first(self.drone.telemetry.home)
        return h.latitude_deg, h.longitude_deg, h.absolute_altitude_m

    async def _feed(self, stream: Callable[[], AsyncIterator[Any]], put: Callable[[Any], None]) -> None:
        try:
            async for x in stream():
                put(x)
        except asyncio.CancelledError:
            raise
        except Exception as e:  # the server gone: said in the failure, not raised from a task
            self.errors.append(f"{getattr(stream, '__name__', stream)}: {e!r}")

    async def close(self) -> None:
        for t in self.tasks:
            t.cancel()
        for t in self.tasks:
            with suppress(BaseException):
                await asyncio.wait_for(t, 5)


@asynccontextmanager
async def grpc_client(stack: Stack, speed: float) -> AsyncIterator[GrpcClient]:
    """A mavsdk_server listening for the vehicle (udpin on the stack's vehicle port, its gRPC port from
    this run's block), the stack started, `System` connected and the vehicle heard; the server killed
    and its log kept in the stack's directory whatever happens."""
    from mavsdk_grpc import System

    port = free_tcp_port()
    log = (stack.tmp / "mavsdk_server.log").open("w")
    server = popen([mavsdk_server(), "-p", str(port), f"udpin://127.0.0.1:{stack.vehicle}"], stdout=log,
                   stderr=subprocess.STDOUT)
    client: GrpcClient | None = None
    try:
        stack.start()
        drone = System(mavsdk_server_address="127.0.0.1", port=port)
        await asyncio.wait_for(drone.connect(), CONNECT_S)
        client = GrpcClient(drone, speed)

        async def connected() -> None:
            async for state in drone.core.connection_state():
                if state.is_connected:
                    return

        await asyncio.wait_for(connected(), CONNECT_S)
        client.watch()
        await client.until(lambda n: n.t > 0 and n.armed is not None, 30, "telemetry to stream")
        yield client
    finally:
        if client is not None:
            await client.close()
        stop_process(server)
        log.close()


# --- the native binding -----------------------------------------------------------------------------

def bounded(fn: Callable[[], Any], timeout: float, what: str) -> Any:
    """A blocking native call in a daemon thread, waited for at most `timeout`: a hung call fails the
    test and cannot keep the interpreter from exiting."""
    out: list[Any] = []
    err: list[BaseException] = []

    def run() -> None:
        try:
            out.append(fn())
        except BaseException as e:
            err.append(e)

    th = threading.Thread(target=run, name=f"mavsdk {what}", daemon=True)
    th.start()
    th.join(timeout)
    if th.is_alive():
        raise FlowError(f"[mavsdk] {what} did not return in {timeout:g} s")
    if err:
        raise err[0]
    return out[0] if out else None


PLUGINS = {"action": "Action", "offboard": "Offboard", "telemetry": "Telemetry", "mission": "Mission",
           "mission_raw": "MissionRaw", "geofence": "Geofence", "info": "Info", "param": "Param",
           "gripper": "Gripper"}


class NativeClient(Client):
    """The native binding's plugins on one `System`, as tests/test_mavsdk.py uses them; each call is
    the blocking one, bounded (`bounded`) and awaited off the event loop."""

    def __init__(self, system: Any, speed: float) -> None:
        super().__init__("mavsdk", speed)
        self.plugins = {name: getattr(self.mod(name), cls)(system) for name, cls in PLUGINS.items()}
        self.plugins["telemetry"].subscribe_status_text(lambda st, *_: self.texts.append(st.text))

    def mod(self, plugin: str) -> ModuleType:
        return importlib.import_module(f"mavsdk.plugins.{plugin}")

    async def do(self, plugin: str, method: str, *args: Any, timeout: float = CALL_S) -> Any:
        fn = getattr(self.plugins[plugin], method)
        return await asyncio.get_running_loop().run_in_executor(
            None, bounded, lambda: fn(*args), timeout, f"{plugin}.{method}")

    def now(self) -> Now:
        """The plugins' latest values (non-blocking getters)."""
        tel, mis, raw, s = (self.plugins["telemetry"], self.plugins["mission"], self.plugins["mission_raw"],
                            Now())
        pv, att = tel.position_velocity_ned(), tel.attitude_euler()
        s.ned = (pv.position.north_m, pv.position.east_m, pv.position.down_m)
        s.vel = (pv.velocity.north_m_s, pv.velocity.east_m_s, pv.velocity.down_m_s)
        s.alt_rel = -pv.position.down_m
        s.roll, s.pitch, s.yaw, s.t = att.roll_deg, att.pitch_deg, att.yaw_deg, att.timestamp_us / 1e6
        s.in_air, s.armed = tel.in_air(), tel.armed()
        s.mode = tel.flight_mode().name
        p, q = mis.mission_progress(), raw.mission_progress()
        s.progress, s.raw_progress = (p.current, p.total), (q.current, q.total)
        return s

    async def health(self) -> tuple[bool, bool]:
        h = self.plugins["telemetry"].health()
        return h.is_global_position_ok, h.is_home_position_ok

    async def home(self) -> tuple[float, float, float]:
        h = self.plugins["telemetry"].home()
        return h.latitude_deg, h.longitude_deg, h.absolute_altitude_m


@asynccontextmanager
async def native_client(stack: Stack, speed: float) -> AsyncIterator[NativeClient]:
    """Mavsdk listening on the stack's vehicle port, the stack started, the autopilot found; the
    plugins and Mavsdk destroyed after."""
    from mavsdk import ComponentType, Configuration, Mavsdk

    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        assert m.add_any_connection(f"udpin://127.0.0.1:{stack.vehicle}") == 0  # ConnectionResult.SUCCESS
        stack.start()
        def autopilot() -> Any:
            """first_autopilot, asked again until CONNECT_S, and the systems heard looked through
            (the radio, 51:68, is a system too): one early run got None from a single wait."""
            end = time.monotonic() + CONNECT_S
            while time.monotonic() < end:
                found = m.first_autopilot(5.0)
                if found is None:
                    found = next((x for x in m.get_systems() if x.has_autopilot()), None)
                if found is not None:
                    return found
            return None

        system = bounded(autopilot, CONNECT_S + 10, "first_autopilot")
        assert system is not None, f"no autopilot heard in {CONNECT_S:g} s"
        client = NativeClient(system, speed)
        await client.until(lambda n: n.t > 0, 30, "telemetry to stream")
        yield client
    finally:
        bounded(m.destroy, 20, "Mavsdk.destroy")


CLIENTS = {"mavsdk_grpc": grpc_client, "mavsdk": native_client}
Flow = Callable[[Client], Awaitable[dict[str, Any]]]


def fly(vehicle_stack: Callable[..., Stack], binding: str, speed: float, flows: list[Flow],
        wall_s: float) -> list[dict[str, Any]]:
    """One stack (`flight_stack`), one client of `binding`, the flows one after another, the whole at
    most `wall_s` of wall time; each flow's figures printed (shown with -s or on a failure) and
    returned."""
    assert importlib.util.find_spec(binding) is not None, f"{binding} is not installed: pip install '.[test]'"
    stack = flight_stack(vehicle_stack, speed)

    async def flight() -> list[dict[str, Any]]:
        out = []
        async with CLIENTS[binding](stack, speed) as c:
            for flow in flows:
                t0, w0 = c.now().t, time.monotonic()
                figures = await flow(c)
                figures |= {"sim_s": round(c.now().t - t0, 1), "wall_s": round(time.monotonic() - w0, 1)}
                print(f"[{binding} x{speed:g}] {flow.__name__}: {figures}", flush=True)
                out.append(figures)
        return out

    async def bounded_flight() -> list[dict[str, Any]]:
        return await asyncio.wait_for(flight(), wall_s)

    return asyncio.run(bounded_flight())


@contextmanager
def native_system(vehicle_stack: Callable[..., Stack], **stack: Any) -> Iterator[Any]:
    """The sim and the firmware in real time (the `vehicle_stack` options `stack`), and the native
    binding's System for the autopilot it finds on them (MAVSDK destroyed after)."""
    from mavsdk import ComponentType, Configuration, Mavsdk

    with vehicle_stack(speed="1", start=False, **stack) as st:
        m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        assert m.add_any_connection(f"udpin://127.0.0.1:{st.vehicle}") == 0  # ConnectionResult.SUCCESS
        st.start()
        try:
            system = m.first_autopilot(30.0)
            assert system is not None
            yield system
        finally:
            m.destroy()
