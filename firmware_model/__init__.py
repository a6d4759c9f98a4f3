"""The MC9S12XDP512 flight computer, emulated: peripherals, estimator and the fixed-point controller.

So far: the fixed-point primitives with the HCS12X's multiply/divide widths and cycle costs, and the
10-bit ATD with the paper's channel map.
"""

from firmware_model.atd import CHANNEL_MAP, Atd
from firmware_model.fixedpoint import Cpu, QFormat

__all__ = ["CHANNEL_MAP", "Atd", "Cpu", "QFormat"]
