"""The Vehicle the lockstep harness drives: hover, motor lag, payload timing, battery, ATD channels, the
position fix's rate and latency, the step grid, and refused inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_model.chip.atd import CHANNEL_MAP, CHANNELS
from sim import (
    ADC_CHANNELS,
    BatteryParams,
    Disturbance,
    EscParams,
    FixParams,
    GyroParams,
    Payload,
    Plant,
    QuadParams,
    SensorParams,
    Vehicle,
    current_draw,
    ocv_per_cell,
)
from sim.sensors import Fix
from sim.vehicle import LEG_TAU_S

P = QuadParams()
WH = P.hover_speed
STIFF = BatteryParams(r_cell_ohm=0.0, r_wiring_ohm=0.0, capacity_mah=1e12)  # a constant 12.6 V source
IDEAL = SensorParams.ideal()
DEG = 180.0 / math.pi


def hovering(**kw: object) -> Vehicle:
    """Motors already at the hover speed of Table 1 and pulses that hold them there."""
    v = Vehicle(w0=WH, **kw)  # type: ignore[arg-type]
    v.set_pulses([v.esc.pulse_for_speed(WH, v.battery_voltage)] * 4, 0.0)
    return v


def test_hover_pulses_hold_altitude() -> None:
    v = hovering(sensors=IDEAL)
    assert v.W == pytest.approx([WH] * 4)
    assert abs(v.derivative()[5]) < 1e-9
    for _ in range(200):  # 1 s in harness frames
        v.advance(v.t + 0.005)
    assert v.t == pytest.approx(1.0)
    assert v.W == pytest.approx([WH] * 4, rel=1e-3)  # the pack sags a little
    assert abs(v.derivative()[5]) < 0.02  # vertical acceleration near zero
    assert abs(v.state[2]) < 0.01 and abs(v.state[5]) < 0.02
    assert np.max(np.abs(v.state[6:])) < 1e-12  # symmetric: no rotation
    volts = v.adc_voltages()
    assert volts[6:9] == pytest.approx([2.5, 2.5, 2.5 + v.specific_force()[2] / P.g], abs=1e-12)
    assert volts[8] == pytest.approx(3.5, abs=1e-3)  # hovering: 1 g along body z


def test_kernel_matches_the_plant_with_steady_motors() -> None:
    """With the motors at their steady speed and a stiff pack, the vehicle is the Plant (and the compiled
    kernel is not a stale cache of an older plant)."""
    pulses = [1540.0, 1560.0, 1545.0, 1530.0]
    esc = EscParams()
    v0 = 3 * ocv_per_cell(1.0)
    w0 = [esc.km_rad_s_per_v * esc.throttle(p) * v0 for p in pulses]
    dist = Disturbance("paper")
    v = Vehicle(disturbance=dist, battery=STIFF, sensors=IDEAL, w0=w0)
    v.set_pulses(pulses, 0.0)
    plant = Plant(disturbance=dist)
    plant.command_w2(np.array(w0) ** 2)
    for _ in range(100):
        v.advance(v.t + 0.005)
    plant.step(500)
    np.testing.assert_allclose(v.state, plant.x, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(v.derivative(), plant.derivative(), rtol=1e-7, atol=1e-9)
    assert np.max(np.abs(v.state[6:9])) > 1e-3  # the test exercises rotation


def test_motor_lag_in_the_vehicle() -> None:
    v = Vehicle(battery=STIFF, sensors=IDEAL)
    assert list(v.W) == [0.0] * 4  # default: motors at rest
    v.set_pulses([1500.0] * 4, 0.0)
    w_ss = 30.0 * 0.5 * v.battery_voltage
    v.advance(0.015)  # one time constant
    assert v.W == pytest.approx([w_ss * (1.0 - math.exp(-1.0))] * 4, rel=1e-6)
    v.advance(0.2)
    assert v.W == pytest.approx([w_ss] * 4, rel=1e-5)
    assert Vehicle(w0=[1.0, 2.0, 3.0, 4.0]).W == pytest.approx([1.0, 2.0, 3.0, 4.0])
    assert Vehicle(w0=np.float32(WH)).W == pytest.approx([WH] * 4)


def test_spin_up_thrust_is_the_lagged_w_squared() -> None:
    """The plant gets the step mean of W(t)^2: the climb speed after a spin-up from rest matches the
    integral of b/m sum W(t)^2 - g with W(t) = W_ss (1 - exp(-t/tau))."""
    v = Vehicle(battery=STIFF, sensors=IDEAL)
    v.set_pulses([1800.0] * 4, 0.0)
    w_ss = 30.0 * 0.8 * v.battery_voltage
    tau, T = 0.015, 0.1
    v.advance(T)
    integral = T - 2 * tau * (1 - math.exp(-T / tau)) + 0.5 * tau * (1 - math.exp(-2 * T / tau))
    vz = 4 * P.b / P.m * w_ss**2 * integral - P.g * T
    assert v.state[5] == pytest.approx(vz, rel=1e-7)


def test_pulses_take_effect_at_their_time_on_the_grid() -> None:
    v = Vehicle(battery=STIFF, sensors=IDEAL)
    v.set_pulses([2000.0] * 4, 0.0104)  # rounds to step 10
    assert v.pulses == (1000.0,) * 4
    v.advance(0.009)
    assert v.pulses == (1000.0,) * 4 and v.throttles == (0.0,) * 4
    v.advance(0.010)  # in force from now, not acted yet
    assert v.pulses == (2000.0,) * 4 and v.throttles == (1.0,) * 4 and list(v.W) == [0.0] * 4
    v.advance(0.011)
    assert v.W[0] > 0.0
    # a newer command supersedes a pending later one
    v.set_pulses([1200.0] * 4, 0.05)
    v.set_pulses([1300.0] * 4, 0.03)
    v.advance(0.1)
    assert v.pulses == (1300.0,) * 4


def test_frame_length_does_not_change_the_run() -> None:
    """Events fall on the step grid, so 5 ms frames and one long advance give the same trajectory."""
    kw: dict[str, object] = dict(disturbance=Disturbance("paper"), payload=Payload(0.1, 0.2371), seed=4)
    a, b = hovering(**kw), hovering(**kw)
    for _ in range(100):
        a.advance(a.t + 0.005)
    b.advance(0.2)
    b.advance(0.5)
    assert a.t == b.t == pytest.approx(0.5)
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.W, b.W)
    assert a.soc == b.soc


def test_payload_applied_at_its_time() -> None:
    v = hovering(battery=STIFF, sensors=IDEAL, payload=Payload(0.13, 0.5))
    v.advance(0.499)
    assert v.mass == pytest.approx(P.m)
    assert abs(v.state[5]) < 1e-9 and abs(v.derivative()[5]) < 1e-9
    v.advance(0.5)
    a = -P.g * 0.13 / (P.m + 0.13)  # hover thrust now holds only m g
    assert v.mass == pytest.approx(0.65)
    assert v.derivative()[5] == pytest.approx(a, rel=1e-6)
    v.advance(1.0)
    assert v.state[5] == pytest.approx(a * 0.5, rel=1e-5)
    assert v.adc_voltages()[8] == pytest.approx(2.5 + P.m / 0.65, rel=1e-6)  # specific force f = b u1 / m


def test_battery_drains_by_the_coulombs_and_sags() -> None:
    v = hovering(sensors=IDEAL)
    bp = v.battery_params
    for _ in range(400):
        v.advance(v.t + 0.005)
    assert v.charge_drawn_c == pytest.approx(v.current * 2.0, rel=1e-3)  # ~ constant current
    assert v.soc == pytest.approx(1.0 - v.charge_drawn_c / bp.capacity_c, rel=1e-12)
    expected_i = current_draw(list(v.W), v.battery_voltage, P.d, v.esc.eta, v.esc.i_avionics_a)
    assert v.current == pytest.approx(expected_i, rel=1e-9)
    assert v.battery_voltage == pytest.approx(3 * ocv_per_cell(v.soc) - v.current * bp.r_total_ohm, rel=1e-12)
    assert v.adc_voltages()[9] == pytest.approx(v.battery_voltage / 3.0)
    assert not v.battery_empty
    flat = hovering(sensors=IDEAL, battery=BatteryParams(capacity_mah=0.05))  # 0.18 C: flat in 0.06 s
    flat.advance(0.5)
    assert flat.soc == 0.0 and flat.battery_empty
    assert math.isfinite(flat.battery_voltage) and flat.adc_voltages()[9] > 0.0


def test_adc_channel_order_and_values() -> None:
    assert len(ADC_CHANNELS) == CHANNELS == 16
    for name, ch in CHANNEL_MAP.items():
        assert ADC_CHANNELS[ch] == name
    x0 = np.zeros(12)
    x0[6], x0[7], x0[8] = 0.2, -0.1, 2.5  # tilted and yawed
    x0[9], x0[10], x0[11] = 0.5, -0.3, 0.1
    v = Vehicle(x0=x0, w0=WH, sensors=IDEAL)
    volts = v.adc_voltages()
    assert len(volts) == 16 and volts[10:] == [0.0] * 6
    assert volts[0:3] == pytest.approx([2.5 + 0.0125 * w * DEG for w in (0.5, -0.3, 0.1)], abs=1e-12)
    assert volts[3:6] == pytest.approx([2.50 + 0.0084 * (20.0 - 25.0)] * 3)
    f = 4 * P.b * WH**2 / P.m  # thrust only: along body z whatever the attitude
    assert volts[6:9] == pytest.approx([2.5, 2.5, 2.5 + f / P.g], abs=1e-9)
    assert volts[9] == pytest.approx(v.battery_voltage / 3.0)
    assert v.adc_voltages() == volts  # same instant, same sample


def test_accelerometer_feels_the_vertical_disturbance() -> None:
    """d1 enters the plant as an external acceleration on Z0: the accelerometers sense it."""
    dist = Disturbance("paper", channels=(True, False, False, False))
    v = hovering(sensors=IDEAL, battery=STIFF, disturbance=dist)
    f = 4 * P.b * WH**2 / P.m
    for t in (0.0, 0.125, 0.3):
        v.advance(t)
        d1 = 1.0 + 0.5 * math.sin(2 * math.pi * t)
        phi, th = v.state[6], v.state[7]
        assert v.adc_voltages()[8] == pytest.approx(2.5 + (f - d1 * math.cos(phi) * math.cos(th)) / P.g,
                                                    rel=1e-6)


def test_real_sensors_are_noisy_and_seeded() -> None:
    def run(seed: int) -> list[list[float]]:
        v = hovering(seed=seed)
        out = []
        for _ in range(50):
            v.advance(v.t + 0.005)
            out.append(v.adc_voltages())
        return out

    a, b, c = run(1), run(1), run(2)
    assert a == b and a != c
    rates = np.array(a)[:, 0]
    assert np.std(rates) > 0.002  # noise ~0.5 deg/s = 6 mV
    bias = hovering(seed=1).gyro.bias_dps(0.0)[0]
    assert (np.mean(rates) - 2.5) / 0.0125 == pytest.approx(bias, abs=0.3)


def test_position_fix_rate_and_latency() -> None:
    quiet = SensorParams(fix=FixParams(pos_sigma_m=0.0, yaw_sigma_rad=0.0))
    x0 = np.zeros(12)
    x0[3], x0[8], x0[11] = 1.0, 3.0, 0.5  # moving along X0 and turning past pi
    v = Vehicle(x0=x0, sensors=quiet, w0=WH)
    truth: dict[int, np.ndarray] = {0: v.state}
    assert v.position_fix() is None
    got = []
    last = -1
    while v.t < 1.0 - 1e-9:
        v.advance(v.t + 0.005)
        truth[v.step_index] = v.state
        fix = v.position_fix()
        if fix is not None and fix.seq != last:
            got.append((v.t, fix))
            last = fix.seq
    assert [f.seq for _, f in got] == list(range(1, 51))  # 50 Hz over 1 s, none skipped
    for t, f in got:
        assert t - f.t_sample == pytest.approx(0.02)  # 20 ms latency, seen at the first frame after
        s = truth[round(f.t_sample / 1e-3)]
        assert (f.x, f.y, f.z) == pytest.approx((s[0], s[1], s[2]), abs=1e-12)
        assert math.cos(f.yaw) == pytest.approx(math.cos(s[8])) and -math.pi < f.yaw <= math.pi
    assert got[0][1].t_sample == 0.0 and got[-1][1].t_sample == pytest.approx(0.98)
    assert any(f.yaw < 0.0 for _, f in got)  # yaw wrapped past pi


def test_position_fix_noise_and_ideal() -> None:
    v = Vehicle(w0=WH, seed=3)
    errs = []
    last = -1
    for _ in range(1000):
        state = v.state
        v.advance(v.t + 0.02)
        fix = v.position_fix()
        assert fix is not None
        if fix.seq != last:
            assert fix.t_sample == pytest.approx(v.t - 0.02)
            errs.append(fix.x - state[0])  # state at the sampling instant, one frame ago
            last = fix.seq
    assert np.std(errs) == pytest.approx(1e-3, rel=0.1)
    ideal = Vehicle(sensors=IDEAL)
    fix = ideal.position_fix()
    assert fix is not None and fix.seq == 1 and fix.t_sample == 0.0  # no latency
    ideal.advance(0.02)
    fix = ideal.position_fix()
    assert fix is not None and fix.seq == 2 and fix.z == ideal.state[2]


def test_held_samples_while_on_the_stand() -> None:
    """Before release the harness samples the ATD with the aircraft held still: zero rates, gravity only,
    the plant's clock stopped but the parts warming up."""
    x0 = np.zeros(12)
    x0[6], x0[7], x0[9] = 0.1, -0.05, 0.7
    v = Vehicle(x0=x0, w0=WH, sensors=SensorParams(gyro=GyroParams(noise_dps_rthz=0.0)), seed=5)
    ideal = Vehicle(x0=x0, w0=WH, sensors=IDEAL)
    volts = ideal.held_adc_voltages(0.005)
    assert volts[0:3] == pytest.approx([2.5] * 3)
    g_b = (math.sin(-0.05), -math.sin(0.1) * math.cos(-0.05), math.cos(0.1) * math.cos(-0.05))
    assert volts[6:9] == pytest.approx([2.5 + c for c in g_b], abs=1e-12)
    for _ in range(2000):  # 10 s held
        held = v.held_adc_voltages(0.005)
    assert v.t == 0.0 and v.state[9] == 0.7
    # the warming bias, seen through the 40 Hz filter's 4 ms lag
    assert [(x - 2.5) / 0.0125 for x in held[0:3]] == pytest.approx(list(v.gyro.bias_dps(10.0)), abs=1e-4)
    assert held[3] == pytest.approx(v.gyro.temperature_volts(10.0))
    flying = v.adc_voltages()  # released: the first sample one frame on, now seeing the roll rate
    assert (flying[0] - 2.5) / 0.0125 > 10.0  # (through the filter, from the held zero)
    for _ in range(5):
        v.advance(v.t + 0.005)
        flying = v.adc_voltages()
    true_dps = v.state[9] * DEG + v.gyro.bias_dps(v.t + 10.0)[0]
    assert (flying[0] - 2.5) / 0.0125 == pytest.approx(true_dps, abs=0.2)
    with pytest.raises(ValueError, match="positive"):
        v.held_adc_voltages(0.0)


