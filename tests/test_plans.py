"""Plan files at the ground station: QGroundControl's .plan and the QGC WPL text MAVProxy reads and
writes give the same items; every file that cannot be flown is refused saying where and why."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from groundstation.missions import FENCE, MISSION, RALLY, PlanError, load_plan, wpl_text
from mavdialect import mavlink as ml
from mavdialect.mission_items import Item
from tests import ROOT


def _same(a: list[Item], b: list[Item]) -> bool:
    """Equal field for field, NaN equal to NaN."""
    return len(a) == len(b) and all(
        all(x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)) for x, y in zip(p, q,
                                                                                               strict=True))
        for p, q in zip(a, b, strict=True))


def test_the_example_plan_and_its_wpl_twin_are_the_same_mission() -> None:
    plan = load_plan(ROOT / "examples/square.plan")
    wpl = load_plan(ROOT / "examples/square.waypoints")
    assert _same(plan.lists[MISSION], wpl.lists[MISSION]) and list(wpl.lists) == [MISSION]
    cmds = [it.command for it in plan.lists[MISSION]]
    assert cmds == [ml.MAV_CMD_NAV_TAKEOFF, ml.MAV_CMD_DO_CHANGE_SPEED, *[ml.MAV_CMD_NAV_WAYPOINT] * 4,
                    ml.MAV_CMD_NAV_LAND]
    wp = plan.lists[MISSION][2]
    assert (wp.frame, wp.param1, wp.z) == (ml.MAV_FRAME_GLOBAL_RELATIVE_ALT, 2.0, 1.5)  # as QGC writes it
    assert isinstance(wp.x, int) and abs(wp.x) > 35 * 10**7  # degE7
    (circle,) = plan.lists[FENCE]
    assert circle.command == ml.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION and circle.param1 == 12.0
    (rally,) = plan.lists[RALLY]
    assert rally.command == ml.MAV_CMD_NAV_RALLY_POINT and rally.z == 1.5


def test_a_wpl_file_written_reads_back_the_same(tmp_path: Path) -> None:
    items = load_plan(ROOT / "examples/square.plan").lists[MISSION]
    local = Item(ml.MAV_FRAME_LOCAL_NED, ml.MAV_CMD_NAV_WAYPOINT, 1, 1.25, 0.3, 0.0, math.nan, 12345, -67890,
                 -1.75)
    f = tmp_path / "m.waypoints"
    f.write_text(wpl_text([*items, local]))
    assert _same(load_plan(f).lists[MISSION], [*items, local])


@pytest.mark.parametrize(("text", "why"), [
    ("{not json", "not JSON"),
    ('{"fileType": "Geo"}', "not a QGroundControl plan"),
    (json.dumps({"fileType": "Plan", "mission": {"items": [{"type": "ComplexItem",
                                                             "complexItemType": "survey"}]}}),
     "mission item 0: a 'survey' item is not supported"),
    (json.dumps({"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", "command": 16, "frame": 3,
                                                             "params": [0, 0, 0]}]}}),
     "params must be 7 numbers"),
    (json.dumps({"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", "command": 16, "frame": 3,
                                                             "params": [0, 0, 0, 0, "x", 0, 1]}]}}),
     "'x' is not a number"),
    (json.dumps({"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", "frame": 3,
                                                             "params": [0] * 7}]}}),
     "needs command, frame and params"),
    ("QGC WPL 110\n0\t1\t3\t16\t0\t0\t0\t0\t1\t2\t3\n", "expected 12 columns"),
    ("QGC WPL 110\n1\t1\t3\t16\t0\t0\t0\t0\t1\t2\t3\t1\n", "item 1 where 0 was next"),
    ("QGC WPL 110\n0\t1\t3\tsixteen\t0\t0\t0\t0\t1\t2\t3\t1\n", "not numbers"),
    ("hello", "neither a QGroundControl plan"),
])
def test_a_plan_that_cannot_be_flown_is_refused_saying_where_and_why(tmp_path: Path, text: str,
                                                                     why: str) -> None:
    f = tmp_path / "bad.plan"
    f.write_text(text)
    with pytest.raises(PlanError) as e:
        load_plan(f)
    assert why in str(e.value) and str(f) in str(e.value)


def test_a_missing_file_is_refused() -> None:
    with pytest.raises(PlanError, match="cannot read"):
        load_plan(Path("/nonexistent/plan.plan"))


def test_any_mangled_plan_is_refused_as_a_plan_error(tmp_path: Path) -> None:
    """The example's plan with two of its values, anywhere in it, swapped for odd ones (null, lists,
    objects, strings, infinities, huge numbers), 1000 times: each loads or is a PlanError, nothing else."""
    import random

    base = json.loads((ROOT / "examples/square.plan").read_text())
    rng = random.Random(7)
    odd: list[object] = [None, [], {}, 5, "x", -1, 1e300, float("inf"), [1], [1, 2], {"a": 1}, True, 70000]

    def mangle(d: object, depth: int = 0) -> None:
        if isinstance(d, dict) and d:
            k = rng.choice(list(d))
            if rng.random() < 0.5 or depth > 3:
                d[k] = rng.choice(odd)
            else:
                mangle(d[k], depth + 1)
        elif isinstance(d, list) and d:
            i = rng.randrange(len(d))
            if rng.random() < 0.5 or depth > 3:
                d[i] = rng.choice(odd)
            else:
                mangle(d[i], depth + 1)

    f = tmp_path / "m.plan"
    refused = 0
    for _ in range(1000):
        d = json.loads(json.dumps(base))
        mangle(d)
        mangle(d)
        f.write_text(json.dumps(d))
        try:
            load_plan(f)
        except PlanError:
            refused += 1
    assert refused > 100
    f.write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(PlanError, match="not a text file"):
        load_plan(f)
