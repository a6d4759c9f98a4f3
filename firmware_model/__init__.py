"""The MC9S12XDP512 flight computer, emulated: peripherals, estimator and the fixed-point controller.

So far: the fixed-point primitives with the HCS12X's multiply/divide widths and cycle costs.
"""

from firmware_model.fixedpoint import Cpu, QFormat

__all__ = ["Cpu", "QFormat"]