def test_bad_inputs_raise() -> None:
    v = Vehicle()
    with pytest.raises(ValueError, match="4 values"):
        v.set_pulses([1500.0, 1500.0, 1500.0], 0.0)
    with pytest.raises(ValueError, match="finite"):
        v.set_pulses([1500.0, float("nan"), 1500.0, 1500.0], 0.0)
    with pytest.raises(ValueError, match="numbers"):
        v.set_pulses(["fast", 1500.0, 1500.0, 1500.0], 0.0)  # type: ignore[list-item]
    with pytest.raises(ValueError, match="finite"):
        v.set_pulses([1500.0] * 4, float("inf"))
    v.advance(0.1)
    with pytest.raises(ValueError, match="past"):
        v.set_pulses([1500.0] * 4, 0.05)
    with pytest.raises(ValueError, match="backwards"):
        v.advance(0.05)
    with pytest.raises(ValueError, match="finite"):
        v.advance(float("nan"))
    v.advance(0.1)  # same time: nothing to do
    assert v.t == pytest.approx(0.1)
    with pytest.raises(ValueError, match="x0"):
        Vehicle(x0=np.zeros(11))
    with pytest.raises(ValueError, match="rotor speeds"):
        Vehicle(w0=-1.0)
    with pytest.raises(ValueError, match="physics step"):
        Vehicle(dt=0.0)


