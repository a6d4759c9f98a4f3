"""Sensor models of the sim: what the parts put on the ATD pins and what the vision system sends.

- `Gyro`: three ADXRS150-class analog rate gyros (roll p, pitch q, yaw r) with their temperature outputs,
  a bias that drifts with the board's warm-up, 40 Hz output bandwidth and white rate noise.
- `Accel`: two ADXL203-class dual-axis parts (A on body x and y, B on body z; B's second output is not
  wired), ratiometric to their supply, sensing the specific force f_b = R^T (a_w + g e3).
- `DividerParams`: the battery divider into AN9.
- `PositionFix`: a vision / motion-capture fix of X0, Y0, Z0 and yaw at a rate, with noise and latency.

Each job is a module: the parts' figures as their data sheets give them (`sim.sensors.params`), the analog
parts' models and the one compiled sample of the board (`sim.sensors.analog`), the position fix
(`sim.sensors.fix`), and the seeded noise both draw from (`sim.sensors.noise`).

Why compiled kernels and block noise: the lockstep harness samples these 200 times per simulated second
and the firmware engine must run far faster than real time, so a sample must cost a microsecond or two.
Each part keeps its filter and noise state in small arrays that one compiled call (`imu_sample`, or a
part's own `_gyro_sample` / `_accel_sample`) updates; what changes rarely (a new step length's filter
constants, the warm-up's exponential) is computed in Python, once. Noise is drawn 4096 normals at a time
and consumed in order.

Ideal mode (for reproducing the paper): no noise, no bias or offsets, no bandwidth filter, constant
temperature (ambient). The parts' range and output swing still clip: they are limits, not errors.
"""

from __future__ import annotations

from sim.sensors.analog import ADC_CHANNELS, N_ADC, Accel, Gyro, imu_sample, part_temperature, specific_force
from sim.sensors.fix import Fix, PositionFix, fix_arrived, fix_take, wrap_pi
from sim.sensors.noise import NormalStream, SeedLike
from sim.sensors.params import AccelParams, DividerParams, FixParams, GyroParams, SensorParams

__all__ = ["ADC_CHANNELS", "N_ADC", "Accel", "AccelParams", "DividerParams", "Fix", "FixParams", "Gyro",
           "GyroParams", "NormalStream", "PositionFix", "SeedLike", "SensorParams", "fix_arrived", "fix_take",
           "imu_sample", "part_temperature", "specific_force", "wrap_pi"]
