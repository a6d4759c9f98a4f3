"""The parameter protocol's vehicle end (as ArduPilot's GCS_Param): the list streamed as the link has
room (the indices still to send, not messages: each goes out only while nothing waits in the link's
queue, so a list asked for once arrives whole on a clean link), reads by name or index, sets checked
against each parameter's range and kept in the EEPROM, and a live parameter put into the running
firmware at once."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from firmware_model.app.firmware import Firmware
from firmware_model.app.flight import Answer
from firmware_model.app.link.out import Out
from firmware_model.app.params import TABLE, ParamError, Params
from mavdialect import mavlink as ml
from mavdialect.wire import ADAPT_NAMES, Result, param_name

PARAMS_PER_TICK = 5  # at most, per 20 ms tick while a list is streamed (250/s), where the link has room


def apply_live(fw: Firmware, params: Params, name: str, v: float) -> None:
    """A parameter that acts at once: into the running firmware."""
    vals = params.values
    if name in ("CMAC_ADAPT", "CMAC_NU"):
        fw.law.set_law(ADAPT_NAMES[int(vals["CMAC_ADAPT"])], vals["CMAC_NU"])
    elif name == "CMAC_LEARN":
        fw.law.set_learning(v == 1.0)
    else:
        fw.flight.set_params(params.flight())


class ParamProtocol:
    """PARAM_REQUEST_LIST, PARAM_REQUEST_READ and PARAM_SET; `tick` streams a requested list."""

    def __init__(self, out: Out, params: Params, apply: Callable[[str, float], None]) -> None:
        self.out = out
        self.params = params
        self.apply = apply
        self._queue: list[int] = []

    def tick(self) -> None:
        """The list's next values, while the link has room: the one that finds none waits in its queue and
        holds the rest back."""
        for _ in range(min(PARAMS_PER_TICK, len(self._queue))):
            if self.out.backlogged:
                return
            self.out.send(self.value(self._queue.pop(0)))

    def value(self, i: int) -> Any:
        """PARAM_VALUE of parameter i."""
        p = TABLE[i]
        return ml.MAVLink_param_value_message(p.name.encode(), self.params.values[p.name],
                                              ml.MAV_PARAM_TYPE_REAL32, len(TABLE), i)

    def request_list(self, m: Any) -> None:
        self._queue = list(range(len(TABLE)))

    def read(self, m: Any) -> None:
        name = param_name(m.param_id)
        if m.param_index >= 0:
            if m.param_index < len(TABLE):
                self.out.send(self.value(m.param_index))
            else:
                self.out.statustext(ml.MAV_SEVERITY_WARNING, f"param read: no index {m.param_index}")
            return
        names = [p.name for p in TABLE]
        if name in names:
            self.out.send(self.value(names.index(name)))
        else:
            self.out.statustext(ml.MAV_SEVERITY_WARNING, f"param read: no parameter named {name}")

    def set(self, m: Any) -> None:
        name = param_name(m.param_id)
        try:
            v = self.params.set(name, float(m.param_value))
        except ParamError as e:
            self.out.statustext(ml.MAV_SEVERITY_WARNING, f"param set refused: {e}")
            if name in self.params.values:  # the GCS learns the value that stands
                self.out.send(self.value(self.params.index(name)))
            return
        spec = TABLE[self.params.index(name)]
        if spec.live:
            self.apply(name, v)
        else:
            self.out.statustext(ml.MAV_SEVERITY_INFO, f"{name} stored: takes effect at the next boot")
        self.out.send(self.value(self.params.index(name)))

    def set_live(self, name: str, value: float, what: str) -> Answer:
        """A live parameter set by a command (the update law, learning): stored, applied, its new value
        sent."""
        try:
            v = self.params.set(name, value)
        except ParamError as e:
            return Answer(Result.DENIED, f"{what} refused: {e}")
        self.apply(name, v)
        self.out.send(self.value(self.params.index(name)))
        return Answer(Result.ACCEPTED, f"{what} {v:g}")