def test_ground_holds_the_aircraft_until_thrust_lifts_it_and_takes_it_back() -> None:
    esc = EscParams()
    v = Vehicle(sensors=IDEAL, ground=True, battery=STIFF)
    v.set_pulses([esc.pulse_min_us] * 4, 0.0)
    v.advance(1.0)
    assert np.all(v.state == 0.0)  # at rest: no sinking, no drift
    volts = v.adc_voltages()
    assert volts[0:3] == pytest.approx([2.5] * 3, abs=1e-12)
    assert volts[8] == pytest.approx(3.5, abs=1e-9)  # 1 g up: the ground carries the weight
    # just below the weight: still on the ground; above it: off it, climbing
    pw = esc.pulse_for_speed(0.99 * WH, v.battery_voltage)
    v.set_pulses([pw] * 4, v.t)
    v.advance(2.0)
    assert v.state[2] == 0.0 and v.state[5] == 0.0
    pw = esc.pulse_for_speed(1.05 * WH, v.battery_voltage)
    v.set_pulses([pw] * 4, v.t)
    v.advance(3.0)
    assert v.state[2] > 0.1 and v.state[5] > 0.0
    # thrust well under the weight: it sinks, lands (slower than a crash, sim.plant.CRASH_MPS), stays down
    v.set_pulses([esc.pulse_for_speed(0.8 * WH, v.battery_voltage)] * 4, v.t)
    v.advance(6.0)
    assert v.state[2] == 0.0 and v.state[5] == 0.0 and not v.lost()
    # without ground (the paper's runs) the same cut falls through Z0 = 0
    w = hovering(sensors=IDEAL)
    w.set_pulses([esc.pulse_min_us] * 4, 0.0)
    w.advance(1.0)
    assert w.state[2] < -1.0


