"""The flight computer, emulated, in the layers of the real one.

- `firmware_model.chip`: the MC9S12XDP512 itself (the CPU's fixed-point arithmetic and cycles, the ATD,
  the PWM, the PIT, the SCI, the EEPROM); it knows nothing of the firmware.
- `firmware_model.devices`: what is wired to the chip's ports (the AC4490 radio on the SCI).
- `firmware_model.app`: the firmware that runs on the chip (the estimator, the controller, the flight
  modes, missions and fence, the vehicle's MAVLink link, the parameters, the scheduler).
- `firmware_model.host`: what runs it on a PC (the lockstep end, the `quadsitl-fw` process).
"""
