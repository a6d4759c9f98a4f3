"""The sensor and battery monitor's tick (`firmware_model.app.failsafe.Monitor`), compiled, against its rules
written out in plain Python: the same faults, said the same way, on the same ticks."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.app.failsafe import (
    ACC_MODEL_TAU_S,
    ACC_MOVE_CODES,
    ACC_STILL_S,
    CHANNEL_NAMES,
    RAIL_CODES,
    FailsafeParams,
    Monitor,
)
from firmware_model.chip.atd import FULL_SCALE


class Rules:
    """The monitor's rules one by one (the module docstring's railed, stuck, fix lost, battery low)."""

    def __init__(self, p: FailsafeParams, dt: float) -> None:
        self.p, self.dt = p, dt
        self.faults: dict[str, str] = {}
        self.last: list[int] | None = None
        self.same = [0.0] * 6
        self.fix_age = self.low_s = 0.0
        self.thrust = math.nan
        self.span = (math.inf, -math.inf)

    def check(self, sums: list[int], new_fix: bool, vbatt: float, rotors: bool,
              thrust_code: float) -> tuple[list[str], list[str]]:
        p, dt = self.p, self.dt
        if self.last is not None and rotors:
            self.same = [s + dt if v == w else 0.0
                         for v, w, s in zip(sums, self.last, self.same, strict=True)]
        else:
            self.same = [0.0] * 6
        self.last = sums
        self.fix_age = 0.0 if new_fix else self.fix_age + dt
        moved = False
        if math.isfinite(thrust_code) and self.fix_age <= p.fix_timeout_s:
            m = self.thrust if math.isfinite(self.thrust) else thrust_code
            self.thrust = m = m + dt / ACC_MODEL_TAU_S * (thrust_code - m)
            if self.same[5] > 0.0:
                self.span = (min(self.span[0], m), max(self.span[1], m))
                moved = self.span[1] - self.span[0] > ACC_MOVE_CODES and self.same[5] >= ACC_STILL_S - 1e-9
            else:
                self.span = (m, m)
        else:
            self.thrust, self.span = math.nan, (math.inf, -math.inf)
        now: dict[str, str] = {}
        for i, name in enumerate(CHANNEL_NAMES):
            limit = p.gyro_stuck_s if i < 3 else p.accel_stuck_s
            if sums[i] <= 4 * RAIL_CODES or sums[i] >= 4 * (FULL_SCALE - RAIL_CODES):
                now[name] = f"{name} railed (ATD code {sums[i] // 4})"
            elif 0 < limit <= self.same[i]:
                now[name] = f"{name} stuck at code {sums[i] // 4} for {limit:g} s"
            elif i == 5 and moved and p.accel_stuck_s > 0:
                now[name] = f"{name} stuck at code {sums[i] // 4} as thrust moved"
        if self.fix_age > p.fix_timeout_s:
            now["fix"] = f"position fix lost ({self.fix_age:.1f} s old)"
        self.low_s = self.low_s + dt if vbatt < p.batt_low_v else 0.0
        if self.low_s >= p.batt_low_s:
            now["battery"] = f"battery low: {vbatt:.2f} V, under {p.batt_low_v:g} V for {p.batt_low_s:g} s"
        new = [k for k in now if k not in self.faults]
        cleared = [k for k in self.faults if k == "fix" and k not in now]
        for k in cleared:
            del self.faults[k]
        self.faults.update({k: now[k] for k in new})
        return new, cleared


_TICK = st.tuples(
    st.lists(st.sampled_from([0, 4, 8, 9, 2000, 2001, 4084, 4085, 4092]), min_size=6, max_size=6),
    st.booleans(), st.sampled_from([12.0, 11.0, 10.4, 10.0]), st.booleans(),
    st.sampled_from([math.nan, 2000.0, 2003.0, 2010.0, 2030.0]))


@settings(deadline=None, max_examples=300)
@given(ticks=st.lists(st.tuples(_TICK, st.integers(1, 60)), min_size=1, max_size=12),
       p=st.builds(FailsafeParams, gyro_stuck_s=st.sampled_from([0.0, 0.06, 0.25]),
                   accel_stuck_s=st.sampled_from([0.0, 0.3, 5.0]), fix_timeout_s=st.sampled_from([0.1, 0.5]),
                   batt_low_v=st.just(10.5), batt_low_s=st.sampled_from([0.1, 5.0])))
def test_the_compiled_tick_finds_and_says_what_the_rules_do(
        ticks: list[tuple[tuple[list[int], bool, float, bool, float], int]], p: FailsafeParams) -> None:
    """Runs of ticks, each held for a while (stuck channels, a fix that stops, a battery that stays low,
    thrust that moves while a code stays): every tick's new and cleared faults and their words."""
    dt = 0.02
    mon, rules = Monitor(p, dt), Rules(p, dt)
    for (sums, new_fix, vbatt, rotors, thrust), repeat in ticks:
        for _ in range(repeat):
            g, a = np.array(sums[:3], dtype=np.int64), np.array(sums[3:], dtype=np.int64)
            assert mon.check(g, a, new_fix, vbatt, rotors, thrust) == \
                rules.check(list(sums), new_fix, vbatt, rotors, thrust)
            assert mon.faults == rules.faults


def test_a_stuck_z_accelerometer_is_found_as_the_thrust_moves() -> None:
    """The case the rules were written for, by hand: the code still, the expected code climbing."""
    p = FailsafeParams()
    mon = Monitor(p, 0.02)
    g, a = np.array([2000, 2000, 2000], dtype=np.int64), np.array([2000, 2000, 2400], dtype=np.int64)
    said: list[str] = []
    for k in range(40):
        g[:] = 2000 + k % 3  # live gyros
        a[:2] = 2000 + k % 2
        new, _ = mon.check(g, a, True, 12.0, True, 2400.0 + k)
        said += new
        if said:
            break
    assert said == ["accelerometer z"] and "as thrust moved" in mon.faults["accelerometer z"]
    assert k * 0.02 >= ACC_STILL_S - 1e-9
