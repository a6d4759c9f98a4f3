<?xml version="1.0"?>
<!--
  quadsitl's MAVLink dialect: only what common.xml lacks (docs/architecture.md, "MAVLink").
  Message ids 61000-61099 and MAV_CMD ids 46000-46099 are this project's: no dialect that pymavlink ships
  uses them (checked by tests/test_dialect.py). Regenerate the Python with
  `python3 -m mavdialect.generate`; tests/test_dialect.py fails if the checked-in module is stale.
  Units are SI and frames NED, as everywhere on the wire.
-->
<mavlink>
  <include>common.xml</include>
  <dialect>61</dialect>
  <enums>
    <enum name="QS_ADAPT_LAW">
      <description>The CMAC's update law (Coza et al. 2011).</description>
      <entry value="0" name="QS_ADAPT_LAW_ALTERNATE">
        <description>Alternate weights, eqs. (24)-(28).</description>
      </entry>
      <entry value="1" name="QS_ADAPT_LAW_EMOD">
        <description>e-modification, eq. (21).</description>
      </entry>
    </enum>
    <enum name="QS_FLIGHT_STATE">
      <description>The quadsitl vehicle's flight state. HEARTBEAT carries it through the flight mode table (docs/modes.md): custom_mode in PX4's layout, with the armed flag and system_status.</description>
      <entry value="0" name="QS_FLIGHT_STATE_BOOT">
        <description>Calibrating the gyros at boot: keep still; arming is refused.</description>
      </entry>
      <entry value="1" name="QS_FLIGHT_STATE_DISARMED">
        <description>On the ground, motors stopped; ready to arm.</description>
      </entry>
      <entry value="2" name="QS_FLIGHT_STATE_ARMED">
        <description>On the ground, rotors idling; ready to take off.</description>
      </entry>
      <entry value="3" name="QS_FLIGHT_STATE_TAKEOFF">
        <description>Climbing to the takeoff altitude.</description>
      </entry>
      <entry value="4" name="QS_FLIGHT_STATE_HOVER">
        <description>Holding a position (hold, loiter, guided): a position or velocity setpoint moves it, one message or a stream.</description>
      </entry>
      <entry value="5" name="QS_FLIGHT_STATE_LAND">
        <description>Descending; disarms on touchdown.</description>
      </entry>
      <entry value="6" name="QS_FLIGHT_STATE_MISSION">
        <description>Flying the stored mission (auto): its items in order, then what its last item says.</description>
      </entry>
      <entry value="7" name="QS_FLIGHT_STATE_RTL">
        <description>Returning to the takeoff point at its height, then landing.</description>
      </entry>
      <entry value="8" name="QS_FLIGHT_STATE_OFFBOARD">
        <description>Following a stream of setpoints; holds where it is when the stream stops for OFFB_TIMEOUT.</description>
      </entry>
      <entry value="9" name="QS_FLIGHT_STATE_ORBIT">
        <description>Flying a circle (MAV_CMD_DO_ORBIT) at a radius, a speed and a height, holding its heading; a new mode, land or return ends it.</description>
      </entry>
    </enum>
    <enum name="QS_PAIR_STAGE">
      <description>The lockstep's pairing (QS_HARNESS_PAIR): the firmware and the sim prove to each other that they hold the run's token.</description>
      <entry value="0" name="QS_PAIR_STAGE_HELLO">
        <description>Firmware to sim: serve me; `challenge` is the firmware's.</description>
      </entry>
      <entry value="1" name="QS_PAIR_STAGE_CHALLENGE">
        <description>Sim to firmware: `proof` answers the firmware's challenge, `challenge` is the sim's, `nonce` the run's.</description>
      </entry>
      <entry value="2" name="QS_PAIR_STAGE_PROOF">
        <description>Firmware to sim: `proof` answers the sim's challenge; the sim serves this address from now on.</description>
      </entry>
    </enum>
    <enum name="MAV_CMD">
      <entry value="46000" name="MAV_CMD_QS_SIM_DISTURBANCE" hasLocation="false" isDestination="false">
        <description>Sim bench: the paper's disturbance d_i(t) = D1 + D2 sin(w t), eq. (29), on Z0, roll, pitch and yaw.</description>
        <param index="1" label="Enable" minValue="0" maxValue="1" increment="1">0: off, 1: on.</param>
        <param index="2" label="D1">Constant part (m/s^2 on Z0, rad/s^2 on the angles).</param>
        <param index="3" label="D2">Amplitude of the sinusoid (same units).</param>
        <param index="4" label="Omega" units="rad/s">Angular frequency w.</param>
        <param index="5">Empty.</param>
        <param index="6">Empty.</param>
        <param index="7">Empty.</param>
      </entry>
      <entry value="46001" name="MAV_CMD_QS_SIM_WIND" hasLocation="false" isDestination="false">
        <description>Sim bench: a physical wind, applied as drag on the airframe. Speed 0 is calm.</description>
        <param index="1" label="Speed" units="m/s" minValue="0">Mean wind speed.</param>
        <param index="2" label="Direction" units="deg" minValue="0" maxValue="360">Direction the wind blows from, clockwise from north.</param>
        <param index="3" label="Gust amplitude" units="m/s" minValue="0">Amplitude of the sinusoidal gust along the mean direction.</param>
        <param index="4" label="Gust frequency" units="Hz" minValue="0">Frequency of the gust.</param>
        <param index="5" label="Turbulence" units="m/s" minValue="0">Dryden turbulence intensity (sigma of each component).</param>
        <param index="6" label="Time constant" units="s" minValue="0">Time constant with which the mean wind moves to the new speed and direction.</param>
        <param index="7">Empty.</param>
      </entry>
      <entry value="46002" name="MAV_CMD_QS_SIM_PAYLOAD" hasLocation="false" isDestination="false">
        <description>Sim bench: the payload carried, added to the airframe's mass now.</description>
        <param index="1" label="Mass" units="kg" minValue="0">Payload mass (0 drops it).</param>
        <param index="2">Empty.</param>
        <param index="3">Empty.</param>
        <param index="4">Empty.</param>
        <param index="5">Empty.</param>
        <param index="6">Empty.</param>
        <param index="7">Empty.</param>
      </entry>
      <entry value="46003" name="MAV_CMD_QS_SET_ADAPT" hasLocation="false" isDestination="false">
        <description>Vehicle: the CMAC's update law, switched in flight.</description>
        <param index="1" label="Law" enum="QS_ADAPT_LAW">Alternate weights or e-modification.</param>
        <param index="2" label="Nu" minValue="0">e-modification gain (ignored by alternate weights; NaN keeps the current one).</param>
        <param index="3">Empty.</param>
        <param index="4">Empty.</param>
        <param index="5">Empty.</param>
        <param index="6">Empty.</param>
        <param index="7">Empty.</param>
      </entry>
      <entry value="46004" name="MAV_CMD_QS_SET_LEARNING" hasLocation="false" isDestination="false">
        <description>Vehicle: learning on or off (off freezes the weights; the CMAC still outputs).</description>
        <param index="1" label="Learn" minValue="0" maxValue="1" increment="1">0: frozen, 1: learning.</param>
        <param index="2">Empty.</param>
        <param index="3">Empty.</param>
        <param index="4">Empty.</param>
        <param index="5">Empty.</param>
        <param index="6">Empty.</param>
        <param index="7">Empty.</param>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="61000" name="QS_HARNESS_SENSORS">
      <description>Lockstep, sim to firmware: one ATD sampling instant. The firmware answers with QS_HARNESS_ACTUATORS carrying the same seq.</description>
      <field type="uint64_t" name="time_usec" units="us">Sim time of the sampling instant.</field>
      <field type="uint32_t" name="seq">Frame number, one more per frame; a resend repeats it.</field>
      <field type="uint32_t" name="fix_seq">Number of the newest position fix, 0 before the first.</field>
      <field type="float[16]" name="volts" units="V">ATD input voltages AN0..AN15.</field>
      <field type="float[3]" name="fix_pos" units="m">Position fix, local NED.</field>
      <field type="float" name="fix_yaw" units="rad">Yaw of the fix, NED (clockwise from north).</field>
      <field type="uint16_t" name="sim_boot">Sim run number: changes when the sim restarts.</field>
      <extensions/>
      <field type="uint32_t" name="nonce">A random number drawn by the sim for this run: the firmware's answers echo it, and the sim takes no answer without it.</field>
    </message>
    <message id="61001" name="QS_HARNESS_ACTUATORS">
      <description>Lockstep, firmware to sim: the four 16-bit PWM outputs as the pins show them, and from when.</description>
      <field type="uint64_t" name="time_usec" units="us">Time of the frame answered.</field>
      <field type="uint64_t" name="apply_usec" units="us">Sim time from which these values are on the pins.</field>
      <field type="uint64_t" name="hold_usec" units="us">The outputs cannot change before this sim time (the firmware's next control tick): the sim may send the frames before it without waiting for their answers.</field>
      <field type="uint32_t" name="seq">The frame answered.</field>
      <field type="float[4]" name="clock_hz" units="Hz">PWM clock of each output.</field>
      <field type="uint16_t[4]" name="duty">High time of each output, PWM clock counts.</field>
      <field type="uint16_t[4]" name="period">Frame of each output, PWM clock counts (0: no pulses).</field>
      <field type="uint16_t" name="fw_boot">Firmware boot number: changes when the firmware reboots.</field>
      <extensions/>
      <field type="uint32_t" name="nonce">The nonce of the sensor frame answered.</field>
      <field type="uint8_t" name="outputs">The flight computer's digital outputs as its pins show them: bit 0 PORTA0, the payload release (1: open, the payload falls).</field>
    </message>
    <message id="61002" name="QS_CMAC_STATUS">
      <description>The adaptive fuzzy controller's state, per channel Z0, roll, pitch, yaw.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Firmware time since boot.</field>
      <field type="float[4]" name="w_norm">Euclidean norm of the weights w.</field>
      <field type="float[4]" name="p_norm">Norm of the alternate weights p.</field>
      <field type="float[4]" name="tau_norm">Norm of tau (the alternate law's driving term).</field>
      <field type="float[4]" name="w_max">max |w|.</field>
      <field type="uint16_t[4]" name="cells">CMAC cells allocated.</field>
      <field type="uint8_t" name="law" enum="QS_ADAPT_LAW">Update law in use.</field>
      <field type="uint8_t" name="learning">1 while learning, 0 frozen.</field>
      <extensions/>
      <field type="float[4]" name="p_max">max |p| of the alternate weights.</field>
    </message>
    <message id="61003" name="QS_LOCKSTEP_STATUS">
      <description>Sim bench: lockstep statistics and speed.</description>
      <field type="uint64_t" name="time_usec" units="us">Sim time.</field>
      <field type="uint32_t" name="frames">Frames answered.</field>
      <field type="uint32_t" name="resent">Frames resent after a timeout.</field>
      <field type="uint32_t" name="duplicates">Duplicate answers seen.</field>
      <field type="uint32_t" name="stale">Answers to an older frame (reordered or late).</field>
      <field type="float" name="speed">Achieved sim time per wall time over the last second.</field>
      <field type="float" name="speed_target">Target speed (0: as fast as possible).</field>
      <field type="uint8_t" name="fw_connected">1 while the firmware answers.</field>
    </message>
    <message id="61004" name="QS_SETPOINT_ACK">
      <description>Vehicle: the answer to a SET_POSITION_TARGET_LOCAL_NED it refuses (that message has no acknowledgement of its own; a setpoint taken shows in POSITION_TARGET_LOCAL_NED, which the vehicle streams). A STATUSTEXT that follows says why; a ground station decides on `result`, never on the text.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Firmware time when the setpoint was handled.</field>
      <field type="uint8_t" name="result" enum="MAV_RESULT">Why not: MAV_RESULT_DENIED (not hovering, out of the fence, too fast, not finite, not LOCAL_NED, neither position nor velocity).</field>
      <field type="uint8_t" name="coordinate_frame" enum="MAV_FRAME">The setpoint's frame, as received.</field>
      <field type="uint16_t" name="type_mask" enum="POSITION_TARGET_TYPEMASK" display="bitmask">The setpoint's type mask, as received.</field>
    </message>
    <message id="61005" name="QS_HARNESS_PAIR">
      <description>Lockstep pairing, before any frame: a challenge and an answer each way, keyed by a token both ends were given (HMAC-SHA256 truncated to 16 bytes). The sim sends frames only to a firmware that answered its challenge; a firmware with a token serves only frames of the run whose sim answered its own.</description>
      <field type="uint8_t" name="stage" enum="QS_PAIR_STAGE">Which step this is.</field>
      <field type="uint32_t" name="nonce">The run's nonce (CHALLENGE; 0 otherwise): the frames that follow carry it.</field>
      <field type="uint8_t[16]" name="challenge">Random bytes the other end must answer (HELLO, CHALLENGE).</field>
      <field type="uint8_t[16]" name="proof">The answer to the other end's challenge (CHALLENGE, PROOF).</field>
    </message>
  </messages>
</mavlink>