def test_the_accelerometers_feel_the_touchdown_as_the_stop_it_is() -> None:
    """The ground stops the airframe within a physics step; the legs spread that stop over LEG_TAU_S, and
    the accelerometers read it so: the vertical acceleration they feel integrates to the speed it hit at."""
    esc = EscParams()
    v = Vehicle(sensors=IDEAL, ground=True, battery=STIFF)
    v.set_pulses([esc.pulse_for_speed(1.05 * WH, v.battery_voltage)] * 4, 0.0)
    v.advance(1.0)
    v.set_pulses([esc.pulse_for_speed(0.8 * WH, v.battery_voltage)] * 4, v.t)  # it sinks (no crash)
    felt, vz_hit, landed_at = 0.0, 0.0, None
    while v.t < 5.0:
        vz = v.state[5]
        v.advance(v.t + v.dt)
        if landed_at is None and v.state[2] == 0.0:
            landed_at, vz_hit = v.t, vz
        if landed_at is not None:
            felt += v.derivative()[5] * v.dt
    assert landed_at is not None and vz_hit < -1.0
    assert felt == pytest.approx(-vz_hit, rel=0.02)  # all of the stop, felt
    assert v.t - landed_at > 20 * LEG_TAU_S and abs(v.derivative()[5]) < 1e-6  # and then at rest: 1 g
    assert v.adc_voltages()[8] == pytest.approx(3.5, abs=1e-6)


def _one_at_a_time(v: Vehicle, gap: int, n: int) -> tuple[list[list[float]], list[Fix | None]]:
    volts: list[list[float]] = []
    fixes: list[Fix | None] = []
    for _ in range(n):
        v.advance((v.step_index + gap) * v.dt)
        volts.append(v.adc_voltages())
        fixes.append(v.position_fix())
    return volts, fixes


@pytest.mark.parametrize("sensors", ["real", "ideal"])
def test_frames_in_one_call_are_the_frames_made_one_at_a_time(sensors: str) -> None:
    """`Vehicle.frames` (a hold window's sampling instants in one compiled call) gives the numbers of
    `advance` + `adc_voltages` + `position_fix` per frame, bit for bit: pulses due inside a window, the fix
    samples and their latency, the fix system off and on again, the paper's disturbance, the battery; on
    the ground too."""
    sp = SensorParams(mode=sensors)  # type: ignore[arg-type]
    for ground in (False, True):
        a, b = (Vehicle(w0=WH, sensors=sp, disturbance=Disturbance("paper"), seed=5, ground=ground)
                for _ in range(2))
        rows, fix_rows = np.zeros((4, len(ADC_CHANNELS))), np.zeros((4, 5))
        for v in (a, b):
            v.advance(0.005)
            v.adc_voltages()
        for w in range(60):
            pulses = [a.esc.pulse_for_speed(WH * (1.2 if ground else 1.0) + 20 * math.sin(w + j),
                                            a.battery_voltage) for j in range(4)]
            for v in (a, b):  # due mid-window, as the firmware's outputs are
                v.set_pulses(pulses, v.t + 0.003 + 0.001 * (w % 7))
                if w in (20, 40):  # the fix system off for a while: the frames carry the last fix
                    v.enable_fix(w == 40)
            want, want_fix = _one_at_a_time(a, 5, 4)
            assert b.frames(5, 4, rows, fix_rows) == 4
            assert rows.tolist() == want
            assert fix_rows.tolist() == [[0.0] * 5 if f is None else [f.seq, f.x, f.y, f.z, f.yaw]
                                         for f in want_fix]
            assert b.position_fix() == a.position_fix()  # the fix model's state after the window, too
            assert b.state.tobytes() == a.state.tobytes() and b.W.tobytes() == a.W.tobytes()
            assert b.battery_voltage == a.battery_voltage and b.pulses == a.pulses
        assert a.position_fix() is not None


def test_frames_stop_at_a_lost_aircraft_and_leave_the_awkward_cases_to_the_frame_path() -> None:
    v = Vehicle(w0=WH, sensors=IDEAL)
    rows, fixes = np.zeros((4, len(ADC_CHANNELS))), np.zeros((4, 5))
    assert v.frames(5, 4, rows, fixes) is None  # no sample yet: the first needs its own step length
    v.advance(0.005)
    v.adc_voltages()
    v.fail_gyros(1, 1)
    assert v.frames(5, 4, rows, fixes) is None  # a failed sensor's output is the frame path's
    v.fail_gyros(0, 0)
    v.held_adc_voltages(0.005)
    assert v.frames(5, 4, rows, fixes) is None  # the first sample after a hold: one more frame of its length
    v.adc_voltages()
    v.set_pulses([v.esc.pulse_min_us] * 4, v.t)  # motors off: it falls, and past 100 m it is lost
    while True:
        m = v.frames(50, 4, rows, fixes)
        assert m is not None
        if m < 4 or v.lost():  # the frame that loses it is the last made
            break
    assert v.lost() and v.state[2] < -100.0
    for gap, n, out, fx in ((5, 0, rows, fixes), (0, 2, rows, fixes), (5, 3, rows[:1], fixes),
                            (5, 2, np.zeros((2, 3)), fixes), (5, 3, rows, fixes[:2]), (5, 2, rows, rows)):
        with pytest.raises(ValueError, match="frames"):
            v.frames(gap, n, out, fx)
